"""Evaluation against human annotation: aggregation, agreement, metrics per mode, bad files."""
from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from evaluation import metrics
from evaluation.annotations import aggregate, fleiss_kappa, rasterise, read_annotations
from evaluation.evaluate import evaluate_run
from evaluation_fakes import standard_case, write_jsonl
from warehouse.errors import UserError


def test_fleiss_kappa_matches_the_published_example():
    # Fleiss (1971) as reproduced on Wikipedia: 10 subjects, 14 raters, 5 categories, kappa = 0.210
    table = [[0, 0, 0, 0, 14], [0, 2, 6, 4, 2], [0, 0, 3, 5, 6], [0, 3, 9, 2, 0], [2, 2, 8, 1, 1],
             [7, 7, 0, 0, 0], [3, 2, 6, 3, 0], [2, 5, 3, 2, 2], [6, 5, 2, 1, 0], [0, 2, 2, 3, 7]]
    assert fleiss_kappa(np.array(table)) == pytest.approx(0.2099, abs=1e-4)
    assert fleiss_kappa(np.array([[3, 0], [0, 3]])) == pytest.approx(1.0)
    assert fleiss_kappa(np.array([[3, 0], [3, 0]])) is None  # one category only: undefined


def test_rasterise_fills_overlapping_polygons_as_a_union():
    a, b = [[0, 0], [5, 0], [5, 5], [0, 5]], [[3, 3], [8, 3], [8, 8], [3, 8]]
    mask = rasterise([a, b], 10, 10)
    assert mask[4, 4] == 1 and mask[0, 0] == 1 and mask[8, 8] == 1 and mask[0, 9] == 0
    assert mask.sum() == 36 + 36 - 9


def test_reference_is_majority_vote_most_frequent_type_and_mean_mask(tmp_path):
    _, path = standard_case(tmp_path)
    annotations = read_annotations(path, ("cut", "fire", "fall"))
    refs = aggregate(annotations, ("cut", "fire", "fall"), {"s1": (60, 80), "s2": (60, 80), "s3": (60, 80)})
    assert (refs["s1"].risk, refs["s1"].type, refs["s1"].type_votes) == (True, "fire", {"fire": 2, "cut": 1})
    assert (refs["s2"].risk, refs["s2"].type) == (True, "cut")
    assert (refs["s3"].risk, refs["s3"].type) == (False, "none")
    m = refs["s1"].heatmap
    assert m[20, 20] == pytest.approx(1.0) and m[20, 38] == pytest.approx(1 / 3) and m[50, 5] == 0.0


def test_a_split_is_no_majority_and_simulated_lines_say_so(tmp_path):
    """Majority vote means more than half: 1 of 2, 2 of 4 are not risky, 2 of 3 is; a simulated
    annotator's line keeps its ``"simulated": true`` through reading and writing."""
    from evaluation.annotations import annotation_row

    box = [[[1, 1], [9, 1], [9, 9]]]
    rows = [{"scene_id": "a", "annotator": "p1", "risk": True, "type": "fire", "regions": box},
            {"scene_id": "a", "annotator": "p2", "risk": False, "type": "none"},
            *({"scene_id": "b", "annotator": f"p{i}", "risk": i < 2, "type": "cut" if i < 2 else "none",
               "regions": box if i < 2 else []} for i in range(4)),
            *({"scene_id": "c", "annotator": f"s{i}", "risk": i < 2, "type": "cut" if i < 2 else "none",
               "regions": box if i < 2 else [], "simulated": True} for i in range(3))]
    path = write_jsonl(tmp_path / "a.jsonl", rows)
    annotations = read_annotations(path, ("cut", "fire", "fall"))
    refs = aggregate(annotations, ("cut", "fire", "fall"))
    assert [(refs[s].risk, refs[s].risk_votes, refs[s].annotators) for s in "abc"] == [(False, 1, 2), (False, 2, 4),
                                                                                       (True, 2, 3)]
    assert [a.simulated for a in annotations] == [False] * 6 + [True] * 3
    assert "simulated" not in annotation_row(annotations[0]) and annotation_row(annotations[-1])["simulated"] is True


