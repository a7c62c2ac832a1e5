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


#: How far a float32 map may be from the float64 reference: OpenCV sums 25 float32 taps per axis
#: (its SIMD and scalar paths, any platform), each rounding within 2**-24 of the running sum.
TOLERANCE = 1e-5


def _reference_blur(image: np.ndarray, sigma: float = 3.0) -> np.ndarray:
    """The heatmaps' blur in float64: the sampled Gaussian of ``round(8σ + 1) | 1`` taps, normalised to
    sum 1, along each axis longer than one pixel, borders reflected about the edge pixel (scipy's
    ``mirror`` is OpenCV's ``BORDER_REFLECT_101``)."""
    from scipy.ndimage import correlate1d

    size = int(round(sigma * 8 + 1)) | 1
    x = np.arange(size, dtype=np.float64) - size // 2
    taps = np.exp(-x * x / (2 * sigma * sigma))
    taps /= taps.sum()
    out = np.asarray(image, dtype=np.float64)
    for axis in (0, 1):
        if out.shape[axis] > 1:
            out = correlate1d(out, taps, axis=axis, mode="mirror")
    return out


def _close(got: np.ndarray, reference: np.ndarray) -> bool:
    scale = max(float(np.abs(reference).max(initial=0.0)), 1e-30)
    return bool(np.abs(got.astype(np.float64) - reference).max(initial=0.0) <= TOLERANCE * scale)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("shape", [(48, 64), (1, 40), (30, 1), (1, 1), (2, 3), (480, 640)])
def test_smooth_is_the_gaussian_within_tolerance_of_a_float64_reference(dtype, shape):
    import cv2

    from estimator.heatmaps import smooth

    image = np.random.default_rng(5).random(shape).astype(dtype)
    got = smooth(image)
    assert got.dtype == dtype and got is not image and got.shape == image.shape
    assert _close(got, _reference_blur(image))
    # and it is OpenCV's own Gaussian (the filter cv2.GaussianBlur applies), within the same tolerance
    assert _close(got, cv2.GaussianBlur(image, (0, 0), 3.0, borderType=cv2.BORDER_REFLECT_101).astype(np.float64))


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


@pytest.mark.parametrize("shape", [(480, 640), (425, 560), (37, 51), (3, 2), (1, 1), (1, 30), (30, 1)])
def test_a_canvas_map_is_the_reference_blur_of_its_paint(shape):
    """Every map of a canvas (8-bit lookup, wide lookup, boxes) is the float64 reference blur of the
    per-object values painted by the loop, clipped to [0, 1], and its peak is the map's maximum."""
    from estimator.heatmaps import Canvas

    rng = np.random.default_rng(7)
    inst = _bench_like_ids(rng, *shape, 8) if min(shape) > 30 else rng.integers(0, 9, shape).astype(np.uint8)
    for values in rng.random((3, 8)):
        painted = np.zeros(shape)
        for k, v in enumerate(values):
            painted[inst == k + 1] = v
        reference = np.clip(_reference_blur(painted), 0.0, 1.0)
        for canvas in (Canvas(inst, 8), Canvas(inst.astype(np.int32), 8)):
            heat, peak = canvas.heatmap_peak(values, "none")
            assert heat.dtype == np.float32 and _close(heat, reference) and peak == float(heat.max())


def test_a_wide_lookup_and_negative_values_follow_the_reference_too():
    from estimator.heatmaps import Canvas

    rng = np.random.default_rng(9)
    inst = rng.integers(0, 300, (60, 80)).astype(np.int32)
    values = rng.standard_normal(299) * 2
    painted = np.where(inst > 0, values[np.maximum(inst - 1, 0)], 0.0)
    heat, peak = Canvas(inst, 299).heatmap_peak(values, "none")
    assert _close(heat, np.clip(_reference_blur(painted), 0.0, 1.0)) and peak == float(heat.max())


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



def test_the_blur_scratch_is_per_thread_and_follows_the_image():
    """Between its two passes the blur keeps one image per thread: images of other sizes and
    dtypes one after another, and four threads blurring at once, each get their own blur."""
    from concurrent.futures import ThreadPoolExecutor

    from estimator.heatmaps import smooth

    rng = np.random.default_rng(11)
    images = [rng.random(shape).astype(dtype) for shape, dtype in
              (((480, 640), np.float32), ((37, 51), np.float64), ((425, 560), np.float32), ((3, 2), np.float32))]
    wanted = [_reference_blur(image) for image in images]
    for image, want in zip(images * 2, wanted * 2):
        assert _close(smooth(image), want)

    same = [rng.random((240, 320), dtype=np.float32) for _ in range(4)]   # one shape: one scratch each
    same_wanted = [_reference_blur(image) for image in same]

    def blur_often(k: int) -> bool:
        return all(_close(smooth(same[k]), same_wanted[k]) for _ in range(30))

    with ThreadPoolExecutor(4) as pool:
        assert all(pool.map(blur_often, range(4)))
