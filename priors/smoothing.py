"""Smoothing modes: every mode is ``(count + strength·prior) / (total + strength)``.

- ``laplace`` (the paper, DESIGN §1): prior = 1/N, strength = k·N, i.e. ``(count + k) / (total + k·N)``.
- ``empirical-bayes``: prior = the type's pooled rate ``p_a = Σ count / Σ total`` over objects,
  strength ``m_a`` fitted by maximising the beta-binomial marginal likelihood of the objects' counts.
- pairs ``laplace``: as above over the pair's reports; pairs ``shrunk``: prior = the mean of the
  two objects' smoothed single risks, strength fitted the same way over the pairs.
"""
from __future__ import annotations

import numpy as np
import pyarrow as pa

OBJECT_MODES = ("laplace", "empirical-bayes", "hierarchical")   # hierarchical: priors.hierarchy
PAIR_MODES = ("laplace", "shrunk", "hierarchical")
STRENGTH_BOUNDS = (1e-3, 1e6)
RATE_FLOOR = 1e-6


def pooled_rate(count: np.ndarray, total: np.ndarray) -> float:
    """Σ count / Σ total, kept inside (0, 1) so that a beta prior exists."""
    n = float(np.sum(total))
    p = float(np.sum(count)) / n if n > 0 else 0.5
    return float(np.clip(p, RATE_FLOOR, 1 - RATE_FLOOR))


def fit_strength(count: np.ndarray, total: np.ndarray, prior: np.ndarray | float,
                 log_prior: tuple[float, float] | None = None) -> float:
    """The beta-binomial strength m maximising Σ log BB(count | total, m·prior, m·(1−prior)).
    ``log_prior = (mean, sd)``: maximise that plus a normal log-density of ``log m`` instead (a
    hyper-prior, for groups with few objects; no rows then gives ``exp(mean)``).

    Marginal likelihood rather than cross-validation: one 1-D optimisation on sufficient
    statistics, deterministic, fast on millions of reports, and it needs no held-out data.
    Rows with total 0 carry no information and are ignored. Returns a value in STRENGTH_BOUNDS.
    """
    count = np.asarray(count, dtype=np.float64)
    total = np.asarray(total, dtype=np.float64)
    prior = np.clip(np.broadcast_to(np.asarray(prior, dtype=np.float64), count.shape), RATE_FLOOR, 1 - RATE_FLOOR)
    keep = total > 0
    c, n, q = count[keep], total[keep], prior[keep]
    if c.size == 0:
        return float(np.exp(log_prior[0])) if log_prior is not None else float(STRENGTH_BOUNDS[1])
    from scipy.optimize import minimize_scalar  # lazy: scipy.optimize (~1 s) only for a fit, not every 'priors build'

    def neg_loglik(log_m: float) -> float:
        penalty = 0.0 if log_prior is None else 0.5 * ((log_m - log_prior[0]) / log_prior[1]) ** 2
        return penalty - _log_marginal(c, n, q, np.exp(log_m))

    lo, hi = np.log(STRENGTH_BOUNDS[0]), np.log(STRENGTH_BOUNDS[1])
    res = minimize_scalar(neg_loglik, bounds=(lo, hi), method="bounded", options={"xatol": 1e-4})
    return float(np.exp(res.x))


def _log_marginal(c: np.ndarray, n: np.ndarray, q: np.ndarray, m: float) -> float:
    from scipy.special import betaln  # lazy: scipy.special (~0.5 s) only for a fit

    a, b = m * q, m * (1 - q)
    return float(np.sum(betaln(c + a, n - c + b) - betaln(a, b)))


def log_marginal(count: np.ndarray, total: np.ndarray, prior: np.ndarray | float, strength: float) -> float:
    """Σ log BB(count | total, m·prior, m·(1−prior)) up to the binomial coefficients (which do not
    depend on the prior): what :func:`fit_strength` maximises, to compare priors."""
    count = np.asarray(count, dtype=np.float64)
    total = np.asarray(total, dtype=np.float64)
    prior = np.clip(np.broadcast_to(np.asarray(prior, dtype=np.float64), count.shape), RATE_FLOOR, 1 - RATE_FLOOR)
    keep = total > 0
    return _log_marginal(count[keep], total[keep], prior[keep], strength)


def object_priors(types: tuple[str, ...], k: float, mode: str, counts: pa.Table | None = None) -> dict[str, dict]:
    """Per type ``{prior_mean, strength}`` for the object table. ``counts`` (object_counts rows:
    ``accident_type, count, total``) is needed for empirical-bayes."""
    n_types = len(types)
    if mode == "laplace":
        return {t: {"prior_mean": 1.0 / n_types, "strength": k * n_types} for t in types}
    if mode != "empirical-bayes":
        raise ValueError(f"unknown smoothing mode {mode!r}")
    kind, c, n = _count_arrays(counts)
    out = {}
    for t in types:
        sel = kind == t
        p = pooled_rate(c[sel], n[sel])
        out[t] = {"prior_mean": p, "strength": fit_strength(c[sel], n[sel], p)}
    return out


def _count_arrays(counts: pa.Table) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``accident_type``, ``count`` and ``total`` of a counts table as numpy arrays."""
    cols = counts.select(["accident_type", "count", "total"]).to_pydict()
    return (np.asarray(cols["accident_type"], dtype=object), np.asarray(cols["count"], dtype=np.float64),
            np.asarray(cols["total"], dtype=np.float64))


def pair_priors(types: tuple[str, ...], k: float, mode: str, counts: pa.Table | None = None,
                prior_means: np.ndarray | None = None) -> dict[str, dict]:
    """Per type ``{prior_mean, strength, shrink_to_objects}`` for the pair table. For ``shrunk``,
    ``counts`` (pair_counts rows) and ``prior_means`` (the mean single risk of each row's two
    objects, same order) fit the strength; ``prior_mean`` is then the type's mean fallback."""
    n_types = len(types)
    if mode == "laplace":
        return {t: {"prior_mean": 1.0 / n_types, "strength": k * n_types, "shrink_to_objects": False} for t in types}
    if mode != "shrunk":
        raise ValueError(f"unknown pair smoothing mode {mode!r}")
    kind, c, n = _count_arrays(counts)
    q = np.asarray(prior_means, dtype=np.float64)
    out = {}
    for t in types:
        sel = kind == t
        out[t] = {"prior_mean": None, "strength": fit_strength(c[sel], n[sel], q[sel]) if sel.any() else float(k * n_types),
                  "shrink_to_objects": True}
    return out


def smooth(count: np.ndarray, total: np.ndarray, prior: np.ndarray | float, strength: float) -> np.ndarray:
    """``(count + strength·prior) / (total + strength)``, vectorised (the SQL formula, for evaluation)."""
    return (np.asarray(count, dtype=np.float64) + strength * np.asarray(prior, dtype=np.float64)) / (
        np.asarray(total, dtype=np.float64) + strength)
