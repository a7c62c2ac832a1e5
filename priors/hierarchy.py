"""Hierarchical smoothing: object → product family → the type's base rate (``--smoothing hierarchical``).

Every level is the empirical-Bayes formula of :mod:`priors.smoothing`, ``(count + m·prior) / (total + m)``,
its strength ``m`` fitted by the beta-binomial marginal likelihood (:func:`smoothing.fit_strength`):

- family: ``f(F,a)`` = the family's pooled counts shrunk towards the base rate ``p_a``;
- object: ``R(o,a)`` = its counts shrunk towards its family's rate *without its own reports*
  (leave-one-out, so an object alone in its family, or without one, falls back to ``p_a``, and a big
  object does not pull its own prior towards itself), blended in log-odds with ``p_a`` by a weight
  ``w_a`` per type (:data:`BLEND_GRID`, by marginal likelihood: how far a type follows its families);
  the object strength is fitted per family (:func:`family_strengths`: marginal likelihood of the
  family's objects with a log-normal hyper-prior centred on the type's strength);
- population P: its object counts shrink towards ``all``'s risk of the object moved by how P differs
  from ``all`` within the object's family, in log-odds: ``logit R_all(o) + logit f_P(F∖o) − logit f_all(F∖o)``,
  where ``f_P`` is P's family rate shrunk towards ``all``'s family rate moved by P's overall difference
  in log-odds (``logit p_P − logit p_all``), its strength fitted likewise;
- pairs (:func:`pair_priors`): a pair shrinks towards a mix of the max and the mean of its two
  objects' risks in log-odds (:func:`combine`), and where both objects are rare, towards its family
  pair's rate (the pooled pairs of the same two families).

Arrays only (objects × types), so the build and ``priors evaluate`` use the same code.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from priors import smoothing

LOGIT_FLOOR = smoothing.RATE_FLOOR


def logit(p: np.ndarray) -> np.ndarray:
    p = np.clip(p, LOGIT_FLOOR, 1 - LOGIT_FLOOR)
    return np.log(p) - np.log1p(-p)


def expit(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def _family_sums(values: np.ndarray, family: np.ndarray, n_families: int) -> np.ndarray:
    """Σ over the objects of each family (rows of ``values``; objects without family left out)."""
    has = family >= 0
    values = values.reshape(len(family), -1)
    out = np.zeros((n_families, values.shape[1]))
    np.add.at(out, family[has], values[has])
    return out


@dataclass(frozen=True)
class Fit:
    """One population's fit: per object the prior and the risk, per type the strengths."""

    base: np.ndarray            # [T] the pooled rate p_a
    family_strength: np.ndarray  # [T]
    strength: np.ndarray        # [T] the object level's, over all objects (the families' hyper-prior centre)
    family_rate: np.ndarray     # [F, T] the family's smoothed rate (all its objects)
    family_loo: np.ndarray      # [O, T] the object's family rate without its own reports (base where none)
    prior: np.ndarray           # [O, T]
    risk: np.ndarray            # [O, T]
    object_strength: np.ndarray  # [O, T] the strength of each object's row (its family's)
    blend: np.ndarray           # [T] the family level's weight in the object prior (log-odds; fitted per type, a population's too)

    def record(self, types, families: list[str], prior: str) -> dict:
        """The manifest's smoothing record: per type its levels, per family its rates."""
        return {"types": {t: {"prior": prior, "prior_mean": float(self.base[i]),
                              "family_strength": float(self.family_strength[i]), "strength": float(self.strength[i]),
                              "family_blend": float(self.blend[i])}
                          for i, t in enumerate(types)},
                "families": {f: {t: float(self.family_rate[j, i]) for i, t in enumerate(types)}
                             for j, f in enumerate(families)}}


def _loo_rate(fam_count, fam_total, count, total, family, strength, target) -> np.ndarray:
    """Per object its family's smoothed rate without the object's own counts; ``target`` [O, T]
    the family level's prior for each object, used alone where the object has no family."""
    rate = target.copy()
    has = family >= 0
    c = fam_count[family[has]] - count[has]
    n = (fam_total[family[has]] - total[has])[:, None]
    rate[has] = smoothing.smooth(c, n, target[has], strength[None, :])
    return rate


