"""Back-projection and per-object 3D centroids, vectorised over all objects of a frame.

Pixel convention (LAYOUT.md, toolbox ``rgb_plane2rgb_world.m``): the toolbox uses 1-based pixel
grids, so with 0-based numpy ``u = column``, ``v = row``:
``X = (u + 1 - cx) * Z / fx``, ``Y = (v + 1 - cy) * Z / fy`` (image-down), ``Z = depth``.
"""
from __future__ import annotations

import warnings
from dataclasses import replace
from functools import lru_cache

import numpy as np

from . import kernels
from .scene import Intrinsics, NoDepthWarning, Scene
from .scratch import thread_buffer

# Official NYU toolbox camera_params.m, RGB camera (LAYOUT.md).
NYU_RGB = Intrinsics(fx=5.1885790117450188e02, fy=5.1946961112127485e02,
                     cx=3.2558244941119034e02, cy=2.5373616633400465e02)
NYU_SIZE = (640, 480)          # width, height of a full NYU frame
GUPTA_CROP = (40, 45)          # x0, y0 (0-based) of the common 425x560 crop


def cropped(intr: Intrinsics, x0: int, y0: int) -> Intrinsics:
    """Intrinsics of a crop whose top-left pixel is (x0, y0) of the original image."""
    return replace(intr, cx=intr.cx - x0, cy=intr.cy - y0)


