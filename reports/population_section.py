"""The report's per-population table (DESIGN §1b): for each population of a version, the objects
with the largest national estimate per accident type, with counts, risk, the estimate's 95 %
confidence interval and CV; estimates CPSC's rule calls unstable are greyed out, as CPSC
publishes them."""
from __future__ import annotations

import math

from priors.national import with_intervals

TOP = 5


def population_tables(prior, types, top: int = TOP) -> list[dict]:
    """One entry per population (``all`` first): ``name, definition, reports, weighted, rows`` where
    rows (per type, top ``top`` objects with a report, by national estimate, else by count) carry
    ``type, object, count, total, risk, estimate, low, high, cv, unstable, reason``."""
    sizes = prior.manifest.get("populations") or {}
    out = []
    for name in prior.populations:
        frame = with_intervals(prior.population(name).object_risk)
        weighted = bool(frame["national_estimate"].notna().any())
        seen = frame[frame["total"] > 0]
        rows = []
        for kind in types:
            part = seen[seen["accident_type"] == kind]
            key = "national_estimate" if weighted else "count"
            for r in part.sort_values([key, "object"], ascending=[False, True]).head(top).to_dict("records"):
                rows.append({"type": kind, "object": r["object"], "count": int(r["count"]), "total": int(r["total"]),
                             "risk": r["risk"], "estimate": _value(r["national_estimate"]),
                             "low": _value(r["national_estimate_low"]), "high": _value(r["national_estimate_high"]),
                             "cv": _value(r["national_estimate_cv"]), "unstable": bool(r["unstable"]) if weighted else False,
                             "reason": r["unstable_reason"] if isinstance(r["unstable_reason"], str) else None})
        out.append({"name": name, "definition": _definition(prior.population_defs[name]),
                    "reports": (sizes.get(name) or {}).get("reports"), "weighted": weighted, "rows": rows})
    return out


def _value(x):
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else float(x)


def _definition(d: dict) -> str:
    """``location home, age ≥ 65`` (``every report`` for none)."""
    parts = []
    if d.get("locations"):
        parts.append("location " + " or ".join(d["locations"]))
    if d.get("age_min") is not None and d.get("age_max") is not None:
        parts.append(f"age {d['age_min']:g}–{d['age_max']:g}")
    elif d.get("age_min") is not None:
        parts.append(f"age ≥ {d['age_min']:g}")
    elif d.get("age_max") is not None:
        parts.append(f"age < {d['age_max']:g}")
    if d.get("sexes"):
        parts.append("sex " + " or ".join(d["sexes"]))
    return ", ".join(parts) or "every report"
