"""``python -m bench.rebuild --types``: the timed build builds the named accident types."""
from __future__ import annotations

from bench.suites.priors import REBUILD_POPULATIONS, project_build
from bench.workloads import neiss
from priors.store import PriorStore

EIGHT = ["cut", "fire", "fall", "tipover", "poisoning", "choking", "drowning", "shock"]


def test_project_build_takes_the_types(tmp_path):
    source = neiss.seed(tmp_path)
    csv = neiss.resample(source, 400, tmp_path / "export.csv")
    priors_dir, version = project_build(csv, source, tmp_path / "eight", REBUILD_POPULATIONS, EIGHT)
    manifest = PriorStore(priors_dir).manifest(version)
    assert manifest["params"]["types"] == EIGHT
    assert [p["name"] for p in manifest["params"]["populations"]] == list(REBUILD_POPULATIONS)
    priors_dir, version = project_build(csv, source, tmp_path / "default", REBUILD_POPULATIONS)
    assert PriorStore(priors_dir).manifest(version)["params"]["types"] == ["cut", "fire", "fall"]
