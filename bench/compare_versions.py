"""Compare the tables of two prior versions, possibly of two stores (e.g. the default build before
and after a change): every column but the national float figures must be equal exactly; those are
compared by their largest relative difference (DuckDB's parallel sums differ in the last bits
between any two builds).

    python -m bench.compare_versions PRIORS_DIR_A VERSION_A PRIORS_DIR_B VERSION_B

Prints one JSON object: per table ``rows_a, rows_b, exact_columns_equal, national_max_relative_difference,
national_nulls_equal``; exits 1 when a table differs beyond that.
"""
from __future__ import annotations

import json
import sys

import numpy as np

from priors.store import PriorStore

NATIONAL = ("national_estimate", "national_estimate_cv", "national_total", "national_total_cv",
            "share_weighted", "share_weighted_se")


def compare(dir_a, version_a, dir_b, version_b) -> dict:
    a, b = PriorStore(dir_a).load(version_a), PriorStore(dir_b).load(version_b)
    out = {}
    for table in ("object_risk", "pair_risk"):
        ta, tb = a.rows(table, every_population=True), b.rows(table, every_population=True)
        exact = [c for c in ta.columns if c not in NATIONAL]
        same_shape = list(ta.columns) == list(tb.columns) and len(ta) == len(tb)
        worst, nulls = 0.0, True
        if same_shape:
            for c in NATIONAL:
                x, y = ta[c].to_numpy(dtype=float), tb[c].to_numpy(dtype=float)
                nulls &= bool(np.array_equal(np.isnan(x), np.isnan(y)))
                both = ~np.isnan(x) & ~np.isnan(y)
                if both.any():
                    worst = max(worst, float(np.max(np.abs(x[both] - y[both]) / np.maximum(np.abs(x[both]), 1e-300))))
        out[table] = {"rows_a": len(ta), "rows_b": len(tb),
                      "exact_columns_equal": bool(same_shape and ta[exact].reset_index(drop=True).equals(tb[exact].reset_index(drop=True))),
                      "national_max_relative_difference": worst, "national_nulls_equal": nulls}
    return out


def main(argv=None) -> None:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 4:
        raise SystemExit(__doc__)
    out = compare(*args)
    print(json.dumps(out))
    ok = all(t["exact_columns_equal"] and t["national_nulls_equal"] and t["national_max_relative_difference"] < 1e-12
             for t in out.values())
    raise SystemExit(0 if ok else 1)


if __name__ == "__main__":
    main()