@lru_cache(maxsize=16)
def _ray_factors(width: int, height: int, intr: Intrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Per-column X/Z and per-row Y/Z factors (read-only, cached per image size and camera)."""
    fu = ((np.arange(width, dtype=np.float64) + 1.0 - intr.cx) / intr.fx)
    fv = ((np.arange(height, dtype=np.float64) + 1.0 - intr.cy) / intr.fy)
    fu.flags.writeable = False
    fv.flags.writeable = False
    return fu, fv


def back_project(depth_m: np.ndarray, intr: Intrinsics) -> np.ndarray:
    """H×W depth → H×W×3 points (X right, Y down, Z forward, metres); missing depth gives NaN."""
    h, w = depth_m.shape
    fu, fv = _ray_factors(w, h, intr)
    z = np.where(valid_depth(depth_m), depth_m, np.nan).astype(np.float64)
    return np.stack([z * fu[None, :], z * fv[:, None], z], axis=-1)


def valid_depth(depth_m: np.ndarray) -> np.ndarray:
    """True where depth is a usable measurement (finite and > 0; 0 and NaN mean missing)."""
    return np.isfinite(depth_m) & (depth_m > 0)


def object_stats(instance_map: np.ndarray, n_objects: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel count (n,) and bbox (n, 4) ``x0, y0, x1, y1`` (exclusive) of objects 1..n.

    One bincount over rows and one over columns; an object without pixels gets bbox -1s.
    """
    h, w = instance_map.shape
    inst = instance_map.astype(np.int64, copy=False)
    n1 = n_objects + 1
    if inst.size and int(inst.max()) > n_objects:
        raise ValueError(f"instance map holds {int(inst.max())} but the scene has {n_objects} objects")
    rows = np.bincount((inst * h + np.arange(h)[:, None]).ravel(), minlength=n1 * h).reshape(n1, h)[1:]
    cols = np.bincount((inst * w + np.arange(w)[None, :]).ravel(), minlength=n1 * w).reshape(n1, w)[1:]
    pixels = rows.sum(axis=1)
    bbox = np.full((n_objects, 4), -1, dtype=np.int64)
    has = pixels > 0
    if has.any():
        rpres, cpres = rows[has] > 0, cols[has] > 0
        bbox[has, 0] = cpres.argmax(axis=1)
        bbox[has, 1] = rpres.argmax(axis=1)
        bbox[has, 2] = w - cpres[:, ::-1].argmax(axis=1)
        bbox[has, 3] = h - rpres[:, ::-1].argmax(axis=1)
    return pixels, bbox


def object_centroids(instance_map: np.ndarray, depth_m: np.ndarray | None, intr: Intrinsics | None,
                     n_objects: int, *, pixels: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Robust 3D centroid of objects 1..n: per-axis median of the back-projected valid pixels.

    Returns ``centroids`` (n, 3) float64 (NaN rows where an object has no valid depth) and
    ``valid_pixels`` (n,) int64. The values equal a per-object ``np.median`` of
    ``X = (u + 1 - cx) * z / fx``, ``Y = (v + 1 - cy) * z / fy``, ``Z = z`` in float64. O(pixels), no
    sort: one compiled pass groups the values by object (:func:`estimator.kernels.bucket_by_object`),
    then each group's middle values by selection (:func:`_middle_values`), divided by ``fx``/``fy``
    after the selection. ``pixels`` (n,): each object's mask size where known (the loaders measure it),
    which saves the counting pass; a wrong one costs that pass again, never a wrong centroid.
    """
    centroids = np.full((n_objects, 3), np.nan)
    if depth_m is None or intr is None or n_objects == 0:
        return centroids, np.zeros(n_objects, dtype=np.int64)
    if depth_m.shape != instance_map.shape:
        raise ValueError(f"depth {depth_m.shape} and instance map {instance_map.shape} differ in size")
    fx, fy, cx, cy = float(intr.fx), float(intr.fy), float(intr.cx), float(intr.cy)
    divide = not (np.isfinite(fx) and np.isfinite(fy) and fx != 0.0 and fy != 0.0)
    capacity = np.zeros(0, np.int64) if pixels is None else np.asarray(pixels, dtype=np.int64).reshape(n_objects)
    if (capacity < 0).any() or capacity.sum() > instance_map.size:   # not mask sizes of this map
        capacity = np.zeros(0, np.int64)
    values = thread_buffer("centroid values", 3 * instance_map.size)
    bases, rooms, counts, status = kernels.bucket_by_object(instance_map, depth_m, fx, fy, cx, cy, int(n_objects),
                                                            capacity, divide, values)
    if status == -1:   # a mask size below its valid pixels: count them after all
        bases, rooms, counts, status = kernels.bucket_by_object(instance_map, depth_m, fx, fy, cx, cy, int(n_objects),
                                                                np.zeros(0, np.int64), divide, values)
    if status:
        raise ValueError(f"instance map holds {int(status)} but the scene has {n_objects} objects")
    present = np.flatnonzero(counts)
    low, high = _middle_values(values, bases[present], rooms[present], counts[present])
    scale = np.array([1.0, 1.0, 1.0] if divide else [fx, fy, 1.0])
    low, high = low / scale, high / scale
    odd = (counts[present] % 2 == 1)[:, None]
    centroids[present] = np.where(odd, high, (low + high) / 2.0)   # np.median's arithmetic
    return centroids, counts


def _middle_values(values: np.ndarray, bases: np.ndarray, rooms: np.ndarray,
                   counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per object (rows) and axis x, y, z (columns): the lower and upper middle value of its
    grouped values (the same one for an odd count), reordering them. One in-place selection per
    object for all three axes (numpy's SIMD partition; measured faster than compiled quickselect
    and histogram selections) gives the upper middle value; for an even count the lower one is
    the largest value below it."""
    low, high = np.empty((len(counts), 3)), np.empty((len(counts), 3))
    for row, (base, room, count) in enumerate(zip(bases.tolist(), rooms.tolist(), counts.tolist())):
        block = values[base:base + 3 * room].reshape(3, room)[:, :count]
        half = count // 2
        block.partition(half, axis=1)
        high[row] = block[:, half]
        low[row] = high[row] if count % 2 else block[:, :half].max(axis=1)
    return low, high


def warm_up() -> None:
    """Compile (or load from numba's cache) the grouping kernel for the frame dtypes of
    ``estimator.scene`` (int32 instances, float32 depth), so no first frame pays for it."""
    object_centroids(np.ones((1, 1), np.int32), np.ones((1, 1), np.float32), NYU_RGB, 1)


def attach_geometry(scene: Scene) -> Scene:
    """Fill ``pixels``, ``bbox`` (if missing), ``centroid_m`` and ``depth_valid`` of every object
    from the scene's instance map and depth. A centroid already given (e.g. by a detector) is kept.
    """
    n = len(scene.objects)
    if scene.instance_map is None or n == 0:
        for o in scene.objects:
            o.depth_valid = o.centroid_m is not None
        return scene
    if all(o.bbox is not None and o.pixels > 0 for o in scene.objects):
        pixels, bbox = None, None   # the loader measured them already (connected components)
    else:
        pixels, bbox = object_stats(scene.instance_map, n)
    sizes = np.array([o.pixels for o in scene.objects], dtype=np.int64) if pixels is None else pixels
    cents, _ = object_centroids(scene.instance_map, scene.depth_m, scene.intrinsics, n, pixels=sizes)
    for i, o in enumerate(scene.objects):
        if pixels is not None:
            o.pixels = int(pixels[i])
            if o.bbox is None and pixels[i] > 0:
                o.bbox = tuple(int(b) for b in bbox[i])
        if o.centroid_m is not None:
            o.depth_valid = True
        elif np.isfinite(cents[i, 2]):
            o.centroid_m = (float(cents[i, 0]), float(cents[i, 1]), float(cents[i, 2]))
            o.depth_valid = True
        else:
            o.centroid_m = None
            o.depth_valid = False
    return scene


def warn_without_depth(scene: Scene, where: str) -> Scene:
    """Warn (:class:`NoDepthWarning`) when a scene has objects but none of them has a valid depth."""
    if scene.objects and not any(o.depth_valid for o in scene.objects):
        warnings.warn(f"{where}: no object has a valid depth (no depth image, or none under the objects), "
                      "so no centroid and no edge: risks do not propagate.", NoDepthWarning, stacklevel=2)
    return scene
