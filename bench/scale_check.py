"""Measure ingest (and prior build) time and peak memory on large synthetic NEISS yearly files.

    python -m bench.scale_check [--rows 250000,1000000] [--dir /tmp/homerisk-scale]
                                [--build [--populations all,home,65-plus,under-5] [--types cut,fire,fall,...]
                                         [--smoothing hierarchical --pair-smoothing hierarchical]]
                                [--code DIR]

For each size it writes (once) a yearly-style export with :func:`write_neiss_export`, then ingests it
into a fresh warehouse in a child process and prints rows, wall seconds, the child's CPU seconds
(user + system, all threads), the 1-minute load average (the box may be shared) and its peak RSS.
Memory that does not grow with the file shows as (about) the same peak RSS for every size.
``--build`` also builds a prior version in the same child (``build_seconds``; ``--populations`` names
them, DESIGN §1b); ``--code DIR`` runs the child on the packages of another checkout (e.g.
``git archive`` of an older commit), for before/after figures on one machine.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

from demo_data.neiss import write_neiss_export

CHILD = """
import json, sys, time
from warehouse.ingest import ingest_files
start = time.perf_counter()
[batch] = ingest_files(sys.argv[1], [sys.argv[2]], "neiss")
batch["ingest_seconds"] = time.perf_counter() - start
if sys.argv[3] != "-":
    from priors.build import build_priors
    start = time.perf_counter()
    extra = {"populations": sys.argv[3]} if sys.argv[3] else {}
    if sys.argv[5]:
        extra["types"] = sys.argv[5]
    extra["smoothing"], extra["pair_smoothing"] = sys.argv[6], sys.argv[7]
    built = build_priors(sys.argv[1], sys.argv[4], **extra)
    batch["build_seconds"] = time.perf_counter() - start
    batch["populations"] = [p["name"] for p in built.get("populations", [{"name": "all"}])]
print(json.dumps(batch))
"""


def measure(rows: int, folder: Path, build: str | None = None, code: Path | None = None, types: str = "",
            smoothing: str = "laplace", pair_smoothing: str = "laplace") -> dict:
    """``build``: None (ingest only), "" (build the default populations) or a comma-separated list;
    ``types``: the build's accident types ("" = the default cut, fire, fall); ``smoothing``,
    ``pair_smoothing``: the build's modes."""
    """Ingest a ``rows``-record file in a child process; its wall time and peak RSS."""
    export = folder / f"neiss_synthetic_{rows}.csv"
    if not export.exists():
        write_neiss_export(export, n_reports=rows, seed=rows, style="yearly")
    home = folder / f"home_{rows}"
    shutil.rmtree(home, ignore_errors=True)
    home.mkdir(parents=True)
    start = time.perf_counter()
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    before, cpu_before = usage.ru_maxrss, usage.ru_utime + usage.ru_stime
    env = dict(os.environ, PYTHONPATH=str(code)) if code else None
    done = subprocess.run([sys.executable, "-c", CHILD, str(home / "warehouse.duckdb"), str(export),
                           "-" if build is None else build, str(home / "priors"), types, smoothing, pair_smoothing],
                          capture_output=True, text=True, env=env, cwd=str(code) if code else None)
    if done.returncode:
        raise SystemExit(f"ingest of {export} failed:\n{done.stderr[-2000:]}")
    seconds = time.perf_counter() - start
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    peak_kib, cpu = usage.ru_maxrss, usage.ru_utime + usage.ru_stime - cpu_before
    batch = json.loads(done.stdout.strip().splitlines()[-1])
    return {"rows": rows, "file_mib": round(export.stat().st_size / 2**20, 1), "seconds": round(seconds, 2), "cpu_seconds": round(cpu, 2),
            "load_average": round(os.getloadavg()[0], 1),
            "peak_rss_mib": round(max(peak_kib, before) / 1024, 1), "rows_read": batch["rows_read"],
            "rows_loaded": batch["rows_loaded"], "rows_rejected": batch["rows_rejected"],
            "rows_duplicate": batch["rows_duplicate"], "ingest_seconds": round(batch["ingest_seconds"], 2),
            **({"build_seconds": round(batch["build_seconds"], 2), "populations": batch["populations"],
                "types": types or "cut,fire,fall", "smoothing": f"{smoothing}/{pair_smoothing}"}
               if "build_seconds" in batch else {}),
            "code": str(code) if code else "this checkout"}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rows", default="250000,1000000", help="comma-separated sizes (default 250000,1000000)")
    parser.add_argument("--dir", default="/tmp/homerisk-scale", help="where the files and warehouses go")
    parser.add_argument("--build", action="store_true", help="also build a prior version in the same child")
    parser.add_argument("--populations", default="", help="with --build: comma-separated populations (default: all only)")
    parser.add_argument("--types", default="", help="with --build: comma-separated accident types (default cut,fire,fall)")
    parser.add_argument("--smoothing", default="laplace", help="with --build: the object smoothing mode")
    parser.add_argument("--pair-smoothing", default="laplace", help="with --build: the pair smoothing mode")
    parser.add_argument("--code", default=None, help="run the child on the packages of this checkout (before/after figures)")
    args = parser.parse_args(argv)
    folder = Path(args.dir)
    folder.mkdir(parents=True, exist_ok=True)
    # sizes in increasing order: RUSAGE_CHILDREN keeps the largest child's peak so far
    for rows in sorted(int(r) for r in args.rows.split(",")):
        print(json.dumps(measure(rows, folder, args.populations if args.build else None,
                                 Path(args.code).resolve() if args.code else None, args.types,
                                 args.smoothing, args.pair_smoothing)), flush=True)


if __name__ == "__main__":
    main()
