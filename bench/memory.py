"""Peak resident memory of one side of a workload, measured in a fresh subprocess.

``python -m bench.memory SUITE SIDE SIZE`` prepares the workload, notes the resident set,
runs the side once and prints one JSON object: ``rss_before_mb`` (after imports and the
workload's preparation), ``peak_rss_mb`` (the process's high-water mark, ``VmHWM``) and
``added_mb`` (what running the side added on top of the preparation).

``VmHWM`` rather than ``getrusage().ru_maxrss``: Linux carries ``ru_maxrss`` across fork and
exec, so a child of a big parent would report the parent's size; ``VmHWM`` belongs to the
child's own address space.
"""
from __future__ import annotations

import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

from bench import single_core


def _status_mb(field: str) -> float:
    """A ``/proc/self/status`` memory field (``VmRSS``, ``VmHWM``) in MiB."""
    with open("/proc/self/status") as handle:
        for line in handle:
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024
    raise RuntimeError(f"/proc/self/status has no {field}")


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
        before = _status_mb("VmRSS")
        run()
        peak = _status_mb("VmHWM")
    finally:
        workload.close()
    print(json.dumps({"rss_before_mb": round(before, 1), "peak_rss_mb": round(peak, 1),
                      "added_mb": round(max(0.0, peak - before), 1)}))


if __name__ == "__main__":
    main(sys.argv[1:])
