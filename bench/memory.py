"""Peak resident memory of one side of a workload, measured in a fresh subprocess.

``python -m bench.memory SUITE SIDE SIZE`` prepares the workload, notes the resident set,
runs the side once and prints one JSON object: ``rss_before_mb`` (after imports and the
workload's preparation), ``peak_rss_mb`` (the process's high-water mark, ``ru_maxrss``) and
``added_mb`` (what running the side added on top of the preparation).
"""
from __future__ import annotations

import importlib
import json
import os
import resource
import subprocess
import sys
from pathlib import Path

from bench import single_core


def _rss_mb() -> float:
    with open("/proc/self/statm") as handle:
        pages = int(handle.read().split()[1])
    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def measure(suite: str, side: str, size: str, timeout: float = 1800) -> dict:
    """Run one side in a child process and return its memory figures (or the error)."""
    root = Path(__file__).resolve().parent.parent
    env = dict(os.environ, PYTHONPATH=str(root) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-m", "bench.memory", suite, side, size], capture_output=True,
                          text=True, timeout=timeout, env=env, cwd=root)
    if proc.returncode != 0:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return {"error": f"exit {proc.returncode}: {tail}"}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv: list[str]) -> None:
    suite_name, side, size_name = argv
    single_core.pin_environment()
    from bench.sizes import SIZES

    suite = importlib.import_module(f"bench.suites.{suite_name}")
    workload = suite.prepare(SIZES[size_name])
    try:
        run = workload.sides[side]
        before = _rss_mb()
        run()
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    finally:
        workload.close()
    print(json.dumps({"rss_before_mb": round(before, 1), "peak_rss_mb": round(peak, 1),
                      "added_mb": round(max(0.0, peak - before), 1)}))


if __name__ == "__main__":
    main(sys.argv[1:])
