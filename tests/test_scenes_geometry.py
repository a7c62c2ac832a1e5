"""Back-projection (toolbox 1-based convention), robust vectorised centroids, bboxes."""
from __future__ import annotations

import numpy as np
import pytest

from estimator.geometry import (NYU_RGB, attach_geometry, back_project, cropped, object_centroids,
                                object_stats)
from estimator.scene import Intrinsics, Scene, SceneObject

SIMPLE = Intrinsics(fx=100.0, fy=200.0, cx=3.0, cy=2.0)


def test_back_projection_uses_the_toolbox_one_based_pixels():
    depth = np.full((4, 6), 2.0, dtype=np.float32)
    pts = back_project(depth, SIMPLE)
    # pixel (row 1, col 2) is MATLAB (2, 3): X = (2 + 1 - 3) * 2 / 100 = 0, Y = (1 + 1 - 2) * 2 / 200 = 0
    assert pts[1, 2].tolist() == [0.0, 0.0, 2.0]
    assert pts[3, 5].tolist() == pytest.approx([(5 + 1 - 3) * 2 / 100, (3 + 1 - 2) * 2 / 200, 2.0])


def test_missing_depth_back_projects_to_nan():
    depth = np.array([[0.0, np.nan, 1.0]], dtype=np.float32)
    pts = back_project(depth, SIMPLE)
    assert np.isnan(pts[0, 0]).all() and np.isnan(pts[0, 1]).all() and np.isfinite(pts[0, 2]).all()


def test_crop_shifts_the_principal_point():
    c = cropped(NYU_RGB, 40, 45)
    assert (c.cx, c.cy) == (NYU_RGB.cx - 40, NYU_RGB.cy - 45)
    full = np.full((480, 640), 3.0, dtype=np.float32)
    assert np.allclose(back_project(full, NYU_RGB)[45:470, 40:600], back_project(full[45:470, 40:600], c))


def test_centroid_is_the_median_of_valid_pixels_and_ignores_outliers_and_holes():
    inst = np.zeros((3, 5), dtype=np.int32)
    inst[:, :3] = 1
    inst[:, 3:] = 2
    depth = np.full((3, 5), 2.0, dtype=np.float32)
    depth[0, 0] = 50.0        # a flying pixel: the median ignores it
    depth[1, 1] = 0.0         # missing
    depth[:, 3:] = np.nan     # object 2 has no valid depth at all
    cents, valid = object_centroids(inst, depth, SIMPLE, 2)
    assert valid.tolist() == [8, 0]
    assert cents[0, 2] == pytest.approx(2.0)
    pts = back_project(depth, SIMPLE)[(inst == 1) & (depth > 0)]
    assert cents[0] == pytest.approx(np.median(pts, axis=0))
    assert np.isnan(cents[1]).all()


@pytest.mark.parametrize("n_present, tol", [(40, 1e-4), (300, 1e-6)])   # float32 keys, float64 keys
def test_vectorised_centroids_match_a_per_object_loop(n_present, tol):
    rng = np.random.default_rng(7)
    inst = rng.integers(0, n_present, size=(60, 80)).astype(np.int32)
    depth = rng.uniform(0.5, 9.0, size=(60, 80)).astype(np.float32)
    depth[rng.random((60, 80)) < 0.2] = 0.0
    n = n_present + 5  # the last objects have no pixels
    cents, valid = object_centroids(inst, depth, NYU_RGB, n)
    pts = back_project(depth, NYU_RGB)
    for k in range(1, n + 1):
        m = (inst == k) & (depth > 0)
        assert valid[k - 1] == m.sum()
        if m.any():
            assert cents[k - 1] == pytest.approx(np.median(pts[m], axis=0), abs=tol)
        else:
            assert np.isnan(cents[k - 1]).all()


def test_stats_give_pixels_and_exclusive_bboxes():
    inst = np.zeros((10, 12), dtype=np.int32)
    inst[2:5, 3:7] = 1
    inst[9, 11] = 2
    pixels, bbox = object_stats(inst, 3)
    assert pixels.tolist() == [12, 1, 0]
    assert bbox.tolist() == [[3, 2, 7, 5], [11, 9, 12, 10], [-1, -1, -1, -1]]


def test_attach_geometry_flags_objects_without_depth_and_keeps_given_centroids():
    inst = np.zeros((4, 4), dtype=np.int32)
    inst[:2] = 1
    inst[2:] = 2
    depth = np.zeros((4, 4), dtype=np.float32)
    depth[:2] = 1.5
    objs = [SceneObject(1, "stove"), SceneObject(2, "towel"), SceneObject(3, "knife", centroid_m=(1.0, 2.0, 3.0))]
    scene = attach_geometry(Scene("s", 4, 4, objs, instance_map=inst, depth_m=depth, intrinsics=SIMPLE))
    stove, towel, knife = scene.objects
    assert stove.depth_valid and stove.centroid_m[2] == pytest.approx(1.5) and stove.pixels == 8
    assert not towel.depth_valid and towel.centroid_m is None and towel.bbox == (0, 2, 4, 4)
    assert knife.depth_valid and knife.centroid_m == (1.0, 2.0, 3.0) and knife.pixels == 0


def test_empty_scene_has_no_centroids():
    inst = np.zeros((4, 4), dtype=np.int32)
    cents, valid = object_centroids(inst, np.ones((4, 4), np.float32), SIMPLE, 0)
    assert cents.shape == (0, 3) and valid.shape == (0,)
    assert attach_geometry(Scene("e", 4, 4, [], instance_map=inst)).objects == []


def test_floor_of_real_frame_1_is_a_plane(nyu_frames):
    """LAYOUT.md: frame #1's floor pixels (nyu40 label 2) fit a plane, median residual ~1.5 cm,
    normal about (-0.03, 0.99, -0.13) with y down."""
    import cv2
    depth = cv2.imread(str(nyu_frames / "0001" / "depth_u16_1e-4m.png"), cv2.IMREAD_UNCHANGED) * 1e-4
    labels = cv2.imread(str(nyu_frames / "0001" / "label40.png"), cv2.IMREAD_UNCHANGED)[..., 0]
    pts = back_project(depth.astype(np.float32), NYU_RGB)[labels == 2]
    centre = pts.mean(axis=0)
    normal = np.linalg.svd(pts - centre, full_matrices=False)[2][2]
    normal *= np.sign(normal[1])
    residual = np.median(np.abs((pts - centre) @ normal))
    assert residual < 0.02
    assert normal == pytest.approx([-0.03, 0.99, -0.13], abs=0.02)
