"""The harness end to end in its tiny ``--smoke`` size: one JSON object with the headline keys,
agreeing sides, and a README section rendered from it."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bench import readme
from bench.run import HEADLINES

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def smoke(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("bench") / "smoke.json"
    proc = subprocess.run([sys.executable, "-m", "bench", "--smoke", "--json", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert proc.returncode == 0, proc.stderr[-3000:]
    results = json.loads(proc.stdout)           # exactly one JSON object on stdout
    assert json.loads(out.read_text()) == results
    results["_path"] = str(out)
    return results


def test_smoke_json_has_every_headline_key(smoke):
    for key in HEADLINES:
        assert isinstance(smoke[key], float) and smoke[key] > 0, key
    assert smoke["errors"] == {}
    assert set(smoke["medians_s"]) == {"score", "batched", "priors", "costmap"}
    for medians in smoke["medians_s"].values():
        assert medians["reference"] > 0 and medians["project"] > 0
    assert smoke["machine"]["cores"] >= 1 and smoke["machine"]["cpu_model"]
    assert smoke["machine"]["versions"]["duckdb"] and smoke["machine"]["versions"]["torch"]
    assert smoke["data_source"]


def test_smoke_sides_agree(smoke):
    suites = smoke["suites"]
    assert suites["score"]["agreement"]["max_abs_centroid_difference_m"] < 2e-4
    assert suites["score"]["agreement"]["max_abs_risk_difference"] < 1e-9
    assert suites["score"]["agreement"]["max_abs_heatmap_difference"] < 1e-4
    assert suites["batched"]["agreement"]["max_abs_difference_batched_vs_per_scene"] < 1e-6
    assert suites["batched"]["agreement"]["max_abs_difference_per_scene_vs_pure_python"] < 1e-9
    assert suites["priors"]["agreement"]["identical"] is True
    assert suites["priors"]["agreement"]["object_rows"] > 0 and suites["priors"]["agreement"]["pair_rows"] > 0


def test_readme_section_from_results(smoke, tmp_path):
    target = tmp_path / "README.md"
    target.write_text("# x\n\n<!-- bench:start -->\nold\n<!-- bench:end -->\n\nafter\n")
    code = readme.main(["--results", smoke["_path"], "--readme", str(target)])
    text = target.read_text()
    assert code == 0 and "old" not in text and text.endswith("after\n")
    section = text.split("<!-- bench:start -->")[1].split("<!-- bench:end -->")[0]
    assert "frames per second" in section and "minutes per million" in section
    assert f"{smoke['score_speedup_vs_reference']:,.1f}×" in section
    assert "python -m bench" in section


def test_readme_refuses_a_readme_without_markers(smoke, tmp_path):
    target = tmp_path / "README.md"
    target.write_text("# no markers\n")
    assert readme.main(["--results", smoke["_path"], "--readme", str(target)]) == 1
    assert target.read_text() == "# no markers\n"


def test_memory_of_one_side_in_its_own_process():
    import numpy as np

    from bench import memory

    ballast = np.ones(200 * 2**20 // 8)   # 200 MiB here must not show up in the child's peak
    figures = memory.measure("batched", "reference", "smoke", timeout=120)
    assert ballast.sum() > 0
    assert "error" not in figures, figures
    assert figures["peak_rss_mb"] >= figures["rss_before_mb"] > 10
    assert figures["peak_rss_mb"] < 150


def test_merge_replaces_only_the_suites_run_again():
    from bench.run import merge

    def suite(ratio):
        return {"timing": {"ratio": ratio, "median_s": {"reference": ratio, "project": 1.0}},
                "frames_per_second": {"project": 50.0, "reference": 5.0}}

    old = {"mode": "full", "started_at": "2026-01-01T00:00:00+00:00", "machine": {"code_version": "a"},
           "suites": {"score": suite(5.0), "batched": suite(30.0)}, "errors": {"priors": "boom"}}
    new = {"machine": {"code_version": "b"}, "suites": {"score": suite(12.0)}, "errors": {},
           "finished_at": "2026-01-02T00:00:00+00:00"}
    merged = merge(old, new)
    assert merged["score_speedup_vs_reference"] == 12.0 and merged["batched_propagation_speedup"] == 30.0
    assert merged["targets"]["score_speedup_vs_reference"]["met"] is True
    assert merged["priors_speedup_vs_pandas"] is None and merged["errors"] == {"priors": "boom"}
    assert merged["updated_at"] == "2026-01-02T00:00:00+00:00" and old["suites"]["score"]["timing"]["ratio"] == 5.0
