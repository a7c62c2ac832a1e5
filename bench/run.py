"""Run the suites, gather their figures into one results object, and keep it."""
from __future__ import annotations

import importlib
import json
import sys
import traceback
from datetime import datetime, timezone
from pathlib import Path

from bench import machine
from bench.sizes import Size
from bench.suites import PROJECT, REFERENCE, memory_of

SUITES = ("score", "batched", "priors", "costmap", "household", "detect")
RESULTS_DIR = Path(__file__).resolve().parent / "results"
# 2: competent references, CPU time and threads per side, per-suite provenance (issue 23); the
# README renderer refuses older files, whose keys mean other things
FORMAT = 2
# headline key -> (suite, how to read it from the suite's figures, target; None: measured as it is)
HEADLINES = {
    # competent numpy + OpenCV reference, NYU-size synthetic frames, one core, wall time
    "score_speedup_vs_reference": ("score", lambda r: r["timing"]["ratio"], 3.0),
    # the real NYU frames (None, with the reason in the suite's facts, when ../shared/data is absent)
    "frames_per_second_one_core": ("score", lambda r: (r.get("real") or {}).get("frames_per_second", {}).get(PROJECT),
                                   250.0),
    # batched torch on CPU against the production per-scene numba loop: reported as it is
    "batched_speedup_vs_numba_loop": ("batched", lambda r: r["timing"]["ratio"], None),
    # CPU time (all threads) of the peer over the project's, ingest + build
    "priors_speedup_vs_pandas": ("priors", lambda r: r["cpu_ratio_vs"][REFERENCE], 3.0),
    "priors_speedup_vs_polars": ("priors", lambda r: r["cpu_ratio_vs"]["polars"], 1.0),
    # scoring for nobody / for a three-resident household: ≥ 0.9 means the household costs under 10 %
    "household_scoring_ratio": ("household", lambda r: r["timing"]["ratio"], 0.9),
    # navigation: ms of one core per 640×480 frame (lower is better); the suite gives it as a
    # ratio to scoring that frame too (``costmap_to_scoring``)
    "costmap_ms_per_frame": ("costmap", lambda r: r["ms_per_frame"]["costmap"], 20.0),
    # the same against scoring that frame: 20 ms over the 10 ms a frame that ≥ 100 frames/s allows
    "costmap_to_scoring": ("costmap", lambda r: r["costmap_to_scoring"], 2.0),
    # perception: detect + fuse + score per second on both cores (a robot's risk layer needs 10)
    "detect_score_fps": ("detect", lambda r: r["detect_score_fps"], 10.0),
}
LOWER_IS_BETTER = {"costmap_ms_per_frame", "costmap_to_scoring"}
# lower is better; None where the run does not measure them (the 1,000,000-report rebuild: full mode)
LIMITS = {
    "rebuild_seconds_1m": ("priors", lambda r: (r.get("rebuild") or {}).get("median_s"), 5.0),
    "rebuild_peak_rss_mb": ("priors", lambda r: _rebuild_peak(r), 1024.0),
}
BESIDE = {  # figures shown next to a headline (no target of their own)
    "detect_ms_per_frame": ("detect", lambda r: r["detect_ms_per_frame"]["one_thread"]["wall_ms"]),
    "detect_cpu_ms_per_frame": ("detect", lambda r: r["detect_ms_per_frame"]["one_thread"]["cpu_ms"]),
    "detect_ms_per_frame_two_threads": ("detect", lambda r: r["detect_ms_per_frame"]["two_threads"]["wall_ms"]),
    "frames_per_second_one_core_synthetic": ("score", lambda r: r["frames_per_second"][PROJECT]),
    "frames_per_second_one_core_source": ("score", lambda r: r["facts"].get("real_frames")),
    "score_speedup_vs_reference_real_frames": ("score", lambda r: (r.get("real") or {}).get("timing", {}).get("ratio")),
    "priors_wall_speedup_vs_pandas": ("priors", lambda r: r["wall_ratio_vs"][REFERENCE]),
    "priors_wall_speedup_vs_polars": ("priors", lambda r: r["wall_ratio_vs"]["polars"]),
    "priors_one_core_speedup_vs_pandas": ("priors", lambda r: r["one_core"]["ratio_vs"][REFERENCE]),
    "priors_one_core_speedup_vs_polars": ("priors", lambda r: r["one_core"]["ratio_vs"]["polars"]),
    "batched_cpu_speedup_vs_numba_loop": ("batched", lambda r: r["timing"]["ratio_cpu"]),
    "rebuild_cpu_seconds_1m": ("priors", lambda r: (r.get("rebuild") or {}).get("median_cpu_s")),
    "rebuild_seconds_1m_one_population": ("priors", lambda r: (r.get("rebuild") or {}).get("one_population_median_s")),
    # the peers computing the same four populations in the same run
    "rebuild_seconds_1m_pandas": ("priors", lambda r: r["rebuild"]["peers"]["pandas"]["median_s"]),
    "rebuild_seconds_1m_polars": ("priors", lambda r: r["rebuild"]["peers"]["polars"]["median_s"]),
    "rebuild_cpu_seconds_1m_pandas": ("priors", lambda r: r["rebuild"]["peers"]["pandas"]["median_cpu_s"]),
    "rebuild_cpu_seconds_1m_polars": ("priors", lambda r: r["rebuild"]["peers"]["polars"]["median_cpu_s"]),
}


