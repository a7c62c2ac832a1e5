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