BLEND_GRID = tuple(np.linspace(0.0, 1.0, 11))   # w: logit prior = w·logit family rate + (1 − w)·logit p_a
FAMILY_STRENGTH_SD = 1.0   # hyper-prior: sd of a family's log strength around its type's log strength


def blend_prior(count: np.ndarray, total: np.ndarray, family_rate: np.ndarray,
                base: float | np.ndarray) -> tuple[float, np.ndarray]:
    """``(w, prior)`` for one type: ``prior = expit(w·logit family_rate + (1 − w)·logit base)`` with
    ``w`` in :data:`BLEND_GRID` maximising the objects' marginal likelihood (each at its fitted strength)."""
    best = None
    for w in BLEND_GRID:
        prior = expit(w * logit(family_rate) + (1 - w) * logit(np.asarray(base)))
        loglik = smoothing.log_marginal(count, total, prior, smoothing.fit_strength(count, total, prior))
        if best is None or loglik > best[0] + 1e-9:
            best = (loglik, float(w), prior)
    return best[1], best[2]


def family_strengths(count: np.ndarray, total: np.ndarray, prior: np.ndarray, family: np.ndarray,
                     centre: float) -> np.ndarray:
    """Per object [O] the object-level strength of its family, for one type: the maximum of the
    family's objects' beta-binomial marginal likelihood plus a normal log-prior on ``log m``
    (mean ``log centre``, sd :data:`FAMILY_STRENGTH_SD`), so a family with few reports stays near
    the type's strength; objects without a family get ``centre``."""
    out = np.full(len(family), float(centre))
    for f in np.unique(family[family >= 0]):
        chosen = family == f
        out[chosen] = smoothing.fit_strength(count[chosen], total[chosen], prior[chosen],
                                             log_prior=(np.log(centre), FAMILY_STRENGTH_SD))
    return out


def _object_level(count, total, prior, family):
    """Type strengths [T] over all objects and per object its family's strength [O, T]."""
    n_types = count.shape[1]
    strength = np.array([smoothing.fit_strength(count[:, t], total, prior[:, t]) for t in range(n_types)])
    per_object = np.stack([family_strengths(count[:, t], total, prior[:, t], family, strength[t])
                           for t in range(n_types)], axis=1)
    return strength, per_object


def fit_all(count: np.ndarray, total: np.ndarray, family: np.ndarray, n_families: int) -> Fit:
    """The ``all`` population (or any population fitted on its own): ``count`` [O, T], ``total`` [O],
    ``family`` [O] (index, -1 = none)."""
    n_types = count.shape[1]
    base = np.array([smoothing.pooled_rate(count[:, t], total) for t in range(n_types)])
    fam_c, fam_n = _family_sums(count, family, n_families), _family_sums(total, family, n_families)[:, 0]
    fam_strength = np.array([smoothing.fit_strength(fam_c[:, t], fam_n, base[t]) for t in range(n_types)])
    fam_rate = smoothing.smooth(fam_c, fam_n[:, None], base[None, :], fam_strength[None, :])
    loo = _loo_rate(fam_c, fam_n, count, total, family, fam_strength, np.broadcast_to(base, count.shape).copy())
    blends = [blend_prior(count[:, t], total, loo[:, t], base[t]) for t in range(n_types)]
    blend, prior = np.array([b[0] for b in blends]), np.stack([b[1] for b in blends], axis=1)
    strength, per_object = _object_level(count, total, prior, family)
    risk = smoothing.smooth(count, total[:, None], prior, per_object)
    return Fit(base, fam_strength, strength, fam_rate, loo, prior, risk, per_object, blend)


