"""Score runs on disk: DESIGN §7 layout, read back, written atomically."""
from __future__ import annotations

import json
import zipfile

import numpy as np
import pyarrow.parquet as pq
import pytest

from estimator.runs import heatmap_name, read_run, write_run
from estimator.scoring import Scorer
from estimator_fakes import KITCHEN, random_scene
from warehouse.errors import UserError

LABELS = ["knife", "stove", "towel", "lamp", "unicorn"]


def results(n=3, modes=("paper", "damped"), seed=0):
    rng = np.random.default_rng(seed)
    scorer = Scorer(KITCHEN, modes=modes)
    return [scorer.score(random_scene(rng, LABELS, scene_id=f"scene-{i}")) for i in range(n)]


def test_layout_of_a_run(tmp_path):
    run_dir = write_run(tmp_path / "scores", results(), prior_version="v-test", params={"frames": "1-3"},
                        source="scenes.json")
    meta = json.loads((run_dir / "run.json").read_text())
    assert meta["run"] == run_dir.name and meta["prior_version"] == "v-test" and meta["modes"] == ["paper", "damped"]
    assert meta["scenes"] == 3 and meta["objects"] == 15 and meta["params"]["frames"] == "1-3"
    assert meta["params"]["damped"]["kappa"] == 1.0 and meta["created_at"].endswith("+00:00")
    objects = pq.read_table(run_dir / "objects.parquet").to_pandas()
    assert list(objects.columns[:12]) == ["scene_id", "object_id", "label", "accident_type", "prior", "risk_initial",
                                          "risk_final", "excluded", "exclusion_reason", "depth_valid", "x", "y"]
    assert len(objects) == 3 * 5 * 3 and objects["excluded"].sum() == 3 * 2 * 3
    assert str(objects["object_id"].dtype) == "int64"
    scenes = pq.read_table(run_dir / "scenes.parquet").to_pandas()
    assert {"scene_id", "accident_type", "max_risk", "risky"} <= set(scenes.columns) and len(scenes) == 9
    edges = pq.read_table(run_dir / "edges.parquet").to_pandas()
    assert list(edges.columns) == ["scene_id", "accident_type", "from_object", "to_object", "weight", "contribution"]
    for sub in ("", "modes/damped/"):
        for name in ("objects", "scenes", "edges"):
            assert (run_dir / f"{sub}{name}.parquet").is_file()
        for folder in ("heatmaps", "heatmaps_initial"):
            path = run_dir / f"{sub}{folder}/scene-0.npz"
            with np.load(path) as maps:
                assert sorted(maps.files) == ["cut", "fall", "fire"]
                assert maps["fire"].dtype == np.float32 and maps["fire"].shape == (48, 64)
                assert 0 <= maps["fire"].min() and maps["fire"].max() <= 1
            with zipfile.ZipFile(path) as archive:
                assert all(i.compress_type == zipfile.ZIP_DEFLATED for i in archive.infolist())
    assert not (run_dir / "modes" / "paper").exists()


def test_read_run_gives_the_tables_of_each_mode(tmp_path):
    scored = results(2)
    run = read_run(write_run(tmp_path, scored, prior_version="v", params={}, source="x"))
    assert run.mode == "paper" and run.modes == ["paper", "damped"]
    damped = run.with_mode("damped")
    row = damped.objects[(damped.objects.scene_id == "scene-1") & (damped.objects.object_id == 3)
                         & (damped.objects.accident_type == "fire")]
    assert float(row["risk_final"].iloc[0]) == pytest.approx(scored[1].modes["damped"].risk_final[2, 1])
    maps = damped.heatmaps("scene-1")
    np.testing.assert_array_equal(maps["fire"], scored[1].modes["damped"].heatmaps["fire"])
    assert set(run.heatmaps("scene-0", initial=True)) == {"cut", "fire", "fall"}
    with pytest.raises(UserError, match="no mode"):
        read_run(run.path, mode="jacobi")
    with pytest.raises(UserError, match="no run.json"):
        read_run(tmp_path / "nothing")


def test_a_failing_run_leaves_nothing_behind(tmp_path):
    def broken():
        yield from results(1)
        raise RuntimeError("scene source broke")

    with pytest.raises(RuntimeError):
        write_run(tmp_path, broken(), prior_version="v", params={}, source="x")
    assert list(tmp_path.iterdir()) == []


def test_duplicate_scene_ids_are_refused(tmp_path):
    twice = results(1) + results(1)
    with pytest.raises(UserError, match="occurs twice"):
        write_run(tmp_path, twice, prior_version="v", params={}, source="x")
    assert list(tmp_path.iterdir()) == []


def test_string_ids_and_awkward_scene_ids(tmp_path):
    rng = np.random.default_rng(1)
    scene = random_scene(rng, ["stove", "towel"], scene_id="kitchen/1 a")
    for k, obj in enumerate(scene.objects):
        obj.id = f"det-{k}"
    result = Scorer(KITCHEN, modes=("damped",)).score(scene)
    run = read_run(write_run(tmp_path, [result], prior_version="v", params=None, source="x"))
    assert heatmap_name("kitchen/1 a") == "kitchen%2F1%20a.npz" and heatmap_name("nyu-0001") == "nyu-0001.npz"
    assert set(run.objects["object_id"]) == {"det-0", "det-1"}
    assert set(run.heatmaps("kitchen/1 a")) == {"cut", "fire", "fall"}


def test_an_empty_run_still_has_typed_tables(tmp_path):
    run = read_run(write_run(tmp_path, [], prior_version="v", params={"modes": ["damped"]}, source="x"))
    assert run.meta["scenes"] == 0 and len(run.objects) == 0 and "risk_final" in run.objects.columns
