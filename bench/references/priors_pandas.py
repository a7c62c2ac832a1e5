"""The prior tables (DESIGN §1, §4) computed with pandas: single and pair counts, the share
filter and Laplace smoothing. The yardstick for the project's DuckDB path.

Grain of the inputs: ``report_objects`` one row per (report, object) a report involves (an
object named twice by a report counts once); ``report_types`` one row per (report, accident
type) that a rule assigned. Grain of the outputs: ``object_risk`` one row per (object, type),
``pair_risk`` one row per (object_a < object_b, type) for pairs seen together in a report.
"""
from __future__ import annotations

import numpy as np
import pandas as pd


def object_risk(report_objects: pd.DataFrame, report_types: pd.DataFrame, n_reports: int,
                types: tuple[str, ...], *, k: float = 1.0, min_share: float = 0.005,
                objects: list[str] | None = None, reason=None) -> pd.DataFrame:
    """``count(o,a)``, ``total(o)``, ``share``, ``risk_raw``, ``risk``, ``excluded`` and its reason.

    ``objects`` (default: those seen) lists the objects to report, seen or not; an object with
    no report, or whose share is below ``min_share``, is excluded, with the reason worded by
    ``reason(total, share, min_share)``.
    """
    ro = report_objects[["report_id", "object"]].drop_duplicates()
    rt = report_types[["report_id", "accident_type"]].drop_duplicates()
    rt = rt[rt["accident_type"].isin(types)]
    totals = ro.groupby("object").size().rename("total")
    counts = ro.merge(rt, on="report_id").groupby(["object", "accident_type"]).size().rename("count")
    names = sorted(set(totals.index) | set(objects or ()))
    grid = pd.MultiIndex.from_product([names, list(types)], names=["object", "accident_type"])
    table = counts.reindex(grid, fill_value=0).reset_index()
    table["total"] = table["object"].map(totals).fillna(0).astype("int64")
    table["count"] = table["count"].astype("int64")
    table["share"] = table["total"] / n_reports if n_reports else 0.0
    table["risk_raw"] = (table["count"] / table["total"]).where(table["total"] > 0)
    table["risk"] = (table["count"] + k) / (table["total"] + k * len(types))
    table["excluded"] = (table["total"] == 0) | (table["share"] < min_share)
    words = reason or default_reason
    table["exclusion_reason"] = [words(n, s, min_share) if x else None
                                 for n, s, x in zip(table["total"], table["share"], table["excluded"])]
    return table[["object", "accident_type", "count", "total", "share", "risk_raw", "risk",
                  "excluded", "exclusion_reason"]]


def default_reason(total: int, share: float, min_share: float) -> str:
    """The words the project's build uses (``priors/sql/object_risk.sql``)."""
    return "no reports" if total == 0 else f"share {share:.6f} below min_share {min_share!r}"


def pair_risk(report_objects: pd.DataFrame, report_types: pd.DataFrame, types: tuple[str, ...],
              *, k: float = 1.0) -> pd.DataFrame:
    """``count(o1,o2,a)``, ``total(o1,o2)`` over reports that involve both, and ``phi``."""
    ro = report_objects[["report_id", "object"]].drop_duplicates()
    multi = ro[ro.duplicated("report_id", keep=False)]
    pairs = multi.merge(multi, on="report_id", suffixes=("_a", "_b"))
    pairs = pairs[pairs["object_a"] < pairs["object_b"]]
    totals = pairs.groupby(["object_a", "object_b"]).size().rename("total")
    rt = report_types[["report_id", "accident_type"]].drop_duplicates()
    rt = rt[rt["accident_type"].isin(types)]
    counts = pairs.merge(rt, on="report_id").groupby(["object_a", "object_b", "accident_type"]).size()
    grid = pd.MultiIndex.from_tuples(
        [(a, b, t) for a, b in totals.index for t in types], names=["object_a", "object_b", "accident_type"])
    table = counts.rename("count").reindex(grid, fill_value=0).reset_index()
    table["total"] = totals.reindex(pd.MultiIndex.from_frame(table[["object_a", "object_b"]])).to_numpy()
    table["count"] = table["count"].astype("int64")
    table["total"] = table["total"].astype("int64")
    table["phi"] = (table["count"] + k) / (table["total"] + k * len(types))
    return table[["object_a", "object_b", "accident_type", "count", "total", "phi"]]


def in_population(fields: pd.DataFrame, population) -> np.ndarray:
    """Which reports (rows of ``fields``: report_id, age_years, location, sex) a
    ``priors.populations.Population`` keeps: a condition that is set never keeps a null field."""
    keep = np.ones(len(fields), dtype=bool)
    if population.locations is not None:
        keep &= fields["location"].isin(population.locations).to_numpy(dtype=bool)
    if population.sexes is not None:
        keep &= fields["sex"].isin(population.sexes).to_numpy(dtype=bool)
    age = pd.to_numeric(fields["age_years"], errors="coerce").to_numpy(dtype=float, na_value=np.nan)
    if population.age_min is not None:
        keep &= age >= population.age_min
    if population.age_max is not None:
        keep &= age < population.age_max
    return keep


def by_population(report_objects: pd.DataFrame, report_types: pd.DataFrame, fields: pd.DataFrame, populations,
                  types: tuple[str, ...], *, k: float = 1.0, min_share: float = 0.005,
                  objects: list[str] | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Both tables for each population (a ``population`` column first), each computed within
    its population: its reports, its counts, its share filter."""
    singles, pairs = [], []
    for population in populations:
        ids = fields.loc[in_population(fields, population), "report_id"]
        ro = report_objects[report_objects["report_id"].isin(ids)]
        rt = report_types[report_types["report_id"].isin(ids)]
        singles.append(object_risk(ro, rt, len(ids), types, k=k, min_share=min_share, objects=objects)
                       .assign(population=population.name))
        pairs.append(pair_risk(ro, rt, types, k=k).assign(population=population.name))
    return pd.concat(singles, ignore_index=True), pd.concat(pairs, ignore_index=True)


def compare(expected: pd.DataFrame, actual: pd.DataFrame, keys: list[str]) -> list[str]:
    """Differences between two prior tables (sorted by ``keys``, same columns); [] when identical.

    Integers and strings must be equal; doubles equal to 1e-12 relative (the two engines may sum
    in another order).
    """
    problems = []
    missing = set(expected.columns) - set(actual.columns)
    if missing:
        return [f"columns missing: {sorted(missing)}"]
    a = expected.sort_values(keys, ignore_index=True)
    b = actual[list(expected.columns)].sort_values(keys, ignore_index=True)
    if len(a) != len(b):
        problems.append(f"{len(a)} rows expected, {len(b)} found")
        return problems
    for column in a.columns:
        x, y = a[column], b[column]
        if pd.api.types.is_float_dtype(x) or pd.api.types.is_float_dtype(y):
            xv, yv = x.to_numpy(dtype=float), y.to_numpy(dtype=float)
            same = np.isclose(xv, yv, rtol=1e-12, atol=0.0) | (np.isnan(xv) & np.isnan(yv))
        else:
            same = (x.astype(object).where(x.notna(), None).to_numpy()
                    == y.astype(object).where(y.notna(), None).to_numpy())
        if not same.all():
            first = int(np.flatnonzero(~same)[0])
            problems.append(f"{column}: {int((~same).sum())} rows differ, e.g. {a.loc[first, keys].tolist()}: "
                            f"{x.iloc[first]!r} vs {y.iloc[first]!r}")
    return problems
