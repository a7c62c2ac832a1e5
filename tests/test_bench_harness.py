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


REAL_FRAMES = ROOT.parent / "shared" / "data" / "nyu" / "frames"


def test_smoke_json_has_every_headline_key(smoke):
    for key in HEADLINES:
        if key == "frames_per_second_one_core" and not REAL_FRAMES.is_dir():
            assert smoke[key] is None and smoke["frames_per_second_one_core_source"].startswith("absent:")
            continue
        assert isinstance(smoke[key], float) and smoke[key] > 0, key
    assert smoke["frames_per_second_one_core_synthetic"] > 0
    for suite in ("score", "batched", "priors", "household"):   # each suite's own provenance
        figures = smoke["suites"][suite]
        assert figures["code_version"] and figures["started_at"] <= figures["measured_at"]
    for suite, figures in smoke["suites"].items():   # CPU time and threads beside wall time, every side
        timing = figures["timing"]
        assert set(timing["median_cpu_s"]) == set(timing["median_s"]) == set(timing["threads"]), suite
        assert all(v > 0 for v in timing["median_cpu_s"].values()), suite
    assert set(smoke["suites"]["priors"]["timing"]["sides"]) == {"reference", "polars", "project"}
    assert smoke["suites"]["priors"]["one_core"]["timing"]["median_s"]["polars"] > 0
    assert smoke["errors"] == {}
    assert set(smoke["medians_s"]) == {"score", "batched", "priors", "costmap", "household", "detect"}
    assert smoke["detect_ms_per_frame"] > 0 and smoke["suites"]["detect"]["facts"]["model"]["name"] == "yolov3-tiny-coco"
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
    assert suites["score"]["agreement"]["problems"] == []
    assert suites["batched"]["agreement"]["max_abs_difference_after_5_sweeps"] < 1e-12
    assert suites["batched"]["agreement"]["max_abs_difference_numba_loop_vs_pure_python"] < 1e-9
    assert suites["batched"]["agreement"]["problems"] == []
    assert suites["priors"]["agreement"]["identical"] is True
    assert suites["priors"]["agreement"]["object_rows"] > 0 and suites["priors"]["agreement"]["pair_rows"] > 0
    assert suites["household"]["agreement"]["max_abs_prior_difference"] < 1e-12


def test_readme_section_from_results(smoke, tmp_path):
    target = tmp_path / "README.md"
    target.write_text("# x\n\n<!-- bench:start -->\nold\n<!-- bench:end -->\n\nafter\n")
    code = readme.main(["--results", smoke["_path"], "--readme", str(target)])
    text = target.read_text()
    assert code == 0 and "\nold\n" not in text and text.endswith("after\n")   # not "household"
    section = text.split("<!-- bench:start -->")[1].split("<!-- bench:end -->")[0]
    assert "frames per second" in section and "minutes per million" in section
    assert f"{smoke['score_speedup_vs_reference']:,.1f}×" in section
    assert "python -m bench" in section


def test_readme_refuses_a_readme_without_markers(smoke, tmp_path):
    target = tmp_path / "README.md"
    target.write_text("# no markers\n")
    assert readme.main(["--results", smoke["_path"], "--readme", str(target)]) == 1
    assert target.read_text() == "# no markers\n"


def test_readme_refuses_results_written_before_the_current_keys(tmp_path):
    old = ROOT / "bench" / "results" / "2026-12-15.json"       # the plain references' last full run
    target = tmp_path / "README.md"
    target.write_text("# x\n\n<!-- bench:start -->\nold\n<!-- bench:end -->\n")
    assert readme.main(["--results", str(old), "--readme", str(target)]) == 1
    assert "\nold\n" in target.read_text()


