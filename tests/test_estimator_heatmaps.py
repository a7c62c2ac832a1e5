"""Heatmaps: lookup painting, boxes, OpenCV smoothing, normalisation, overlays."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter

from estimator.heatmaps import heatmap, normalise, overlay, paint


def instance_map(rng, h=40, w=50, n=6):
    inst = np.zeros((h, w), np.int32)
    for k in range(n):
        y, x = rng.integers(0, h - 8), rng.integers(0, w - 8)
        inst[y:y + 8, x:x + 8] = k + 1
    return inst


def test_paint_is_the_per_object_loop():
    rng = np.random.default_rng(0)
    inst = instance_map(rng)
    values = rng.random(6)
    expected = np.zeros(inst.shape)
    for k, v in enumerate(values):
        expected[inst == k + 1] = v
    np.testing.assert_allclose(paint(inst, values), expected, atol=1e-7)
    assert paint(inst, values).dtype == np.float32


def test_nan_values_paint_nothing_and_boxes_paint_objects_without_masks():
    inst = np.zeros((10, 10), np.int32)
    inst[0:2, 0:2] = 1
    img = paint(inst, [np.nan, 0.7], boxes=[(1, (5, 6, 20, 8))])
    assert img[0, 0] == 0 and img[6, 5] == pytest.approx(0.7) and img[7, 9] == pytest.approx(0.7)
    assert img[5, 5] == 0 and img[8, 5] == 0
    only_boxes = paint(None, [0.2, 0.9], shape=(6, 6), boxes=[(0, (0, 0, 4, 4)), (1, (2, 2, 6, 6))])
    assert only_boxes[1, 1] == pytest.approx(0.2) and only_boxes[3, 3] == pytest.approx(0.9)


def test_smoothing_is_a_sigma_3_gaussian_and_maps_stay_in_unit_interval():
    rng = np.random.default_rng(1)
    inst = instance_map(rng, 60, 80, 8)
    values = rng.random(8)
    ours = heatmap(inst, values, "none")
    ref = gaussian_filter(paint(inst, values).astype(np.float64), sigma=3.0, mode="mirror", truncate=4.0)
    assert np.max(np.abs(ours - ref)) < 1e-5
    assert ours.dtype == np.float32 and ours.min() >= 0 and ours.max() <= 1
    rel = heatmap(inst, values, "max")
    assert rel.max() == pytest.approx(1.0) and np.max(np.abs(rel - ref / ref.max())) < 1e-5


def test_normalise_keeps_zero_maps_and_refuses_unknown_choices():
    z = np.zeros((3, 3), np.float32)
    assert normalise(z, "max").max() == 0
    with pytest.raises(ValueError):
        normalise(z, "minmax")


def test_overlay_is_red_where_high_and_blue_where_low():
    heat = np.zeros((4, 8), np.float32)
    heat[:, 4:] = 1.0
    pic = overlay(None, heat)
    assert pic.shape == (4, 8, 3) and pic.dtype == np.uint8
    low, high = pic[0, 0].astype(int), pic[0, 7].astype(int)
    assert low[2] > low[0] and high[0] > high[2]         # RGB order: blue low, red high
    rgb = np.full((4, 8, 3), 200, np.uint8)
    blended = overlay(rgb, heat, alpha=0.5)
    assert blended.shape == rgb.shape and not np.array_equal(blended, pic)
    with pytest.raises(ValueError):
        overlay(np.zeros((3, 3, 3), np.uint8), heat)


def test_canvas_lookup_paths_agree():
    rng = np.random.default_rng(5)
    small = instance_map(rng, 30, 30, 6)
    values = rng.random(300)
    many = small.copy()
    many[0, :3] = [298, 299, 300]                           # more than 255 objects: numpy.take path
    np.testing.assert_array_equal(paint(small, values[:6]), paint(small.astype(np.int64), values[:6]))
    img = paint(many, values)
    assert img[0, 2] == np.float32(values[299]) and img[0, 0] == np.float32(values[297])
    assert img[small == 3][-1] == np.float32(values[2])


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("shape", [(48, 64), (1, 40), (30, 1), (1, 1)])
def test_smooth_is_opencv_gaussian_blur_bit_for_bit(dtype, shape):
    import cv2

    from estimator.heatmaps import smooth

    image = np.random.default_rng(5).random(shape).astype(dtype)
    expected = cv2.GaussianBlur(image, (0, 0), sigmaX=3.0, sigmaY=3.0, borderType=cv2.BORDER_REFLECT_101)
    got = smooth(image)
    assert got.dtype == dtype and got is not image
    np.testing.assert_array_equal(got, expected)


def _opencv_painted(inst, lut):
    import cv2

    return cv2.GaussianBlur(cv2.LUT(inst, lut), (0, 0), 3.0, borderType=cv2.BORDER_REFLECT_101)


def _same_bits(a, b):
    return a.shape == b.shape and a.dtype == b.dtype == np.float32 and np.array_equal(a.view(np.uint32), b.view(np.uint32))


def _bench_like_ids(rng, h, w, objects):
    """Boxes and ellipses over a background, as the bench's synthetic frames draw them."""
    import cv2

    inst = np.zeros((h, w), np.uint8)
    for k in range(1, objects + 1):
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        if k % 2:
            inst[y:y + int(rng.integers(5, max(6, h // 3))), x:x + int(rng.integers(5, max(6, w // 3)))] = k
        else:
            cv2.ellipse(inst, (x, y), (int(rng.integers(5, max(6, w // 6))), int(rng.integers(5, max(6, h // 6)))), 0, 0, 360, k, -1)
    return inst


@pytest.mark.parametrize("shape", [(480, 640), (425, 560), (48, 64), (37, 51), (3, 2), (1, 1), (1, 30), (30, 1)])
def test_painted_blur_is_opencv_on_the_painted_image(shape):
    """Bit for bit at every size (OpenCV's vector path and its tails); the canvas takes this path
    for masks without boxes."""
    from estimator.heatmaps import Canvas, painted_blur

    rng = np.random.default_rng(7)
    for inst in (rng.integers(0, 9, shape).astype(np.uint8), _bench_like_ids(rng, *shape, 8) if min(shape) > 30 else
                 np.full(shape, 3, np.uint8)):
        lut = np.zeros(256, np.float32)
        lut[1:9] = rng.random(8)
        want = _opencv_painted(inst, lut)
        assert _same_bits(painted_blur(inst, lut), want)
        heat, peak = Canvas(inst.astype(np.int32), 8).heatmap_peak(lut[1:9], "none")
        assert _same_bits(heat, np.clip(want, 0, 1)) and peak == float(want.max())


def test_the_bench_frame_takes_every_shortcut_and_stays_exact():
    """A 640×480 frame of boxes and ellipses: rows repeated, level rows, columns copied and
    level columns all occur (so the test above checks them), and the result is OpenCV's."""
    from estimator import painted_blur as compiled
    from estimator.heatmaps import painted_blur

    rng = np.random.default_rng(3)
    inst = _bench_like_ids(rng, 480, 640, 24)
    inst[200:300, 100:400] = 30   # a wide box: its top and bottom edges are level
    starts, run_ids, row_runs, present, segments, _ = compiled.blur_plan(inst)
    assert (np.diff(row_runs) == 0).any()
    assert {compiled.SUM, compiled.COPY, compiled.LEVEL} <= set(segments[:, 2].tolist())
    assert set(present.tolist()) == set(np.unique(inst).tolist())
    lut = rng.random(256).astype(np.float32)
    assert _same_bits(painted_blur(inst, lut), _opencv_painted(inst, lut))


def _id_maps():
    from hypothesis import strategies as st

    @st.composite
    def ids(draw):
        h, w = draw(st.integers(1, 80)), draw(st.integers(1, 80))
        seed = draw(st.integers(0, 2 ** 32 - 1))
        rng = np.random.default_rng(seed)
        kind = draw(st.sampled_from(["runs", "noise", "mixed", "one"]))
        if kind == "one":
            inst = np.full((h, w), rng.integers(0, 256), np.uint8)
        else:
            inst = _bench_like_ids(rng, h, w, int(rng.integers(1, 8))) if min(h, w) >= 16 else \
                np.repeat(rng.integers(0, 6, (h, 1)), w, axis=1).astype(np.uint8)
            if kind != "runs":   # speckle: isolated ids inside runs
                speckle = rng.random((h, w)) < (0.5 if kind == "noise" else 0.02)
                inst[speckle] = rng.integers(0, 256, int(speckle.sum()))
        lut = (rng.standard_normal(256) * draw(st.sampled_from([1e-3, 1.0, 1e3]))).astype(np.float32)
        if draw(st.booleans()):
            lut[0] = 0.0
        return inst, lut

    return ids()


def test_painted_blur_is_opencv_bit_for_bit_on_any_id_map():
    """Property: runs, speckle and one-id maps from 1×1 to 80×80, any float32 values (either sign)."""
    from hypothesis import given, settings

    from estimator.heatmaps import painted_blur

    @settings(max_examples=300, deadline=None)
    @given(_id_maps())
    def check(case):
        inst, lut = case
        assert _same_bits(painted_blur(inst, lut), _opencv_painted(inst, lut))

    check()


def test_a_canvas_blurs_every_map_with_one_plan_of_its_ids():
    """Several maps over one instance map share its plan; each equals OpenCV's on its own paint."""
    from estimator.heatmaps import Canvas

    rng = np.random.default_rng(11)
    inst = _bench_like_ids(rng, 120, 160, 12)
    canvas = Canvas(inst, 12)
    values = rng.random((3, 12))
    for v in values:
        heat, _ = canvas.heatmap_peak(v, "none")
        lut = np.zeros(256, np.float32)
        lut[1:13] = v
        assert _same_bits(heat, np.clip(_opencv_painted(inst, lut), 0, 1))
    assert canvas._plan._plan is not None


def test_the_generated_blur_module_is_current():
    from pathlib import Path

    from estimator import kernels

    generated = Path(kernels.__file__).with_name("blur_taps.py")
    assert generated.read_text() == kernels.blur_taps_source(), "run python -m estimator.kernels"


def test_normalise_peak_returns_the_maximum_and_clips_only_outside_the_unit_interval():
    from estimator.heatmaps import normalise_peak

    heat = np.array([[0.25, 0.5], [0.0, 0.125]], np.float32)
    out, peak = normalise_peak(heat.copy(), "max")
    assert peak == 1.0 and out.max() == 1.0 and out[0, 0] == np.float32(0.5)
    out, peak = normalise_peak(heat.copy(), "none")
    assert peak == 0.5 and np.array_equal(out, heat)
    out, peak = normalise_peak(np.array([[-0.5, 1.5]], np.float32), "none")
    assert peak == 1.0 and out.tolist() == [[0.0, 1.0]]
    out, peak = normalise_peak(np.zeros((0, 3), np.float32), "max")
    assert peak == 0.0 and out.size == 0


def test_a_canvas_reuses_its_paint_buffer_without_touching_earlier_maps():
    from estimator.heatmaps import Canvas

    rng = np.random.default_rng(6)
    inst = instance_map(rng)
    canvas = Canvas(inst, 6)
    values = rng.random((3, 6))
    maps = [canvas.heatmap_peak(v, "none") for v in values]
    for (m, peak), v in zip(maps, values):
        np.testing.assert_array_equal(m, heatmap(inst, v, "none"))   # a fresh canvas gives the same map
        assert peak == float(m.max())
    assert len({id(m) for m, _ in maps}) == 3

