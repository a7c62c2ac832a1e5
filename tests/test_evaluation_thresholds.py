"""Per-type thresholds fitted to annotation, judged by leave-one-scene-out cross-validation."""
from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from estimator.decisions import read_thresholds
from evaluation.evaluate import evaluate_run
from evaluation.thresholds import candidates, fit_cross_validated, fit_type
from evaluation_fakes import TYPES, standard_case
from flows.cli import cli


def test_candidates_and_one_type_fit_by_hand():
    np.testing.assert_allclose(candidates(np.array([0.2, 0.8, 0.8])), [0.1, 0.5, 0.9])
    assert fit_type(np.array([0.9, 0.8, 0.3, 0.2]), np.array([True, True, False, False]), 0.5) == pytest.approx(0.55)
    # every threshold is equally good on all-safe scenes: the start wins
    assert fit_type(np.array([0.0, 0.0]), np.array([False, False]), 0.5) == 0.5


def test_leave_one_scene_out_is_worse_than_in_sample_here_and_reported_instead():
    # fall scores 0.9, 0.8 (risky, fall) and 0.3, 0.85 (safe): in-sample the best threshold gets 3 of 4,
    # held out only 2 of 4 (worked by hand: folds 2 and 4 fit 0.875 and 0.55 and miss their scene)
    scores = {"cut": [0.0] * 4, "fire": [0.0] * 4, "fall": [0.9, 0.8, 0.3, 0.85]}
    risk, kinds = [True, True, False, False], ["fall", "fall", None, None]
    out = fit_cross_validated(scores, risk, kinds, TYPES, {t: 0.5 for t in TYPES})
    assert out["thresholds"]["fall"] == pytest.approx(0.55)
    cv = out["cross_validated"]
    assert cv["method"] == "leave-one-scene-out" and cv["folds"] == 4
    assert cv["accuracy"] == 0.5 and cv["confusion"]["matrix"] == [[1, 1], [1, 1]]
    assert cv["fold_thresholds"]["fall"] == {"min": 0.4, "max": 0.875}
    assert out["start_thresholds"]["accuracy"] == 0.75         # the unfitted start, for comparison
    assert "in_sample" not in json.dumps(cv)


def test_evaluate_fit_thresholds_writes_a_file_that_score_reads(tmp_path):
    run_dir, annotations = standard_case(tmp_path)
    out = evaluate_run(run_dir, annotations, fit_thresholds=True)
    fit = out["thresholds_fit"]
    assert fit["path"] == str((run_dir / "thresholds.json").resolve()) and fit["in_sample"] is False
    data = read_thresholds(run_dir / "thresholds.json", TYPES)
    assert data["thresholds"] == fit["thresholds"] and data["cross_validated"]["folds"] == 3
    assert data["annotations"]["sha256"] == out["annotations"]["sha256"] and data["mode"] == "paper"
    # a run scored with thresholds fitted on these annotations: its own accuracy is in-sample
    meta = json.loads((run_dir / "run.json").read_text())
    meta["params"].update(thresholds=data["thresholds"], threshold=None, threshold_rule="file",
                          thresholds_file={"path": str(run_dir / "thresholds.json"), "annotations": data["annotations"],
                                           "cross_validated": data["cross_validated"]})
    (run_dir / "run.json").write_text(json.dumps(meta))
    again = evaluate_run(run_dir, annotations)
    assert again["thresholds_fit"]["in_sample"] is True
    assert again["thresholds"] == data["thresholds"] and again["threshold_scale"].startswith("calibrated")


def test_evaluate_cli_fit_thresholds(tmp_path):
    run_dir, annotations = standard_case(tmp_path)
    target = tmp_path / "fitted.json"
    res = CliRunner().invoke(cli, ["evaluate", "--run", "latest", "--annotations", str(annotations), "--fit-thresholds",
                                   "--thresholds-out", str(target), "--home", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "cross-validated (leave-one-scene-out, 3 folds) binary accuracy" in res.stdout and target.is_file()
    modes = json.loads((run_dir / "evaluation.json").read_text())["per_mode"]
    for mode, m in modes.items():       # each mode's held-out decisions, with their confusion counts
        k = m["held_out"]["binary"]["annotated_type"]["confusion"]
        assert (f"[{mode}] held out (each scene by the thresholds fitted on the other scenes): binary accuracy "
                f"{m['held_out']['binary']['annotated_type']['accuracy']:.3f} (TP {k['tp']}, FN {k['fn']}, FP {k['fp']}, "
                f"TN {k['tn']})") in res.stdout
    lonely = CliRunner().invoke(cli, ["evaluate", "--run", "latest", "--annotations", str(annotations),
                                      "--thresholds-out", str(target), "--home", str(tmp_path)])
    assert lonely.exit_code == 1 and "needs --fit-thresholds" in lonely.stderr


def test_held_out_thresholds_are_the_folds_of_the_cross_validation():
    from evaluation.thresholds import held_out_thresholds

    scores = {"cut": [0.0] * 4, "fire": [0.0] * 4, "fall": [0.9, 0.8, 0.3, 0.85]}
    risk, kinds = [True, True, False, False], ["fall", "fall", None, None]
    folds = held_out_thresholds(scores, risk, kinds, TYPES, {t: 0.5 for t in TYPES})
    # scene i's thresholds come from the other three scenes only (by hand: without 0.3 the risky 0.9 and
    # 0.8 and the safe 0.85 tie 0.4 against 0.875 at 2 of 3, and 0.4 is closer to the start)
    assert [f["fall"] for f in folds] == pytest.approx([0.55, 0.875, 0.4, 0.55])
    assert held_out_thresholds(scores | {t: [0.9] for t in TYPES}, [True], ["fall"], TYPES, {t: 0.5 for t in TYPES}) \
        == [{t: 0.5 for t in TYPES}]                                       # one scene alone keeps the start


def test_evaluate_decides_each_mode_by_its_held_out_thresholds(tmp_path):
    run_dir, annotations = standard_case(tmp_path)
    ev = evaluate_run(run_dir, annotations, fit_thresholds=True)
    for mode, figures in ev["per_mode"].items():
        held = figures["held_out"]
        scenes = held["scenes"]
        b = held["binary"]["annotated_type"]
        # the confusion is the scenes' own held-out calls on the annotated type, strictly above its fold's threshold
        called = [(s["human_type"] in s["risky_for"]) if s["human_risk"] else bool(s["risky_for"]) for s in scenes]
        truth = [s["human_risk"] for s in scenes]
        c = b["confusion"]
        assert (c["tp"], c["fn"], c["fp"], c["tn"]) == (sum(t and p for t, p in zip(truth, called)),
                                                        sum(t and not p for t, p in zip(truth, called)),
                                                        sum(p and not t for t, p in zip(truth, called)),
                                                        sum(not (t or p) for t, p in zip(truth, called))), mode
        assert all(s["type"] == (s["risky_for"][0] if s["risky_for"] else None) for s in scenes)
    assert "held_out" not in evaluate_run(run_dir, annotations)["per_mode"][next(iter(ev["per_mode"]))]
