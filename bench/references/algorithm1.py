"""The paper's Algorithm 1 in paper mode (DESIGN §1), in plain Python lists and loops."""
from __future__ import annotations

import math
from typing import Sequence

EPSILON = 1e-8
TOLERANCE = 1e-4
MAX_ITERATIONS = 100


def minmax(values: list[float]) -> list[float]:
    """Min-max normalise to [0, 1]; a list whose max equals its min is returned unchanged."""
    if not values:
        return []
    low, high = min(values), max(values)
    if high == low:
        return list(values)
    return [(v - low) / (high - low) for v in values]


def distance_matrix(centroids: Sequence[Sequence[float] | None]) -> list[list[float]]:
    """``φ_distance[i][j] = d_ij / max d`` over the pairs whose centroids are known (all zeros
    if that max is 0); a pair with an unknown centroid (None) gets 1, so it carries no weight."""
    n = len(centroids)
    known = [c is not None for c in centroids]
    d = [[math.dist(centroids[i], centroids[j]) if known[i] and known[j] else None for j in range(n)]
         for i in range(n)]
    biggest = max((d[i][j] for i in range(n) for j in range(n) if i != j and d[i][j] is not None), default=0.0)
    out = [[1.0] * n for _ in range(n)]
    for i in range(n):
        out[i][i] = 0.0
        for j in range(n):
            if i != j and d[i][j] is not None:
                out[i][j] = d[i][j] / biggest if biggest > 0 else 0.0
    return out


def propagate(initial: Sequence[float], phi: Sequence[Sequence[float]], phi_distance: Sequence[Sequence[float]],
              *, epsilon: float = EPSILON, tolerance: float = TOLERANCE,
              max_iterations: int = MAX_ITERATIONS) -> tuple[list[float], int]:
    """Asymmetric propagation for one accident type; returns final risks and sweeps run.

    ``initial`` are the nodes' priors ``R(o_i, a)`` (normalised here), ``phi[i][j]`` the pair
    correlation and ``phi_distance[i][j]`` the normalised distance. Sequential, in place, node
    by node; min-max re-normalisation after each sweep; stop when ``max |Δr_i| < tolerance``.
    """
    r = minmax([float(v) for v in initial])
    n = len(r)
    sweeps = 0
    for _ in range(max_iterations):
        sweeps += 1
        biggest_change = 0.0
        for i in range(n):
            influence = 0.0
            total_weight = 0.0
            for j in range(n):
                if j != i and r[j] > r[i]:
                    w = phi[i][j] * (1.0 - phi_distance[i][j])
                    influence += w * (r[j] - r[i])
                    total_weight += abs(w)
            delta = influence / (total_weight + epsilon)
            r[i] = min(1.0, max(0.0, r[i] + delta))
            biggest_change = max(biggest_change, abs(delta))
        r = minmax(r)
        if biggest_change < tolerance:
            break
    return r, sweeps