def _rebuild_peak(figures: dict) -> float | None:
    """The rebuild's peak resident memory: from its own process where measured
    (``bench.suites.priors.rebuild_memory``), else the harness's memory process of its side or the
    project side's (results written before); only for the 1M rebuild."""
    rebuild = figures.get("rebuild")
    if not rebuild:
        return None
    own = rebuild.get("memory") or {}
    if own.get("peak_rss_mb") is not None:
        return own["peak_rss_mb"]
    memory = figures.get("memory") or {}
    side = memory.get("rebuild") or memory.get(PROJECT) or {}
    return side.get("peak_rss_mb")


def _say(message: str) -> None:
    print(f"bench: {message}", file=sys.stderr, flush=True)


def run(size: Size, only: tuple[str, ...] = SUITES, memory: bool | None = None) -> dict:
    """Every suite in ``only``; a suite that fails is recorded with its error, the rest go on."""
    measure_memory = size.memory if memory is None else memory
    started = datetime.now(timezone.utc)
    results: dict = {"format": FORMAT, "mode": size.name, "started_at": started.isoformat(timespec="seconds"),
                     "machine": machine.describe(), "suites": {}, "errors": {}}
    for name in only:
        _say(f"{name}: running ({size.name})")
        suite_started = datetime.now(timezone.utc).isoformat(timespec="seconds")
        try:
            suite = importlib.import_module(f"bench.suites.{name}")
            figures = suite.run(size)
            if measure_memory:
                _say(f"{name}: peak memory of each side")
                sides = suite.memory_sides(size) if hasattr(suite, "memory_sides") else (REFERENCE, PROJECT)
                figures["memory"] = memory_of(name, size.name, sides)
            # each suite's own provenance: when it ran and on which commit (a tree edited while a
            # long run goes on shows up as another commit or ``+dirty`` on the later suites)
            figures["started_at"] = suite_started
            figures["measured_at"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
            figures["code_version"] = machine.code_version(machine.ROOT)
            figures["load_average"] = machine.load_average()
            results["suites"][name] = figures
            _say(f"{name}: ratio {figures['timing']['ratio']:.2f}")
        except Exception as err:  # one suite's failure must not hide the others' figures
            results["errors"][name] = f"{type(err).__name__}: {err}"
            _say(f"{name}: failed: {results['errors'][name]}")
            traceback.print_exc(file=sys.stderr)
    results["finished_at"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    results.update(headlines(results))
    return results


def _read(results: dict, suite: str, read) -> object:
    """One figure of a suite; None when the suite did not run or its results (a file written
    before the figure existed) lack it."""
    figures = results["suites"].get(suite)
    try:
        return read(figures) if figures else None
    except (KeyError, TypeError):
        return None


def headlines(results: dict) -> dict:
    """The flat keys (higher is better, but for :data:`LOWER_IS_BETTER`) and absolute medians,
    memory and targets per suite."""
    out: dict = {"targets": {}, "medians_s": {}, "peak_rss_mb": {}}
    for key, (suite, read, target) in HEADLINES.items():
        value = _read(results, suite, read)
        out[key] = value
        met = None if value is None or target is None else (value <= target if key in LOWER_IS_BETTER else value >= target)
        out["targets"][key] = {"target": target, "met": met, **({"at_most": True} if key in LOWER_IS_BETTER else {})}
    for key, (suite, read, limit) in LIMITS.items():
        value = _read(results, suite, read)
        out[key] = value
        out["targets"][key] = {"target": limit, "at_most": True, "met": None if value is None else value <= limit}
    for key, (suite, read) in BESIDE.items():
        out[key] = _read(results, suite, read)
    for suite, figures in results["suites"].items():
        out["medians_s"][suite] = figures["timing"]["median_s"]
        memory = figures.get("memory")
        if memory:
            out["peak_rss_mb"][suite] = {side: m.get("peak_rss_mb") for side, m in memory.items()}
    priors = results["suites"].get("priors")
    out["data_source"] = priors["facts"]["seed"] if priors else None
    return out


def merge(previous: dict, fresh: dict) -> dict:
    """``previous`` with the suites of ``fresh`` replacing theirs (each suite keeps its own
    ``measured_at`` and ``code_version``); headlines recomputed."""
    merged = dict(previous)
    kept = {name: {"measured_at": previous.get("finished_at"),
                   "code_version": previous.get("machine", {}).get("code_version"), **figures}
            for name, figures in previous["suites"].items()}
    merged["suites"] = {**kept, **fresh["suites"]}
    merged["errors"] = {k: v for k, v in previous.get("errors", {}).items() if k not in fresh["suites"]}
    merged["errors"].update(fresh["errors"])
    merged["machine"] = fresh["machine"]
    merged["updated_at"] = fresh["finished_at"]
    merged.update(headlines(merged))
    return merged


def write(results: dict, path: Path | None = None) -> Path:
    """``bench/results/<UTC date>.json`` unless a path is given."""
    if path is None:
        RESULTS_DIR.mkdir(parents=True, exist_ok=True)
        path = RESULTS_DIR / f"{results['started_at'][:10]}.json"
    path.write_text(json.dumps(results, indent=2, default=str) + "\n")
    return path


def latest(results_dir: Path = RESULTS_DIR) -> Path | None:
    """The newest results file (by its date name)."""
    files = sorted(results_dir.glob("*.json"))
    return files[-1] if files else None
