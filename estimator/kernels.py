"""Compiled (numba) kernels for the per-frame path: propagation (following estimator.propagation
line by line) and per-object centroids (``estimator.geometry.object_centroids``). Plain numba, no
target-specific intrinsics; the heatmaps' blur is OpenCV's own (``estimator.heatmaps.smooth``).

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
def bucket_by_object(instance_map, depth_m, fx, fy, cx, cy, n_objects, capacity, divide, out):
    """The back-projected valid pixels of objects 1..n, grouped by object, in O(pixels).

    Valid: ``0 < depth < inf`` (NaN fails both). Per valid pixel ``(u + 1 - cx)·z``, ``(v + 1 - cy)·z``
    and ``z`` in float64, divided by ``fx`` / ``fy`` only when ``divide``: the caller divides the
    selected medians instead, which gives the same numbers (a correctly rounded division by a
    constant is monotone, so it commutes with order statistics) for two divisions per object
    instead of two per pixel.

    ``capacity`` (n,): an upper bound on each object's valid pixels (its mask's pixel count, which
    loaders measure), so one pass fills the groups; empty: a counting pass comes first. ``out``
    (float64, at least 3 × the frame's pixel count; the caller keeps it from frame to frame)
    receives object k's values as one block of three rows, x, y and z, each ``rooms[k-1]`` long:
    ``out[bases[k-1]:bases[k-1] + 3 * rooms[k-1]].reshape(3, -1)[:, :counts[k-1]]``, in raster
    order, so that one call selects in all three. Returns ``(bases, rooms, counts, status)``
    (each (n,)); ``status`` is the first id above n met (the caller raises), -1 when an object has
    more valid pixels than its capacity (the caller retries without), else 0; ids <= 0 are
    background.
    """
    h, w = instance_map.shape
    room = np.zeros(n_objects + 1, np.int64)
    if capacity.size == 0:
        for v in range(h):
            for u in range(w):
                k = instance_map[v, u]
                if k > n_objects:
                    return room[1:], room[1:], room[1:], k
                z = depth_m[v, u]
                if k > 0 and z > 0 and z < np.inf:
                    room[k] += 1
    else:
        room[1:] = capacity
    base = np.zeros(n_objects + 1, np.int64)
    for k in range(2, n_objects + 1):
        base[k] = base[k - 1] + 3 * room[k - 1]
    fill = base.copy()       # each object's next x slot
    end = base + room        # one past its last x slot
    cu = np.empty(w)
    for u in range(w):
        cu[u] = u + 1 - cx
    run_k, i, limit, row = 0, 0, 0, 0   # the object being filled, its next slot, end and row length
    for v in range(h):
        cv = v + 1 - cy
        ids, zs = instance_map[v], depth_m[v]
        for u in range(w):
            k = ids[u]
            if k <= 0:
                continue
            if k != run_k:   # a run of another object starts: check its id once per run
                if k > n_objects:
                    return base[1:], room[1:], room[1:], k
                fill[run_k] = i
                run_k, i, limit, row = k, fill[k], end[k], room[k]
            z = zs[u]
            if z > 0 and z < np.inf:
                if i >= limit:
                    return base[1:], room[1:], room[1:], -1
                z64 = np.float64(z)
                if divide:
                    out[i] = cu[u] * z64 / fx
                    out[i + row] = cv * z64 / fy
                else:
                    out[i] = cu[u] * z64
                    out[i + row] = cv * z64
                out[i + 2 * row] = z64
                i += 1
    fill[run_k] = i
    return base[1:], room[1:], fill[1:] - base[1:], 0