def test_binary_metrics_and_auc_by_hand():
    out = metrics.binary_metrics([True, True, False, False], [0.9, 0.4, 0.6, 0.1], 0.5)
    assert out["confusion"]["matrix"] == [[1, 1], [1, 1]]
    assert (out["accuracy"], out["precision"], out["recall"], out["f1"]) == (0.5, 0.5, 0.5, 0.5)
    assert out["roc_auc"] == pytest.approx(0.75)   # 3 of the 4 positive/negative pairs ordered right
    assert metrics.roc_auc(np.array([True, False]), np.array([0.5, 0.5])) == 0.5
    assert metrics.roc_auc(np.array([True, True]), np.array([0.1, 0.2])) is None


def test_evaluate_run_per_mode(tmp_path):
    run_dir, path = standard_case(tmp_path)
    out = evaluate_run(run_dir, path, threshold=0.5, iou_threshold=0.5)
    assert out["modes"] == ["paper", "damped"] and out["scenes"] == 3
    assert out["binary_accuracy"] == 1.0 and out["roc_auc"] == 1.0
    assert out["confusion"]["matrix"] == [[1, 0], [0, 2]]
    assert out["agreement"]["fleiss_kappa_risk"] == pytest.approx(0.0)   # by hand: P̄ = Pe = 5/9
    # the damped fake halves every final risk: no scene reaches 0.5 any more
    damped = out["per_mode"]["damped"]["binary"]["annotated_type"]
    assert damped["accuracy"] == pytest.approx(1 / 3) and damped["confusion"]["matrix"] == [[1, 0], [2, 0]]
    paper = out["per_mode"]["paper"]
    assert paper["type"]["activation"]["after"]["accuracy"] == 1.0
    assert paper["type"]["centroid"]["after"]["matrix"][1] == [0, 1, 0]       # fire scene → fire
    # s1: human centroid x = 22.5; fire map centroid x = (360·19.5 + 168·37.5) / 528
    fire_cx = (360 * 19.5 + 168 * 37.5) / 528
    rows = pd.read_parquet(run_dir / "evaluation_scenes.parquet")
    s1 = rows[(rows["mode"] == "paper") & (rows["scene_id"] == "s1")].iloc[0]
    assert s1["centroid_distance_after"] == pytest.approx(fire_cx - 22.5, abs=1e-4)
    assert s1["centroid_distance_sq_after"] == pytest.approx((fire_cx - 22.5) ** 2, abs=1e-3)
    # IoU at 0.5: after propagation the towel (0.7) joins the stove; only the stove is human-majority
    assert s1["iou_after"] == pytest.approx(400 / 640) and s1["iou_before"] == pytest.approx(1.0)
    assert paper["iou"]["after"]["mean"] == pytest.approx((0.625 + 1.0) / 2)
    assert len(rows) == 6 and set(rows["mode"]) == {"paper", "damped"}
    saved = json.loads((run_dir / "evaluation.json").read_text())
    assert saved["binary_accuracy"] == 1.0 and saved["per_mode"]["damped"]["binary"]["any_type"]["scenes"] == 3


def test_excluded_objects_do_not_make_a_scene_risky(tmp_path):
    run_dir, path = standard_case(tmp_path)
    out = evaluate_run(run_dir, path)
    rows = pd.read_parquet(run_dir / "evaluation_scenes.parquet")
    s3 = rows[(rows["mode"] == "paper") & (rows["scene_id"] == "s3")].iloc[0]
    assert s3["score_any_after"] == pytest.approx(0.2) and s3["score_any_before"] == pytest.approx(0.2)
    assert out["per_mode"]["paper"]["binary"]["any_type"]["confusion"]["tn"] == 1


def test_unknown_scenes_are_reported_not_counted(tmp_path):
    run_dir, path = standard_case(tmp_path)
    with path.open("a") as fh:
        fh.write(json.dumps({"scene_id": "elsewhere", "annotator": "a", "risk": False, "type": "none"}) + "\n")
    out = evaluate_run(run_dir, path)
    assert out["missing_scenes"] == ["elsewhere"] and out["scenes"] == 3


