"""The nightly rebuild alone: ``python -m bench.rebuild [--reports 1000000] [--repeat 2] [--code DIR] [--types T,…]``.

Times what ``rebuild_seconds_1m`` times (``bench.suites.priors.project_build`` with
``REBUILD_POPULATIONS``: ingest of the resampled NEISS export into a fresh warehouse, then a
four-population build) without the rest of the full run (~25 min) and without the pandas side.
The export is resampled once into ``--dir`` (the same seed and rows as the bench's workload) and
kept there; each repetition runs in a fresh child process, which prints its wall seconds, its CPU
seconds (user + system, all threads, imports included), the load average and its peak resident
memory (``VmHWM``). ``--code DIR`` runs the children on the packages of another checkout (e.g.
``git archive`` of an older commit), for alternated before/after figures:
``--code /tmp/before --code .`` runs them A B A B. ``--types`` builds those accident types
(default: the project's three), e.g. all eight against three.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

CHILD = """
import json, os, resource, shutil, sys, time
from pathlib import Path
from bench.memory import _status_mb
from bench.workloads import neiss
from bench.suites.priors import REBUILD_POPULATIONS, project_build
work = Path(sys.argv[2])
shutil.rmtree(work, ignore_errors=True)
start, before = time.perf_counter(), resource.getrusage(resource.RUSAGE_SELF)
project_build(Path(sys.argv[1]), neiss.seed(work.parent), work, REBUILD_POPULATIONS,
              *([sys.argv[3].split(",")] if len(sys.argv) > 3 else []))
wall, after = time.perf_counter() - start, resource.getrusage(resource.RUSAGE_SELF)
cpu = after.ru_utime + after.ru_stime
size = (work / "warehouse.duckdb").stat().st_size
shutil.rmtree(work, ignore_errors=True)
print(json.dumps({"wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
                  "cpu_rebuild_s": round(cpu - before.ru_utime - before.ru_stime, 2),
                  "peak_rss_mb": round(_status_mb("VmHWM")), "warehouse_mb": round(size / 2**20, 1),
                  "load": round(os.getloadavg()[0], 1)}))
"""


def export(folder: Path, reports: int) -> Path:
    """The resampled export (written once; the bench's seed and random seed)."""
    from bench.workloads import neiss

    csv = folder / f"rebuild_{reports}.csv"
    if not csv.exists():
        folder.mkdir(parents=True, exist_ok=True)
        neiss.resample(neiss.seed(folder), reports, csv)
    return csv


def run_once(csv: Path, folder: Path, code: Path, types: str | None = None) -> dict:
    env = dict(os.environ, PYTHONPATH=str(code))
    done = subprocess.run([sys.executable, "-c", CHILD, str(csv), str(folder / "build"), *([types] if types else [])],
                          capture_output=True,
                          text=True, env=env, cwd=str(code))
    if done.returncode != 0:
        return {"error": (done.stderr.strip().splitlines() or ["no output"])[-1]}
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.rebuild", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reports", type=int, default=1_000_000)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--dir", type=Path, default=Path("/tmp/homerisk-rebuild"))
    parser.add_argument("--code", type=Path, action="append",
                        help="a checkout to run (repeatable; default: this one)")
    parser.add_argument("--types", default=None, help="comma-separated accident types to build (default: the project's)")
    args = parser.parse_args(argv)
    root = Path(__file__).resolve().parent.parent
    codes = [c.resolve() for c in (args.code or [root])]
    csv = export(args.dir, args.reports)
    for _ in range(args.repeat):
        for code in codes:
            print(json.dumps({"code": str(code), "reports": args.reports, "types": args.types or "default",
                              **run_once(csv, args.dir, code, args.types)}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
