"""Compiled (numba) kernels for the per-frame path; they follow estimator.propagation line by line.

``estimator.propagation`` is the readable reference; these loops do the same arithmetic for all
accident types of one frame at once, fast enough for camera rate (docs/estimator.md, Speed).
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def _minmax_inplace(r):
    lo, hi = r[0], r[0]
    for x in r:
        lo = min(lo, x)
        hi = max(hi, x)
    if hi > lo:
        for k in range(r.size):
            r[k] = (r[k] - lo) / (hi - lo)


@njit(cache=True)
def paper_kernel(risk, weights, epsilon, tolerance, max_iterations):
    """``risk`` (T, n), ``weights`` (T, n, n) → (initial, final (T, n), iterations (T,), converged (T,))."""
    t_count, n = risk.shape
    initial = risk.copy()
    final = risk.copy()
    iterations = np.zeros(t_count, np.int64)
    converged = np.zeros(t_count, np.bool_)
    for a in range(t_count):
        r = final[a]
        if n == 0:
            converged[a] = True
            continue
        _minmax_inplace(r)
        initial[a] = r
        w = weights[a]
        while not converged[a] and iterations[a] < max_iterations:
            iterations[a] += 1
            largest = 0.0
            for i in range(n):
                ri = r[i]
                influence = 0.0
                total = 0.0
                for j in range(n):
                    if j != i and r[j] > ri:
                        influence += w[i, j] * (r[j] - ri)
                        total += abs(w[i, j])
                delta = influence / (total + epsilon)
                r[i] = min(max(ri + delta, 0.0), 1.0)
                largest = max(largest, abs(delta))
            _minmax_inplace(r)
            converged[a] = largest < tolerance
    return initial, final, iterations, converged