@pytest.mark.parametrize("line, words", [
    ("{not json", "not valid JSON"),
    ('{"scene_id": "s1", "annotator": "a", "risk": true}', "lacks the field"),
    ('{"scene_id": "s1", "annotator": "a", "risk": "yes", "type": "cut"}', "risk must be true or false"),
    ('{"scene_id": "s1", "annotator": "a", "risk": true, "type": "poison"}', "type 'poison'"),
    ('{"scene_id": "s1", "annotator": "a", "risk": true, "type": "none"}', "its type is 'none'"),
    ('{"scene_id": "s1", "annotator": "a", "risk": true, "type": "cut", "regions": [[[0, 0], [1, 1]]]}', "at least 3"),
    ('{"scene_id": "s1", "annotator": "a", "risk": true, "type": "cut", "regions": [[[0, 0], [1, "x"], [2, 2]]]}', "finite numbers"),
    ('[1, 2]', "not a JSON object"),
])
def test_bad_annotation_lines_name_the_line(tmp_path, line, words):
    run_dir, _ = standard_case(tmp_path)
    path = tmp_path / "bad.jsonl"
    path.write_text('{"scene_id": "s2", "annotator": "z", "risk": false, "type": "none"}\n' + line + "\n")
    with pytest.raises(UserError, match="line 2") as err:
        evaluate_run(run_dir, path)
    assert words in str(err.value)


def test_bad_annotation_files(tmp_path):
    run_dir, _ = standard_case(tmp_path)
    with pytest.raises(UserError, match="does not exist"):
        evaluate_run(run_dir, tmp_path / "absent.jsonl")
    empty = tmp_path / "empty.jsonl"; empty.write_text("\n")
    with pytest.raises(UserError, match="holds no annotations"):
        evaluate_run(run_dir, empty)
    binary = tmp_path / "latin.jsonl"; binary.write_bytes(b"\xff\xfe\x00")
    with pytest.raises(UserError, match="not UTF-8"):
        evaluate_run(run_dir, binary)
    twice = write_jsonl(tmp_path / "twice.jsonl", [{"scene_id": "s1", "annotator": "a", "risk": False, "type": "none"}] * 2)
    with pytest.raises(UserError, match="repeats annotator"):
        evaluate_run(run_dir, twice)
    other = write_jsonl(tmp_path / "other.jsonl", [{"scene_id": "x9", "annotator": "a", "risk": False, "type": "none"}])
    with pytest.raises(UserError, match="None of the 1 annotated scenes"):
        evaluate_run(run_dir, other)
    with pytest.raises(UserError, match="no run.json"):
        evaluate_run(tmp_path, other)


def test_centroid_and_iou_helpers():
    m = np.zeros((5, 5)); m[1, 3] = 1.0
    assert metrics.centroid(m) == (3.0, 1.0) and metrics.centroid(np.zeros((3, 3))) is None
    assert metrics.iou(np.zeros((2, 2)), np.zeros((2, 2)), 0.5) is None
    assert math.isclose(metrics.squared_distance((0, 0), (3, 4)), 25.0)


def test_simulated_annotators_disagree_a_little_but_keep_the_truth():
    from demo_data.annotators import simulate_annotators
    from evaluation.annotations import agreement

    square = [[10, 10], [50, 10], [50, 50], [10, 50]]
    truths = [{"scene_id": f"s{i}", "risk": i % 3 != 0, "type": ("cut", "fire", "fall")[i % 3] if i % 3 else "none",
               "regions": [square] if i % 3 else [], "hazards": []} for i in range(30)]
    sims = simulate_annotators(truths, ("cut", "fire", "fall"), annotators=5, seed=3)
    assert sims == simulate_annotators(truths, ("cut", "fire", "fall"), annotators=5, seed=3)   # deterministic
    assert len(sims) == 150 and len({a.annotator for a in sims}) == 5
    refs = aggregate(sims, ("cut", "fire", "fall"))
    right = sum(refs[t["scene_id"]].risk == t["risk"] and refs[t["scene_id"]].type == t["type"] for t in truths)
    assert right >= 27                                       # the majority recovers the truth
    kappa = agreement(sims, ("cut", "fire", "fall"))["fleiss_kappa_type"]
    assert 0.4 < kappa < 0.95                                # they agree, but not perfectly


def test_a_strict_decision_leaves_a_score_at_the_threshold_not_risky():
    from evaluation.metrics import binary_metrics

    at = binary_metrics([True, False], [0.5, 0.5], 0.5)
    above = binary_metrics([True, False], [0.5, 0.5], 0.5, strict=True)
    assert (at["confusion"]["tp"], at["confusion"]["fp"]) == (1, 1)
    assert (above["confusion"]["fn"], above["confusion"]["tn"]) == (1, 1) and above["roc_auc"] == at["roc_auc"]