def fit_population(count: np.ndarray, total: np.ndarray, family: np.ndarray, n_families: int, parent: Fit) -> Fit:
    """A population below ``all`` (``parent``): same arrays, the population's own counts."""
    n_types = count.shape[1]
    base = np.array([smoothing.pooled_rate(count[:, t], total) for t in range(n_types)])
    shift = logit(base) - logit(parent.base)                                   # [T]
    target = expit(logit(parent.family_loo) + shift[None, :])                  # [O, T] the family level's prior
    fam_c, fam_n = _family_sums(count, family, n_families), _family_sums(total, family, n_families)[:, 0]
    fam_target = expit(logit(parent.family_rate) + shift[None, :])             # [F, T]
    fam_strength = np.array([smoothing.fit_strength(fam_c[:, t], fam_n, fam_target[:, t]) for t in range(n_types)])
    fam_rate = smoothing.smooth(fam_c, fam_n[:, None], fam_target, fam_strength[None, :])
    loo = _loo_rate(fam_c, fam_n, count, total, family, fam_strength, target)
    moved = [blend_prior(count[:, t], total, expit(logit(parent.risk[:, t]) + logit(loo[:, t]) - logit(parent.family_loo[:, t])),
                         parent.risk[:, t]) for t in range(n_types)]
    blend, prior = np.array([b[0] for b in moved]), np.stack([b[1] for b in moved], axis=1)
    strength, per_object = _object_level(count, total, prior, family)
    risk = smoothing.smooth(count, total[:, None], prior, per_object)
    return Fit(base, fam_strength, strength, fam_rate, loo, prior, risk, per_object, blend)


MIX_GRID = (0.0, 0.25, 0.5, 0.75, 1.0)                 # weight of the larger single risk against the mean
SHIFT_GRID = (-0.5, -0.25, 0.0, 0.25, 0.5)             # the pairs' offset from their combined objects, log-odds
FAMILY_PAIR_GRID = (0.01, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0, np.inf)   # τ: the family pair's weight per report of the objects


COMBINE_SPACE = "log-odds"   # the manifest's pairs.combine; versions without it combined probabilities
MODEL = 2   # params.hierarchy of a hierarchical build (in its version id): 2 = family blend, family
            # strengths, pairs combined in log-odds; hierarchical versions without it are model 1


def combine(risk_a: np.ndarray, risk_b: np.ndarray, mix: np.ndarray | float, space: str = COMBINE_SPACE,
            shift: np.ndarray | float = 0.0) -> np.ndarray:
    """A pair's prior from its two objects' risks: ``mix·max + (1 − mix)·mean`` (per type) of their
    log-odds, plus ``shift`` (the pairs' own offset in log-odds); ``space="probability"``: of the
    risks themselves, without shift, as model 1 did."""
    if space == "probability":
        return mix * np.maximum(risk_a, risk_b) + (1 - mix) * (risk_a + risk_b) / 2
    la, lb = logit(risk_a), logit(risk_b)
    return expit(mix * np.maximum(la, lb) + (1 - mix) * (la + lb) / 2 + shift)


