"""Compiled (numba) kernels for the per-frame path: propagation (following estimator.propagation
line by line), per-object centroids (``estimator.geometry.object_centroids``) and the unrolled
taps of the heatmaps' Gaussian (``estimator/blur_taps.py``, generated here; the blur that uses
them is ``estimator.painted_blur``).

``estimator.propagation`` is the readable reference; these loops do the same arithmetic for all
accident types of one frame at once, fast enough for camera rate (docs/estimator.md, Speed).
"""
from __future__ import annotations

import numpy as np
from numba import njit, types
from numba.extending import intrinsic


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


# -- the Gaussian of the heatmaps: its taps, with OpenCV's arithmetic --------------------------------

@intrinsic
def _fma32(typingctx, a, b, c):
    """``a * b + c`` rounded once (float32), as OpenCV's SIMD filters compute every tap."""
    sig = types.float32(types.float32, types.float32, types.float32)

    def codegen(context, builder, signature, args):
        return builder.fma(*args)

    return sig, codegen


@njit(cache=True)
def reflect101(p, n):
    """OpenCV's ``BORDER_REFLECT_101`` index of position ``p`` in ``0..n-1`` (any distance)."""
    if n == 1:
        return 0
    while p < 0 or p >= n:
        p = -p if p < 0 else 2 * (n - 1) - p
    return p


BLUR_TAPS = 25            # the kernel cv2.GaussianBlur builds for σ = 3 (estimator.heatmaps.SIGMA)
BLUR_MODULE = "estimator/blur_taps.py"

_TAPS_SOURCE = """\"""Generated by ``estimator.kernels.blur_taps_source({taps})``; do not edit (tests check it is current).

The unrolled taps of the heatmaps' Gaussian (``estimator.painted_blur``); see ``estimator.kernels``.
\"""
import numpy as np
from numba import njit

from estimator.kernels import _fma32


@njit(cache=True)
def row_taps_{taps}(pad, lo, hi, kernel, out):
    \"""``out[x]`` for ``lo <= x < hi``: the row filter over ``pad[x : x + {taps}]``, fused (OpenCV's vector path).\"""
{coefficients}
    zero = np.float32(0.0)
    src, dst = pad[lo:], out[lo:]
    for x in range(hi - lo):
{row_fused}
        dst[x] = s


@njit(cache=True)
def row_taps_plain_{taps}(pad, lo, hi, kernel, out):
    \""":func:`row_taps_{taps}` with a rounded product and sum per tap (OpenCV's scalar tail).\"""
{coefficients}
    src, dst = pad[lo:], out[lo:]
    for x in range(hi - lo):
{row_plain}
        dst[x] = s


@njit(cache=True)
def column_taps_{taps}(ring, rows, lo, hi, kernel, out):
    \"""``out[x]`` for ``lo <= x < hi``: the column filter over the ring rows ``ring[rows[i], x]``, fused.\"""
{coefficients}
{ring_rows}
    zero = np.float32(0.0)
    dst = out[lo:]
    for x in range(hi - lo):
{column_fused}
        dst[x] = s


@njit(cache=True)
def column_taps_plain_{taps}(ring, rows, lo, hi, kernel, out):
    \""":func:`column_taps_{taps}` with a rounded product and sum per tap (OpenCV's 4-lane and scalar tail).\"""
{coefficients}
{ring_rows}
    zero = np.float32(0.0)
    dst = out[lo:]
    for x in range(hi - lo):
{column_plain}
        dst[x] = s
"""


def blur_taps_source(taps: int = BLUR_TAPS) -> str:
    """The source of ``estimator/blur_taps.py``: the row and column passes of a symmetric ``taps``-tap
    kernel over a range of pixels, each with OpenCV's two roundings.

    OpenCV's ``sepFilter2D`` (float32) computes rows as ``fma(x0, k0, 0)`` then one fused
    multiply-add per tap, left to right, and columns as ``fma(t0, k_c, 0)`` then
    ``fma(t₋ᵢ + t₊ᵢ, kᵢ, ·)`` outwards, in its vector loops; its tails round each product and
    sum (``*_plain``). Which pixels take which is in ``estimator.painted_blur``. The taps are
    unrolled in the source so that the compiler vectorises over pixels (a loop over taps was not
    vectorised), over views that start at ``lo`` (an index that may be negative, to numba, is
    wrapped pixel by pixel, which keeps the loop scalar). Generated rather than written out by
    hand; numba caches a module, not ``exec``'d code, hence the file.
    """
    if taps < 1 or taps % 2 == 0:
        raise ValueError(f"a symmetric kernel has an odd number of taps, not {taps}")
    r = taps // 2

    def lines(body, indent=8):
        return "\n".join(" " * indent + line for line in body)

    return _TAPS_SOURCE.format(
        taps=taps,
        coefficients=lines([f"k{j} = kernel[{j}]" for j in range(taps)], 4),
        ring_rows=lines([f"t{i} = ring[rows[{i}], lo:]" for i in range(taps)], 4),
        row_fused=lines(["s = _fma32(src[x], k0, zero)"] + [f"s = _fma32(src[x + {j}], k{j}, s)" for j in range(1, taps)]),
        row_plain=lines(["s = src[x] * k0"] + [f"s = s + src[x + {j}] * k{j}" for j in range(1, taps)]),
        column_fused=lines([f"s = _fma32(t{r}[x], k{r}, zero)"]
                           + [f"s = _fma32(t{r - i}[x] + t{r + i}[x], k{r + i}, s)" for i in range(1, r + 1)]),
        column_plain=lines([f"s = t{r}[x] * k{r} + zero"]
                           + [f"s = s + (t{r - i}[x] + t{r + i}[x]) * k{r + i}" for i in range(1, r + 1)]))


if __name__ == "__main__":   # python -m estimator.kernels: rewrite the generated module
    from pathlib import Path

    Path(__file__).with_name("blur_taps.py").write_text(blur_taps_source())
