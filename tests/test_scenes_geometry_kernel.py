"""The compiled centroid kernel equals a straightforward per-object ``np.median`` bit for bit."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from estimator.geometry import NYU_RGB, object_centroids
from estimator.scene import Intrinsics


def per_object_medians(inst, depth, intr, n):
    """One object at a time, as bench/references/scoring.py: float64, 1-based pixel grid."""
    out = np.full((n, 3), np.nan)
    counts = np.zeros(n, dtype=np.int64)
    for k in range(1, n + 1):
        rows, cols = np.nonzero(inst == k)
        z = depth[rows, cols].astype(np.float64)
        valid = np.isfinite(z) & (z > 0)
        counts[k - 1] = valid.sum()
        if valid.any():
            rows, cols, z = rows[valid], cols[valid], z[valid]
            out[k - 1] = (np.median((cols + 1 - intr.cx) * z / intr.fx),
                          np.median((rows + 1 - intr.cy) * z / intr.fy), np.median(z))
    return out, counts


@st.composite
def frames(draw):
    h, w = draw(st.integers(1, 14)), draw(st.integers(1, 14))
    n = draw(st.integers(0, 7))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    inst = rng.integers(0, n + 1, size=(h, w)).astype(np.int32)
    if draw(st.booleans()):   # a few objects of one pixel each
        for k in range(1, n + 1, 2):
            inst[inst == k] = 0
            inst[rng.integers(h), rng.integers(w)] = k
    depth = rng.uniform(0.3, 10.0, size=(h, w))
    if draw(st.booleans()):   # ties: quantised depth, as a 1e-4 m PNG gives
        depth = np.round(depth, 1)
    missing = rng.random((h, w)) < draw(st.sampled_from([0.0, 0.3, 0.9, 1.0]))
    depth[missing] = rng.choice([0.0, np.nan, -1.0, np.inf], size=int(missing.sum()))
    dtype = draw(st.sampled_from([np.float32, np.float64]))
    intr = Intrinsics(fx=draw(st.floats(50, 900)), fy=draw(st.floats(50, 900)),
                      cx=draw(st.floats(-5, 20)), cy=draw(st.floats(-5, 20)))
    return inst, depth.astype(dtype), intr, n + draw(st.integers(0, 2))   # ids past the last: empty


@settings(max_examples=300, deadline=None)
@given(frames())
def test_kernel_equals_per_object_np_median(frame):
    inst, depth, intr, n = frame
    cents, counts = object_centroids(inst, depth, intr, n)
    want, want_counts = per_object_medians(inst, depth, intr, n)
    assert counts.tolist() == want_counts.tolist()
    np.testing.assert_array_equal(cents, want)   # bit for bit, NaN rows included
    sizes = np.bincount(inst.ravel().clip(0), minlength=n + 1)[1:n + 1]
    for pixels in (sizes, np.maximum(sizes - 1, 0)):   # the mask sizes (one pass); one too few: recount
        again, again_counts = object_centroids(inst, depth, intr, n, pixels=pixels)
        assert again_counts.tolist() == want_counts.tolist()
        np.testing.assert_array_equal(again, want)


def test_nyu_size_frame_equals_per_object_np_median():
    rng = np.random.default_rng(3)
    inst = np.zeros((480, 640), dtype=np.int32)
    for k in range(1, 26):   # 25 rectangles, later ones overlapping earlier ones
        y, x = rng.integers(0, 400), rng.integers(0, 560)
        inst[y:y + rng.integers(5, 200), x:x + rng.integers(5, 250)] = k
    depth = (rng.integers(0, 60000, size=(480, 640)) * 1e-4).astype(np.float32)   # 0 = missing
    cents, counts = object_centroids(inst, depth, NYU_RGB, 27)
    want, want_counts = per_object_medians(inst, depth, NYU_RGB, 27)
    assert counts.tolist() == want_counts.tolist()
    np.testing.assert_array_equal(cents, want)
    pixels = np.bincount(inst.ravel(), minlength=28)[1:]
    np.testing.assert_array_equal(object_centroids(inst, depth, NYU_RGB, 27, pixels=pixels)[0], want)


def test_an_id_past_the_objects_is_refused():
    inst = np.array([[0, 1, 3]], dtype=np.int32)
    with pytest.raises(ValueError, match="holds 3 but the scene has 2 objects"):
        object_centroids(inst, np.ones((1, 3), np.float32), NYU_RGB, 2)


def test_threads_and_frame_sizes_do_not_share_values():
    """The grouping buffer is kept per thread and reused: frames of other sizes and dtypes, one
    after another and in parallel threads, each get their own medians."""
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(5)
    frames = []
    for h, w, dtype in ((480, 640, np.float32), (7, 9, np.float64), (120, 160, np.float32), (480, 640, np.float64)):
        inst = rng.integers(0, 6, size=(h, w)).astype(np.int32)
        depth = (rng.integers(0, 60000, size=(h, w)) * 1e-4).astype(dtype)
        frames.append((inst, depth, per_object_medians(inst, depth, NYU_RGB, 5)[0]))

    def check(frame):
        inst, depth, want = frame
        np.testing.assert_array_equal(object_centroids(inst, depth, NYU_RGB, 5)[0], want)
        return True

    for frame in frames + frames[::-1]:
        check(frame)
    with ThreadPoolExecutor(4) as pool:
        assert all(pool.map(check, frames * 4))
