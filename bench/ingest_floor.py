"""What ingest cannot go below: ``python -m bench.ingest_floor [--reports 1000000] [--dir DIR]``.

On the rebuild's resampled export (``bench.rebuild.export``: the same seed and rows), times with
DuckDB alone, one JSON line per step (wall and CPU seconds of this process, every thread; the
load average): the CSV parsed and counted, the CSV parsed with three of its columns read, one plain
``create table … as from read_csv(…)`` of all its columns into a durable file (and a checkpoint),
and a sha256 of the file. Each step runs twice; the second is the warm figure. The project's ingest
does all of these and more (checks, types, products, rule values, a staged copy), so the sum is a
floor for ``rebuild_seconds_1m`` (docs/benchmarks.md, "What bounds the targets")."""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import sys
import time
from pathlib import Path

import duckdb

from bench.rebuild import export


def _timed(step: str, call) -> dict:
    wall, cpu = time.perf_counter(), time.process_time()
    call()
    return {"step": step, "wall_s": round(time.perf_counter() - wall, 2), "cpu_s": round(time.process_time() - cpu, 2),
            "load": round(os.getloadavg()[0], 1)}


def _sha256(path: Path) -> None:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for chunk in iter(lambda: handle.read(8 << 20), b""):
            digest.update(chunk)


def steps(csv: Path, scratch: Path) -> list[dict]:
    """The floor's steps, twice each."""
    source = f"read_csv('{csv}', all_varchar=true, header=true)"
    memory = duckdb.connect(config={"autoinstall_known_extensions": False})
    out = []
    for _ in range(2):
        out.append(_timed("read_csv, count(*)", lambda: memory.sql(f"select count(*) from {source}").fetchall()))
        out.append(_timed("read_csv, three columns read", lambda: memory.sql(
            f"select max(length(Narrative)), max(Diagnosis), max(Product_1) from {source}").fetchall()))
        shutil.rmtree(scratch, ignore_errors=True)
        scratch.mkdir(parents=True)
        durable = duckdb.connect(str(scratch / "floor.duckdb"), config={"autoinstall_known_extensions": False})
        out.append(_timed("read_csv into a durable table, all columns",
                          lambda: (durable.execute(f"create table t as from {source}"), durable.execute("checkpoint"))))
        durable.close()
        out.append(_timed("sha256 of the file", lambda: _sha256(csv)))
    shutil.rmtree(scratch, ignore_errors=True)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.ingest_floor", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reports", type=int, default=1_000_000)
    parser.add_argument("--dir", type=Path, default=Path("/tmp/homerisk-rebuild"),
                        help="where the export is kept (shared with bench.rebuild)")
    args = parser.parse_args(argv)
    csv = export(args.dir, args.reports)
    for row in steps(csv, args.dir / "floor"):
        print(json.dumps({"reports": args.reports, "csv_mb": round(csv.stat().st_size / 2**20, 1), **row}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