def test_memory_of_one_side_in_its_own_process():
    import numpy as np

    from bench import memory

    ballast = np.ones(500 * 2**20 // 8)   # 500 MiB here must not show up in the child's peak
    figures = memory.measure("batched", "reference", "smoke", timeout=120)
    assert ballast.sum() > 0
    assert "error" not in figures, figures
    assert figures["peak_rss_mb"] >= figures["rss_before_mb"] > 10
    assert figures["peak_rss_mb"] < 400      # the numba loop's side: numpy, numba and LLVM (~200 MB)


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
    assert merged["score_speedup_vs_reference"] == 12.0 and merged["batched_speedup_vs_numba_loop"] == 30.0
    assert merged["targets"]["score_speedup_vs_reference"]["met"] is True
    assert merged["priors_speedup_vs_pandas"] is None and merged["errors"] == {"priors": "boom"}
    assert merged["updated_at"] == "2026-01-02T00:00:00+00:00" and old["suites"]["score"]["timing"]["ratio"] == 5.0


def test_rebuild_keys_are_limits_read_only_from_the_million_report_run():
    from bench.run import headlines

    def priors(rebuild):
        return {"timing": {"ratio": 4.0, "median_s": {"reference": 40.0, "project": 10.0}},
                "facts": {"seed": "real", "reports": 1_000_000}, "rebuild": rebuild,
                "minutes_per_million_reports": {"reference": 0.6, "project": 0.15},
                "memory": {"reference": {"peak_rss_mb": 900.0}, "project": {"peak_rss_mb": 700.0},
                           "rebuild": {"peak_rss_mb": 1100.0}}}

    rebuild = {"reports": 1_000_000, "populations": ["all", "home"], "median_s": 4.5, "median_cpu_s": 7.0,
               "one_population_median_s": 3.0,
               "peers": {"pandas": {"median_s": 9.0, "median_cpu_s": 8.5}, "polars": {"median_s": 4.0, "median_cpu_s": 6.0}}}
    out = headlines({"suites": {"priors": priors(rebuild)}})
    assert out["rebuild_seconds_1m"] == 4.5 and out["rebuild_seconds_1m_one_population"] == 3.0
    assert out["rebuild_cpu_seconds_1m"] == 7.0 and out["rebuild_seconds_1m_pandas"] == 9.0
    assert out["rebuild_cpu_seconds_1m_polars"] == 6.0
    assert out["targets"]["rebuild_seconds_1m"] == {"target": 5.0, "at_most": True, "met": True}
    assert out["rebuild_peak_rss_mb"] == 1100.0 and out["targets"]["rebuild_peak_rss_mb"]["met"] is False
    alone = headlines({"suites": {"priors": priors({**rebuild, "memory": {"peak_rss_mb": 716.0}})}})
    assert alone["rebuild_peak_rss_mb"] == 716.0 and alone["targets"]["rebuild_peak_rss_mb"]["met"] is True
    quick = headlines({"suites": {"priors": priors(None)}})      # quick mode: no rebuild figures
    assert quick["rebuild_seconds_1m"] is None and quick["targets"]["rebuild_seconds_1m"]["met"] is None
    results = {"mode": "full", "started_at": "2026-12-15T00:00:00", "machine": {"cpu_model": "x", "cores": 2},
               "suites": {"priors": priors(rebuild)}, "errors": {}}
    results.update(headlines(results))
    section = readme.section(results, "r.json")
    assert "| Nightly rebuild: ingest + build of 1,000,000 reports (populations: all, home, the same on every " \
           "side), 2 cores | pandas 9.00 s (CPU 8.50); polars 4.00 s (CPU 6.00); homerisk, population all only, " \
           "3.00 s | **4.50 s** (CPU 7.00) | | ≤ 5 s ✓ |" in section
    assert "**1,100 MB** | | ≤ 1024 MB ✗ missed |" in section


def test_rebuild_timing_times_every_side_with_the_same_populations(monkeypatch):
    from types import SimpleNamespace

    from bench.suites import Workload
    from bench.suites import priors as suite

    calls = []
    workload = Workload(sides={side: (lambda side=side: calls.append(side)) for side in suite.REBUILD_SIDES},
                        after={suite.REBUILD: lambda: calls.append("clear")})
    timing = {"samples_s": {"project": [3.0, 1.0, 2.0]}, "cpu_samples_s": {"project": [2.0, 1.0, 1.5]},
              "median_s": {"reference": 8.0, "project": 2.0}, "median_cpu_s": {"project": 1.5}}
    size = SimpleNamespace(reports=1_000_000, priors_repetitions=2)
    monkeypatch.setattr(suite, "build_keywords", lambda populations: {})
    same = suite.rebuild_timing(workload, timing, size)
    assert same["median_s"] == 2.0 and same["populations"] == ["all"] and not calls
    assert same["median_cpu_s"] == 1.5 and same["one_population_median_s"] == 2.0
    monkeypatch.setattr(suite, "build_keywords", lambda populations: {"populations": ",".join(populations)})
    own = suite.rebuild_timing(workload, timing, size)
    assert own["populations"] == list(suite.REBUILD_POPULATIONS) and own["one_population_median_s"] == 2.0
    assert calls == ["rebuild_pandas", "rebuild_polars", "rebuild", "clear",
                     "rebuild", "clear", "rebuild_polars", "rebuild_pandas"]
    assert set(own["peers"]) == {"pandas", "polars"} and own["peers"]["polars"]["median_cpu_s"] >= 0


def test_readme_rows_for_household_and_costmap():
    from bench.run import headlines

    household = {"timing": {"ratio": 0.97, "median_s": {"reference": 0.1, "project": 0.103}},
                 "facts": {"residents": {"Mia": "under-5", "Grandpa": "65-plus", "Ann": "all"}},
                 "ms_per_frame": {"reference": 6.0, "project": 6.2}}
    costmap = {"timing": {"ratio": 1.0, "median_s": {"reference": 0.1, "project": 0.2}},
               "ms_per_frame": {"scoring": 6.0, "costmap": 9.6}, "costmap_to_scoring": 1.6}
    results = {"mode": "quick", "started_at": "2026-12-15T00:00:00", "machine": {"cpu_model": "x", "cores": 2},
               "suites": {"household": household, "costmap": costmap}, "errors": {}}
    results.update(headlines(results))
    section = readme.section(results, "r.json")
    assert "| Scoring for a 3-resident household, against scoring for nobody, one core | 6.0 ms per frame | " \
           "6.2 ms per frame | **0.97×** | ≥ 0.9× ✓ |" in section
    assert "| 6.0 ms (scoring it) | **9.6 ms** | 1.60× scoring | ≤ 20 ms ✓ |" in section
