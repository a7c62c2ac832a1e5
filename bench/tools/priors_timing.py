"""Timing the priors on a large synthetic warehouse: ``python -m bench.tools.priors_timing --reports 1000000``.

Prints one JSON object: seconds (wall and CPU) to build, to evaluate, to load a version, and per
``phi_tensor`` / ``risk_matrix`` call for a 50-object scene.
"""
from __future__ import annotations

import argparse
import json
import resource
import tempfile
import time
from pathlib import Path

import duckdb

from priors.build import build_priors
from priors.evaluate import evaluate_priors
from priors.store import PriorStore
from priors.vocabulary import load_vocabulary
from warehouse.sqlfiles import read_sql

SQL = Path(__file__).resolve().parent / "sql"
TYPES = ["cut", "fire", "fall"]


def _sql(name: str) -> str:
    return (SQL / f"{name}.sql").read_text(encoding="utf-8")


def write_synthetic_warehouse(path: Path, n_reports: int) -> None:
    """A deterministic warehouse of ``n_reports`` reports over the default vocabulary's codes."""
    vocab = load_vocabulary()
    codes = sorted({int(v) for _, m, v in vocab.rows if m == "product_code"}) + list(range(90000, 90100))
    con = duckdb.connect(str(path), config={"autoinstall_known_extensions": False})
    try:
        con.execute(read_sql("schema.sql"))
        con.execute("insert into batches (source, profile, file, sha256, bytes, rows_read, rows_loaded, rows_rejected, "
                    "rows_duplicate, loaded_at) values ('bench', 'bench', 'synthetic', ?, 0, ?, ?, 0, 0, now())",
                    [f"synthetic-{n_reports}", n_reports, n_reports])
        con.execute(_sql("synthetic_reports"), [n_reports])
        con.execute(_sql("synthetic_products"), [n_reports, codes])
        con.execute(_sql("synthetic_types"), [TYPES])
    finally:
        con.close()


def _clock():
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return time.perf_counter(), usage.ru_utime + usage.ru_stime


def timed(func, *args, **kwargs):
    wall0, cpu0 = _clock()
    out = func(*args, **kwargs)
    wall1, cpu1 = _clock()
    return out, {"wall_s": round(wall1 - wall0, 3), "cpu_s": round(cpu1 - cpu0, 3)}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--reports", type=int, default=1_000_000)
    parser.add_argument("--folds", type=int, default=5)
    parser.add_argument("--versions", type=int, default=0,
                        help="then publish this many more versions: does a publish slow down as the store grows?")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        db, priors = Path(tmp) / "warehouse.duckdb", Path(tmp) / "priors"
        _, t_gen = timed(write_synthetic_warehouse, db, args.reports)
        built, t_build = timed(build_priors, db, priors)
        _, t_eb = timed(build_priors, db, priors, smoothing="empirical-bayes", pair_smoothing="shrunk")
        ev, t_eval = timed(evaluate_priors, db, folds=args.folds)
        prior, t_load = timed(PriorStore(priors).load, built["version"])
        labels = list(prior.object_risk["object"].unique()[:50])
        n = 200
        _, t_phi = timed(lambda: [prior.phi_tensor(labels) for _ in range(n)])
        _, t_risk = timed(lambda: [prior.risk_matrix(labels) for _ in range(n)])
        growth = {}
        for i in range(args.versions):       # each publish links every published file into a new generation
            _, t = timed(build_priors, db, priors, k=2.0 + i)
            if i in (0, args.versions - 1):
                growth[f"build_with_{i + 2}_versions_published"] = t
    print(json.dumps({
        "reports": args.reports, "objects": built["objects"], "pairs": built["pairs"],
        "cases": ev["cases"], "pair_cases": ev["pair_cases"],
        "generate": t_gen, "build_laplace": t_build, "build_empirical_bayes_shrunk": t_eb,
        f"evaluate_{args.folds}_folds": t_eval, "load_version": t_load,
        "phi_tensor_50_ms": round(1000 * t_phi["wall_s"] / n, 3), "risk_matrix_50_ms": round(1000 * t_risk["wall_s"] / n, 3),
        **growth,
    }, indent=2))


if __name__ == "__main__":
    main()
