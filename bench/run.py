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

SUITES = ("score", "batched", "priors", "costmap")
RESULTS_DIR = Path(__file__).resolve().parent / "results"
# headline key -> (suite, how to read it from the suite's figures, target)
HEADLINES = {
    "score_speedup_vs_reference": ("score", lambda r: r["timing"]["ratio"], 10.0),
    "frames_per_second_one_core": ("score", lambda r: r["frames_per_second"][PROJECT], 100.0),
    "batched_propagation_speedup": ("batched", lambda r: r["timing"]["ratio"], 20.0),
    "priors_speedup_vs_pandas": ("priors", lambda r: r["timing"]["ratio"], 3.0),
    # navigation: ms of one core per 640×480 frame (lower is better); the suite gives it as a
    # ratio to scoring that frame too (``costmap_to_scoring``)
    "costmap_ms_per_frame": ("costmap", lambda r: r["ms_per_frame"]["costmap"], 20.0),
    # the same against scoring that frame: 20 ms over the 10 ms a frame that ≥ 100 frames/s allows
    "costmap_to_scoring": ("costmap", lambda r: r["costmap_to_scoring"], 2.0),
}
LOWER_IS_BETTER = {"costmap_ms_per_frame", "costmap_to_scoring"}


def _say(message: str) -> None:
    print(f"bench: {message}", file=sys.stderr, flush=True)


def run(size: Size, only: tuple[str, ...] = SUITES, memory: bool | None = None) -> dict:
    """Every suite in ``only``; a suite that fails is recorded with its error, the rest go on."""
    measure_memory = size.memory if memory is None else memory
    started = datetime.now(timezone.utc)
    results: dict = {"mode": size.name, "started_at": started.isoformat(timespec="seconds"),
                     "machine": machine.describe(), "suites": {}, "errors": {}}
    for name in only:
        _say(f"{name}: running ({size.name})")
        try:
            figures = importlib.import_module(f"bench.suites.{name}").run(size)
            if measure_memory:
                _say(f"{name}: peak memory of each side")
                figures["memory"] = memory_of(name, size.name)
            figures["measured_at"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
            figures["code_version"] = results["machine"]["code_version"]
            results["suites"][name] = figures
            _say(f"{name}: ratio {figures['timing']['ratio']:.2f}")
        except Exception as err:  # one suite's failure must not hide the others' figures
            results["errors"][name] = f"{type(err).__name__}: {err}"
            _say(f"{name}: failed: {results['errors'][name]}")
            traceback.print_exc(file=sys.stderr)
    results["finished_at"] = datetime.now(timezone.utc).isoformat(timespec="seconds")
    results.update(headlines(results))
    return results


def headlines(results: dict) -> dict:
    """The flat keys (higher is better, but for :data:`LOWER_IS_BETTER`) and absolute medians,
    memory and targets per suite."""
    out: dict = {"targets": {}, "medians_s": {}, "peak_rss_mb": {}}
    for key, (suite, read, target) in HEADLINES.items():
        figures = results["suites"].get(suite)
        value = read(figures) if figures else None
        out[key] = value
        met = None if value is None else (value <= target if key in LOWER_IS_BETTER else value >= target)
        out["targets"][key] = {"target": target, "met": met}
    for suite, figures in results["suites"].items():
        out["medians_s"][suite] = figures["timing"]["median_s"]
        memory = figures.get("memory")
        if memory:
            out["peak_rss_mb"][suite] = {side: memory[side].get("peak_rss_mb") for side in (REFERENCE, PROJECT)}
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
