"""A scene's risk as top-down grids on its floor plane (no disk I/O: usable on board).

Map frame (REP 103 style, metres): origin at the point of the floor under the camera, ``x`` to
the camera's right, ``y`` forward, ``z`` up (the floor's normal). Grids are stored in image order
as map_server reads them: row 0 is the far edge (largest ``y``), column 0 the left edge; cell
``(row, col)`` has its centre at ``x = origin_x + (col + ½)·res``, ``y = origin_y + (rows − row − ½)·res``.

A cell is **unknown** (NaN) where no depth point within the height band falls, **free** (0) where
points fall but none carries risk, and otherwise holds the **highest risk** of the points above it
within ``max_height`` of the floor (points up to :data:`BELOW_FLOOR_M` under the plane count as on it).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from estimator.geometry import _ray_factors as ray_factors   # the toolbox's pixel convention, kept in one place
from estimator.geometry import valid_depth
from estimator.scene import Scene
from navigation.floor import FIT_POINTS, HYPOTHESES, MIN_LABEL_POINTS, FloorPlane, fit_plane, floor_labels, plane_from_camera
from warehouse.errors import UserError

DEFAULT_RESOLUTION = 0.05
DEFAULT_MAX_HEIGHT = 2.0
BELOW_FLOOR_M = 0.10
MAX_CELLS = 4_000_000
RESOLUTION_RANGE = (0.001, 10.0)   # metres per cell: a millimetre to a room; outside it the grid arithmetic overflows
MAX_HEIGHT_LIMIT = 20.0            # metres above the floor: far above any room
PATCH_PX = 24                      # RANSAC samples its three points within this many pixels


@dataclass
class Costmap:
    """One scene's top-down risk grids (rows × cols float32 per type, NaN = unknown)."""

    scene_id: str
    types: tuple[str, ...]
    resolution: float
    origin: tuple[float, float]
    risk: dict[str, np.ndarray]
    points: np.ndarray                 # rows × cols int32: depth points in the height band per cell
    plane: FloorPlane
    axes: np.ndarray                   # 3×3, columns = map x, y, z axes in camera coordinates
    max_height: float
    keepout_threshold: float | dict[str, float]   # one level, or one per type (the scorer's per-type thresholds)
    mode: str | None = None
    meta: dict = field(default_factory=dict)

    def keepout_level(self, kind: str) -> float:
        """The keep-out threshold of one accident type."""
        t = self.keepout_threshold
        return float(t[kind]) if isinstance(t, dict) else float(t)

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.points.shape)

    @property
    def seen(self) -> np.ndarray:
        return self.points > 0

    @property
    def map_to_camera(self) -> np.ndarray:
        """4×4: a map point ``(x, y, z, 1)`` (metres, z up from the floor) → camera frame (y down)."""
        out = np.eye(4)
        out[:3, :3] = self.axes
        out[:3, 3] = -self.plane.offset * np.asarray(self.plane.normal)   # the floor point under the camera
        return out

    @property
    def cell_to_camera(self) -> np.ndarray:
        """4×4: ``(col, row, z_m, 1)`` of a cell's centre → camera frame (``map_to_camera`` after
        ``x = origin_x + (col + ½)·res``, ``y = origin_y + (rows − row − ½)·res``)."""
        rows = self.shape[0]
        grid = np.array([[self.resolution, 0, 0, self.origin[0] + 0.5 * self.resolution],
                         [0, -self.resolution, 0, self.origin[1] + (rows - 0.5) * self.resolution],
                         [0, 0, 1, 0], [0, 0, 0, 1]])
        return self.map_to_camera @ grid

    def cell_centre(self, row, col) -> tuple[np.ndarray, np.ndarray]:
        """Map x, y (metres) of cell centres."""
        rows = self.shape[0]
        return (self.origin[0] + (np.asarray(col) + 0.5) * self.resolution,
                self.origin[1] + (rows - np.asarray(row) - 0.5) * self.resolution)

    def cell_of(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Row, column of the cells holding map points ``(x, y)`` (may fall outside the grid)."""
        rows = self.shape[0]
        col = np.floor((np.asarray(x) - self.origin[0]) / self.resolution).astype(np.int64)
        row = rows - 1 - np.floor((np.asarray(y) - self.origin[1]) / self.resolution).astype(np.int64)
        return row, col

    def to_map(self, points_camera) -> np.ndarray:
        """Camera-frame points (…×3) → map ``x, y, z`` (z = height above the floor)."""
        p = np.asarray(points_camera, dtype=np.float64)
        out = p @ self.axes
        out[..., 2] += self.plane.offset
        return out

    def summary(self) -> dict:
        seen = self.seen
        return {"scene_id": self.scene_id, "mode": self.mode, "types": list(self.types),
                "resolution": self.resolution, "origin": [float(v) for v in self.origin],
                "width": int(self.shape[1]), "height": int(self.shape[0]), "cells_seen": int(seen.sum()),
                "area_seen_m2": float(seen.sum() * self.resolution ** 2), "max_height": self.max_height,
                "keepout_threshold": self.keepout_threshold, "plane": self.plane.as_dict(),
                "max_risk": {t: (float(np.nanmax(g)) if seen.any() else None) for t, g in self.risk.items()},
                "keepout_cells": {t: int(np.count_nonzero(g >= self.keepout_level(t))) for t, g in self.risk.items()}}


def map_axes(plane: FloorPlane) -> np.ndarray:
    """Columns: map x (camera right, in the floor), y (forward, in the floor), z (the floor's normal, up)."""
    n = np.asarray(plane.normal, dtype=np.float64)
    ex = np.array([1.0, 0.0, 0.0]) - n[0] * n
    ex /= np.linalg.norm(ex)
    return np.column_stack([ex, np.cross(n, ex), n])


def _check(resolution: float, max_height: float, keepout_threshold) -> None:
    low, high = RESOLUTION_RANGE
    if not np.isfinite(resolution) or not low <= resolution <= high:
        raise UserError(f"--resolution {resolution:g} must be a positive number of metres per cell, from {low:g} to {high:g}.")
    if not np.isfinite(max_height) or not 0 < max_height <= MAX_HEIGHT_LIMIT:
        raise UserError(f"--max-height {max_height:g} must be a positive number of metres, at most {MAX_HEIGHT_LIMIT:g}.")
    for level in (keepout_threshold.values() if isinstance(keepout_threshold, dict) else [keepout_threshold]):
        if not 0.0 <= level <= 1.0:
            raise UserError(f"--keepout-threshold {level:g} is outside [0, 1].")


def _floor_mask(scene: Scene, classes) -> np.ndarray | None:
    if scene.instance_map is None or not scene.objects:
        return None
    n = len(scene.objects)
    is_floor = np.zeros(max(n + 1, 256), dtype=np.uint8)
    is_floor[1:n + 1] = [o.label in classes for o in scene.objects]
    if not is_floor.any():
        return None
    if n < 256:     # OpenCV's table lookup over an 8-bit copy: ~6× faster than numpy's take here
        return cv2.LUT(scene.instance_map.astype(np.uint8), is_floor).view(bool)
    return is_floor[scene.instance_map].view(bool)


def _depth(scene: Scene) -> np.ndarray:
    if scene.depth_m is None:
        raise UserError(f"Scene {scene.scene_id} has no depth, so it has no floor to draw a map on.")
    if scene.intrinsics is None:
        raise UserError(f"Scene {scene.scene_id} has no camera intrinsics, so its depth cannot be placed in 3D.")
    return np.asarray(scene.depth_m, dtype=np.float32)


def _cloud(scene: Scene, pixels: np.ndarray) -> np.ndarray:
    """3×N camera points (rows X, Y, Z; metres) of the flat pixel indices ``pixels``."""
    depth = _depth(scene)
    h, w = depth.shape
    fu, fv = ray_factors(w, h, scene.intrinsics)
    rows, cols = np.divmod(pixels, w)
    z = depth.ravel()[pixels].astype(np.float64)
    return np.stack([z * fu[cols], z * fv[rows], z])


def floor_plane(scene: Scene, *, floor_classes=None, camera_height: float | None = None,
                camera_pitch: float | None = None) -> FloorPlane:
    """The scene's floor: labelled floor pixels, else RANSAC over its depth, else the camera's pose."""
    valid = valid_depth(_depth(scene))
    if not valid.any():
        raise UserError(f"Scene {scene.scene_id} has no valid depth pixel, so it has no floor to draw a map on.")
    classes = floor_labels() if floor_classes is None else frozenset(floor_classes)
    mask = _floor_mask(scene, classes)
    if mask is not None:
        picked = np.flatnonzero(mask & valid)
        if picked.size >= MIN_LABEL_POINTS:
            plane = fit_plane(_cloud(scene, picked[::max(1, picked.size // FIT_POINTS)]), upright=False,
                              source="floor-label")
            if plane is not None:
                return plane
    picked = np.flatnonzero(valid)
    plane = fit_plane(_cloud(scene, picked[::max(1, picked.size // FIT_POINTS)]), upright=True, source="ransac",
                      triples=_local_triples(scene, picked, valid))
    if plane is not None:
        return plane
    if camera_height is not None and camera_pitch is not None:
        return plane_from_camera(camera_height, camera_pitch)
    raise UserError(f"Scene {scene.scene_id} shows no floor (no floor pixels, no plane facing up in its depth); "
                    "give --camera-height and --camera-pitch.")


def _local_triples(scene: Scene, picked: np.ndarray, valid: np.ndarray, seed: int = 0) -> np.ndarray:
    """RANSAC hypotheses from image patches: an anchor pixel and two pixels within
    :data:`PATCH_PX` of it (so each surface is drawn about as often as it is seen); K×3×3."""
    rng = np.random.default_rng(seed)
    h, w = valid.shape
    anchors = picked[rng.integers(0, picked.size, HYPOTHESES)]
    rows, cols = np.divmod(anchors, w)
    pixels = [anchors]
    for _ in range(2):
        r = np.clip(rows + rng.integers(-PATCH_PX, PATCH_PX + 1, anchors.size), 0, h - 1)
        c = np.clip(cols + rng.integers(-PATCH_PX, PATCH_PX + 1, anchors.size), 0, w - 1)
        pixels.append(r * w + c)
    pixels = np.stack(pixels, axis=1)                                   # K×3 flat indices
    pixels = pixels[valid.ravel()[pixels].all(axis=1)]
    return _cloud(scene, pixels.ravel()).T.reshape(-1, 3, 3)


def _factor(axis: np.ndarray, fu: np.ndarray, fv: np.ndarray) -> np.ndarray:
    """H×W float32 ``axis · ray(u, v)``: a map coordinate of a pixel's point is ``depth × factor``."""
    return (np.float32(axis[0]) * fu)[None, :] + (np.float32(axis[1]) * fv + np.float32(axis[2]))[:, None]


def scene_costmap(scene: Scene, maps: dict[str, np.ndarray], *, types=None, mode: str | None = None,
                  resolution: float = DEFAULT_RESOLUTION, max_height: float = DEFAULT_MAX_HEIGHT,
                  keepout_threshold: float | dict[str, float] = 0.5, plane: FloorPlane | None = None, floor_classes=None,
                  camera_height: float | None = None, camera_pitch: float | None = None) -> Costmap:
    """Top-down grids of ``maps`` (type → H×W risk in [0, 1], the scene's heatmaps) on the floor.

    Every step is whole-image numpy: a map coordinate of pixel (u, v) is ``depth × (axis · ray)``,
    the ray factors broadcast from one row and one column; cells take the maximum with
    ``np.maximum.at`` (int32 indices: numpy's fast path)."""
    _check(resolution, max_height, keepout_threshold)
    types = tuple(maps) if types is None else tuple(types)
    missing = [t for t in types if t not in maps]
    if missing:
        raise UserError(f"Scene {scene.scene_id} has no map for {', '.join(missing)}; it has {', '.join(maps) or 'none'}.")
    depth = _depth(scene)
    for t in types:
        if maps[t].shape != depth.shape:
            raise UserError(f"Scene {scene.scene_id}: the {t} map is {maps[t].shape} but the depth is {depth.shape}.")
    if plane is None:
        plane = floor_plane(scene, floor_classes=floor_classes, camera_height=camera_height, camera_pitch=camera_pitch)
    axes = map_axes(plane)
    h, w = depth.shape
    fu, fv = (f.astype(np.float32) for f in ray_factors(w, h, scene.intrinsics))
    height = depth * _factor(axes[:, 2], fu, fv)
    height += np.float32(plane.offset)
    # depth 0 gives the camera's own height, NaN/inf fall out of the band: depth > 0 is the validity test
    band = np.flatnonzero((depth > 0) & (height >= -BELOW_FLOOR_M) & (height <= max_height))
    if band.size == 0:
        raise UserError(f"Scene {scene.scene_id} has no depth point within {max_height} m of its floor.")
    z = depth.ravel()[band]
    inv = np.float32(1.0 / resolution)
    xs = z * _factor(axes[:, 0] * inv, fu, fv).ravel()[band]      # map x, y in cells
    ys = z * _factor(axes[:, 1] * inv, fu, fv).ravel()[band]
    c0, r0 = np.floor(xs.min()), np.floor(ys.min())
    cols, rows = int(np.floor(xs.max() - c0)) + 1, int(np.floor(ys.max() - r0)) + 1
    if rows * cols > MAX_CELLS:
        raise UserError(f"Scene {scene.scene_id} at --resolution {resolution:g} needs {rows}×{cols} cells "
                        f"(over {MAX_CELLS:,}); choose a coarser resolution.")
    xs -= c0                                              # the same float ops as the extent: no index overflows
    ys -= r0
    cell = ys.astype(np.int32)                            # row counted up from the origin (flipped below)
    cell *= cols
    cell += xs.astype(np.int32)                           # int32: numpy's fast path for ufunc.at
    counts = np.bincount(cell, minlength=rows * cols).reshape(rows, cols)[::-1]
    unknown = counts == 0
    grids = {}
    for t in types:
        grid = np.zeros(rows * cols, dtype=np.float32)
        np.maximum.at(grid, cell, np.asarray(maps[t], dtype=np.float32).ravel()[band])
        grid = np.ascontiguousarray(grid.reshape(rows, cols)[::-1])
        grid[unknown] = np.nan
        grids[t] = grid
    x0, y0 = round(float(c0) * resolution, 9), round(float(r0) * resolution, 9)
    return Costmap(scene.scene_id, types, float(resolution), (x0, y0), grids,
                   counts.astype(np.int32), plane, axes, float(max_height),
                   _levels(keepout_threshold, types), mode, {"points_in_band": int(band.size)})


def _levels(keepout_threshold, types) -> float | dict[str, float]:
    """A float, or a dict with one float per type (a per-type dict must name every type; one level
    for every type is kept as that number)."""
    if not isinstance(keepout_threshold, dict):
        return float(keepout_threshold)
    missing = [t for t in types if t not in keepout_threshold]
    if missing:
        raise UserError(f"No keep-out threshold for {', '.join(missing)}.")
    levels = {t: float(keepout_threshold[t]) for t in types}
    return next(iter(levels.values())) if len(set(levels.values())) == 1 else levels


def costmap(result, scene: Scene, *, mode: str | None = None, types=None, keepout_threshold: float | None = None,
            **options) -> Costmap:
    """On board: the grids of an in-memory ``SceneResult`` (its ``mode``'s maps after propagation,
    the primary by default) over the ``Scene`` it scored; ``keepout_threshold`` defaults to the
    scorer's decision threshold. ``options``: :func:`scene_costmap` keywords."""
    if result.scene_id != scene.scene_id:
        raise UserError(f"The result is for scene {result.scene_id!r} but the scene is {scene.scene_id!r}.")
    chosen = result._mode(mode)
    if not chosen.heatmaps:
        raise UserError(f"Scene {scene.scene_id} was scored without maps (maps='none'); score it with maps to export a costmap.")
    threshold = result.threshold if keepout_threshold is None else keepout_threshold
    return scene_costmap(scene, chosen.heatmaps, types=types or result.types, mode=chosen.mode,
                         keepout_threshold=threshold, **options)
