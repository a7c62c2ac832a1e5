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


def _old_checkout(root):
    """A checkout whose ``project_build`` takes four arguments (as at 48c565b, before ``--types``)."""
    for package in ("bench", "bench/workloads", "bench/suites"):
        (root / package).mkdir(parents=True)
        (root / package / "__init__.py").write_text("")
    (root / "bench/memory.py").write_text("def _status_mb(key):\n    return 1.0\n")
    (root / "bench/workloads/neiss.py").write_text("def seed(scratch):\n    return None\n")
    (root / "bench/suites/priors.py").write_text(
        "REBUILD_POPULATIONS = ('all',)\n"
        "def project_build(csv, source, workdir, populations=None):\n"
        "    workdir.mkdir(parents=True)\n"
        "    (workdir / 'warehouse.duckdb').write_bytes(b'x')\n")
    return root


def test_rebuild_runs_an_older_checkout_without_types(tmp_path):
    from bench import rebuild

    code = _old_checkout(tmp_path / "old")
    csv = tmp_path / "export.csv"
    csv.write_text("id\n1\n")
    done = rebuild.run_once(csv, tmp_path, code)
    assert "error" not in done and done["cpu_s"] >= 0
    assert "error" in rebuild.run_once(csv, tmp_path, code, "cut,fire")   # that checkout has no types
