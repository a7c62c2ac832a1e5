"""``homerisk score``: a scene JSON scored against a published prior version into a run folder."""
from __future__ import annotations

import hashlib
import json

import pyarrow as pa
import pytest
from click.testing import CliRunner

from estimator_fakes import KITCHEN
from flows.cli import cli


def publish_kitchen(priors_dir):
    """Publish the fake kitchen prior through the real store."""
    from priors.store import OBJECT_SCHEMA, PAIR_SCHEMA, publish

    objects = KITCHEN.object_risk.assign(count=1, total=3, share=0.1, risk_raw=KITCHEN.object_risk["risk"])
    pairs = KITCHEN.pair_risk.assign(count=1, total=3)
    objects, pairs = objects.reindex(columns=OBJECT_SCHEMA.names), pairs.reindex(columns=PAIR_SCHEMA.names)
    manifest = {"version": "v-kitchen", "params": {"k": 1.0, "types": list(KITCHEN.types), "min_share": 0.005},
                "smoothing": {}, "inputs": [], "reports": 1, "code_version": "test",
                "vocabulary": {"sha256": hashlib.sha256(b"vocab").hexdigest()}}
    publish(priors_dir, manifest, {"object_risk": pa.Table.from_pandas(objects, preserve_index=False),
                                   "pair_risk": pa.Table.from_pandas(pairs, preserve_index=False)}, b"vocab")


@pytest.fixture
def scored_home(home, tmp_path):
    publish_kitchen(home / "priors")
    scenes = {"scenes": [
        {"scene_id": f"s{i}", "width": 64, "height": 48, "objects": [
            {"id": 1, "label": "stove", "bbox": [5, 5, 20, 20], "centroid_m": [0.0, 0.0, 1.0]},
            {"id": 2, "label": "towel", "bbox": [21, 5, 30, 20], "centroid_m": [0.2, 0.0, 1.0]},
            {"id": 3, "label": "unicorn", "bbox": [40, 30, 50, 40], "centroid_m": [1.0, 0.0, 2.0]},
            {"id": 4, "label": "chair", "bbox": [50, 30, 60, 45], "centroid_m": [1.5, 0.0, 3.0 + i]}]}
        for i in range(3)]}
    source = tmp_path / "scenes.json"
    source.write_text(json.dumps(scenes))
    return home, source


def test_score_writes_a_run_and_prints_one_json_object(scored_home):
    home, source = scored_home
    res = CliRunner().invoke(cli, ["score", str(source), "--prior", "latest", "--frames", "1-2", "--mode", "damped,paper",
                                   "--threshold", "0.2", "--home", str(home), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["scenes"] == 2 and out["objects"] == 8 and out["modes"] == ["damped", "paper"]
    run_dir = home / "scores" / out["run"]
    meta = json.loads((run_dir / "run.json").read_text())
    assert meta["prior_version"] == "v-kitchen" and meta["params"]["threshold"] == 0.2
    assert (run_dir / "heatmaps" / "s1.npz").is_file() and (run_dir / "modes" / "paper" / "edges.parquet").is_file()


def test_score_refuses_bad_input_with_one_sentence(scored_home):
    home, source = scored_home
    runner = CliRunner()
    for args, message in ((["--mode", "jacobi"], "not a propagation mode"),
                          (["--prior", "v-nope"], "No prior version 'v-nope'"),
                          (["--frames", "9"], "No scene was found")):
        res = runner.invoke(cli, ["score", str(source), "--home", str(home), *args])
        assert res.exit_code == 1 and message in res.stderr and "Traceback" not in res.output
    assert not any((home / "scores").glob("*/run.json"))


def _frame_894(folder, names_path):
    """A frame folder whose labels.png holds NYU-894 ids (stove = 5, towel = 135, floor = 11 as in
    nyu894_names.txt; a generated names file with those lines)."""
    import cv2
    import numpy as np

    names = [f"class{k}" for k in range(1, 895)]
    names[4], names[134], names[10] = "stove", "towel", "floor"
    names_path.write_text("\n".join(names) + "\n", encoding="utf-8")
    folder.mkdir(parents=True)
    labels = np.zeros((48, 64), np.uint16)
    labels[30:48, :] = 11
    labels[5:20, 5:20] = 5
    labels[5:20, 22:30] = 135
    labels[0:4, 40:60] = 894          # an id above 255: 16-bit labels survive
    cv2.imwrite(str(folder / "labels.png"), labels)
    cv2.imwrite(str(folder / "depth_u16_mm.png"), np.full((48, 64), 2000, np.uint16))
    cv2.imwrite(str(folder / "rgb.png"), np.full((48, 64, 3), 120, np.uint8))
    return folder


def test_score_classes_for_894_class_frames_surfaces_and_thresholds(home, tmp_path):
    from estimator.decisions import write_thresholds
    from estimator.runs import read_run
    from priors.store import PriorStore

    publish_kitchen(home / "priors")
    names = tmp_path / "names894.txt"
    frame = _frame_894(tmp_path / "frames" / "0007", names)
    runner = CliRunner()
    refused = runner.invoke(cli, ["score", str(frame), "--home", str(home)])
    assert refused.exit_code == 1 and "pass --classes" in refused.stderr
    res = runner.invoke(cli, ["score", str(frame), "--classes", str(names), "--home", str(home), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    run = read_run(home / "scores" / out["run"])
    labels = set(run.objects["label"])
    assert {"stove", "towel", "floor", "class894"} <= labels
    assert run.meta["params"]["classes"] == str(names.resolve()) and out["surfaces"] == "context"
    assert out["threshold_rule"].startswith("prior quantile") and set(out["thresholds"]) == {"cut", "fire", "fall"}
    roles = dict(zip(run.objects["label"], run.objects["role"]))
    assert roles["floor"] == "surface" and roles["stove"] == "object"   # a version without roles: the shipped ones
    thresholds = tmp_path / "t.json"
    write_thresholds(thresholds, {"cut": 0.9, "fire": 0.1, "fall": 0.9})
    res = runner.invoke(cli, ["score", str(frame), "--classes", str(names), "--thresholds", str(thresholds),
                              "--surfaces", "paint", "--home", str(home), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["thresholds"] == {"cut": 0.9, "fire": 0.1, "fall": 0.9} and out["surfaces"] == "paint"
    assert out["risky_scenes"]["fire"] == 1 and out["risky_scenes"]["cut"] == 0
    both = runner.invoke(cli, ["score", str(frame), "--classes", str(names), "--thresholds", str(thresholds),
                               "--threshold", "0.5", "--home", str(home)])
    assert both.exit_code == 1 and "not both" in both.stderr
    assert PriorStore(home / "priors").load("latest").surfaces   # a version without roles: the shipped surfaces