def pair_priors(count: np.ndarray, total: np.ndarray, risk_a: np.ndarray, risk_b: np.ndarray,
                support: np.ndarray, family_pair: np.ndarray) -> dict:
    """Priors of distinct pairs (rows): ``count`` [P, T], ``total`` [P], the two objects' risks [P, T],
    ``support`` [P] the larger of the two objects' totals, ``family_pair`` [P] an id of the pair's two
    families (-1 where an object has none). Per type, by marginal likelihood over a grid: ``mix``
    and ``shift`` (:func:`combine`; ``mix`` with ``tau`` first at shift 0, then ``shift`` with ``tau``)
    and ``tau``; the prior is the family pair's pooled rate without the pair itself, shrunk towards
    the combined single risks with strength ``tau·support`` — so where both objects are rare the
    family pair decides, where one is common its risk does (``tau`` = ∞: no family level) — and the
    pair's strength is fitted on top. Returns ``{prior [P, T], strength, mix, shift, tau}``."""
    n_types = count.shape[1]
    has = family_pair >= 0
    ids = np.unique(family_pair[has], return_inverse=True)[1] if has.any() else np.empty(0, np.int64)
    n_groups = int(ids.max()) + 1 if len(ids) else 0
    prior = np.empty_like(risk_a)
    out = {"strength": [], "mix": [], "shift": [], "tau": []}
    for t in range(n_types):
        fc = np.bincount(ids, weights=count[has, t], minlength=n_groups)
        fn = np.bincount(ids, weights=total[has], minlength=n_groups)

        def best_of(candidates, best=None):
            for mix, shift in candidates:
                q = combine(risk_a[:, t], risk_b[:, t], mix, shift=shift)
                for tau in FAMILY_PAIR_GRID:
                    g = q.copy()
                    if np.isfinite(tau) and has.any():
                        m = tau * support[has]
                        g[has] = (fc[ids] - count[has, t] + m * q[has]) / (fn[ids] - total[has] + m)
                    strength = smoothing.fit_strength(count[:, t], total, g)
                    loglik = smoothing.log_marginal(count[:, t], total, g, strength)
                    if best is None or loglik > best[0] + 1e-9:
                        best = (loglik, mix, shift, tau, strength, g)
            return best

        first = best_of([(mix, 0.0) for mix in MIX_GRID])
        _, mix, shift, tau, strength, g = best_of([(first[1], s) for s in SHIFT_GRID if s != 0.0], first)
        prior[:, t] = g
        out["strength"].append(strength)
        out["mix"].append(mix)
        out["shift"].append(shift)
        out["tau"].append(float(tau) if np.isfinite(tau) else None)
    return {"prior": prior, **{k: np.array(v, dtype=object if k == "tau" else np.float64) for k, v in out.items()}}


def fit_pairs(count: np.ndarray, total: np.ndarray, object_a: np.ndarray, object_b: np.ndarray,
              fit: Fit, object_total: np.ndarray, family: np.ndarray, n_families: int) -> dict:
    """:func:`pair_priors` for distinct pairs given by their objects' indices, from a population's
    object :class:`Fit` and object totals; adds ``risk`` [P, T], the pairs' smoothed φ."""
    fa, fb = family[object_a], family[object_b]
    lo, hi = np.minimum(fa, fb), np.maximum(fa, fb)
    family_pair = np.where(lo >= 0, lo * max(n_families, 1) + hi, -1)
    support = np.maximum(object_total[object_a], object_total[object_b])
    out = pair_priors(count, total, fit.risk[object_a], fit.risk[object_b], support, family_pair)
    out["risk"] = smoothing.smooth(count, total[:, None], out["prior"], out["strength"][None, :])
    return out


def fit_population_pairs(count: np.ndarray, total: np.ndarray, object_a: np.ndarray, object_b: np.ndarray,
                         fit: Fit, parent: Fit, parent_pairs: dict, parent_phi: np.ndarray) -> dict:
    """Pairs of a population below ``all``: each pair shrinks towards ``all``'s φ of the same pair
    (``parent_phi`` [P, T]; for a pair ``all`` lacks, the combined single risks) moved, in log-odds,
    by how the population's combined single risks differ from ``all``'s; the strength fitted per type.
    Returns ``{prior, strength, mix, shift, tau, risk}`` like :func:`fit_pairs` (mix, shift and tau:
    ``all``'s; the shift cancels in the move)."""
    mix = parent_pairs["mix"][None, :]
    own = combine(fit.risk[object_a], fit.risk[object_b], mix)
    above = combine(parent.risk[object_a], parent.risk[object_b], mix)
    moved = [blend_prior(count[:, t], total, expit(logit(parent_phi[:, t]) + logit(own[:, t]) - logit(above[:, t])),
                         parent_phi[:, t]) for t in range(count.shape[1])]
    prior = np.stack([b[1] for b in moved], axis=1)
    strength = np.array([smoothing.fit_strength(count[:, t], total, prior[:, t]) for t in range(count.shape[1])])
    return {"prior": prior, "strength": strength, "mix": parent_pairs["mix"], "shift": parent_pairs["shift"],
            "tau": parent_pairs["tau"], "risk": smoothing.smooth(count, total[:, None], prior, strength[None, :])}
