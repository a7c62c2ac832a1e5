"""Risk propagation on one scene graph, one accident type at a time (readable reference code).

Two modes (docs/estimator.md says why):

``paper``
    Algorithm 1 of Ishii et al. exactly as DESIGN §1 spells it out: min-max normalise, then sweep
    the nodes in input order, updating each in place from its higher neighbours with
    ``Δr_i = Σ w_ij (r_j − r_i) / (Σ |w_ij| + ε)``, clip, min-max re-normalise after the sweep,
    stop when ``max |Δr_i| < tolerance`` or after ``max_iterations`` sweeps.
``damped``
    Absolute risks, no normalisation: a node is raised by the objects that are *initially*
    riskier than it, ``r_i = r⁰_i + Σ_{j∈H_i} w_ij (r_j − r⁰_i) / (κ + Σ_{j∈H_i} w_ij)`` with
    ``H_i = {j : r⁰_j > r⁰_i}``. The pseudo-weight ``κ`` (default 1) stands for the node's own
    evidence, so a weak edge moves it little; risk never drops; the top node never moves.
    ``H`` is acyclic, so visiting nodes from riskiest to safest solves it exactly in one pass.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MODES = ("paper", "damped")
# the default modes, primary first: damped decides (an absolute scale, so one threshold means the
# same in every scene); paper is computed beside it so that every run measures both (docs/estimator.md)
DEFAULT_MODES = ("damped", "paper")

PAPER_EPSILON = 1e-8
PAPER_TOLERANCE = 1e-4
PAPER_MAX_ITERATIONS = 100
DAMPED_KAPPA = 1.0


@dataclass
class Propagation:
    """Risks of one type before (in the mode's own scale) and after propagation."""

    initial: np.ndarray
    final: np.ndarray
    iterations: int
    converged: bool


def minmax(r: np.ndarray) -> np.ndarray:
    """Min-max normalise; values whose max equals their min are left as they are."""
    if r.size == 0:
        return r.copy()
    lo, hi = r.min(), r.max()
    return (r - lo) / (hi - lo) if hi > lo else r.copy()


def propagate_paper(risk: np.ndarray, weights: np.ndarray, *, epsilon: float = PAPER_EPSILON,
                    tolerance: float = PAPER_TOLERANCE,
                    max_iterations: int = PAPER_MAX_ITERATIONS) -> Propagation:
    """The paper's Algorithm 1 on one type: ``risk`` (n,) prior risks, ``weights`` (n, n) ``w_ij``."""
    r = minmax(np.asarray(risk, dtype=np.float64))
    initial = r.copy()
    w = np.asarray(weights, dtype=np.float64)
    n = r.size
    others = ~np.eye(n, dtype=bool)
    iterations, converged = 0, n == 0
    while not converged and iterations < max_iterations:
        iterations += 1
        largest = 0.0
        for i in range(n):
            higher = (r > r[i]) & others[i]
            influence = (w[i, higher] * (r[higher] - r[i])).sum()
            total_weight = np.abs(w[i, higher]).sum()
            delta = influence / (total_weight + epsilon)
            r[i] = min(max(r[i] + delta, 0.0), 1.0)
            largest = max(largest, abs(delta))
        r = minmax(r)
        converged = largest < tolerance
    return Propagation(initial=initial, final=r, iterations=iterations, converged=converged)


def damped_order(risk: np.ndarray) -> np.ndarray:
    """Nodes from the initially riskiest to the safest (stable, so ties keep input order)."""
    return np.argsort(-np.asarray(risk, dtype=np.float64), kind="stable")


def propagate_damped(risk: np.ndarray, weights: np.ndarray, *, kappa: float = DAMPED_KAPPA) -> Propagation:
    """The damped mode on one type: ``risk`` (n,) prior risks, ``weights`` (n, n) ``w_ij``."""
    r0 = np.asarray(risk, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    r = r0.copy()
    for i in damped_order(r0):
        higher = r0 > r0[i]
        w_h = w[i, higher]
        r[i] = r0[i] + (w_h * (r[higher] - r0[i])).sum() / (kappa + w_h.sum())
    return Propagation(initial=r0.copy(), final=r, iterations=1, converged=True)


def contributions(mode: str, initial: np.ndarray, final: np.ndarray, weights: np.ndarray,
                  *, kappa: float = DAMPED_KAPPA) -> np.ndarray:
    """``c[i, j]``: how much neighbour ``j`` raised node ``i`` (n×n, rows sum to its rise).

    ``damped``: the exact terms of its fixed point. ``paper``: the node's net rise
    ``max(0, final_i − initial_i)`` split in proportion to ``w_ij · max(0, final_j − initial_i)``
    (the paper's normalisation leaves no exact decomposition). Leading axes broadcast: ``initial``
    and ``final`` (T, n) with ``weights`` (T, n, n) give every type's (T, n, n) in one call, the
    same numbers as one call per type.
    """
    # C order throughout, so that every row sum runs in the order one type's call takes
    r0, r = np.ascontiguousarray(initial, dtype=np.float64), np.ascontiguousarray(final, dtype=np.float64)
    w = np.array(weights, dtype=np.float64, order="C")
    diagonal = np.arange(w.shape[-1])
    w[..., diagonal, diagonal] = 0.0
    lifted = np.maximum(r[..., None, :] - r0[..., :, None], 0.0)   # final_j − initial_i, at least 0
    if mode == "damped":
        w = np.where(r0[..., None, :] > r0[..., :, None], w, 0.0)
        return w * lifted / (kappa + w.sum(-1, keepdims=True))
    if mode == "paper":
        pull = w * lifted
        total = pull.sum(-1, keepdims=True)
        rise = np.maximum(r - r0, 0.0)[..., :, None]
        return np.divide(pull * rise, total, out=np.zeros_like(pull), where=total > 0)
    raise ValueError(f"unknown propagation mode {mode!r}")


def propagate(mode: str, risk: np.ndarray, weights: np.ndarray, **params) -> Propagation:
    """Dispatch on ``mode`` (one of :data:`MODES`)."""
    if mode == "paper":
        return propagate_paper(risk, weights, **params)
    if mode == "damped":
        return propagate_damped(risk, weights, **params)
    raise ValueError(f"unknown propagation mode {mode!r}; choose one of {', '.join(MODES)}")
