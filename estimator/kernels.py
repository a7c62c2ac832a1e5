"""Compiled (numba) kernels for the per-frame path: propagation (following estimator.propagation
line by line) and per-object centroids (``estimator.geometry.object_centroids``).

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



@njit(cache=True)
def bucket_by_object(instance_map, depth_m, fx, fy, cx, cy, n_objects):
    """The back-projected valid pixels of objects 1..n, grouped by object, in O(pixels).

    Valid: ``0 < depth < inf`` (NaN fails both). ``X = (u + 1 - cx) * z / fx``, ``Y = (v + 1 - cy) * z / fy``,
    ``Z = z`` in float64, as the straightforward per-object reference computes them. One counting
    pass, then one pass that writes every object's values contiguously (raster order).
    Returns ``(values (3, total), starts (n,), counts (n,), bad_id)``: object k's values are
    ``values[:, starts[k-1]:starts[k-1] + counts[k-1]]``; ``bad_id`` is the first id above n met
    (the caller raises), else 0; ids <= 0 are background.
    """
    h, w = instance_map.shape
    counts = np.zeros(n_objects + 1, np.int64)
    for v in range(h):
        for u in range(w):
            k = instance_map[v, u]
            if k > n_objects:
                return np.empty((3, 0)), counts[1:], counts[1:], k
            z = depth_m[v, u]
            if k > 0 and z > 0 and z < np.inf:
                counts[k] += 1
    fill = np.zeros(n_objects + 1, np.int64)
    for k in range(2, n_objects + 1):
        fill[k] = fill[k - 1] + counts[k - 1]
    starts = fill[1:].copy()
    values = np.empty((3, counts.sum()))
    for v in range(h):
        for u in range(w):
            k = instance_map[v, u]
            z = depth_m[v, u]
            if k > 0 and z > 0 and z < np.inf:
                z64 = np.float64(z)
                i = fill[k]
                values[0, i] = (u + 1 - cx) * z64 / fx
                values[1, i] = (v + 1 - cy) * z64 / fy
                values[2, i] = z64
                fill[k] = i + 1
    return values, starts, counts[1:], 0
