"""A generated RGB-D frame for the navigation tests: a camera ``HEIGHT`` m above a floor, pitched
``PITCH`` degrees down, looking at a box standing on the floor at a known place (ray-cast, so the
depth is exact), with a hole in the depth where nothing is measured."""
from __future__ import annotations

import numpy as np

from estimator.geometry import NYU_RGB, attach_geometry
from estimator.scene import Scene, SceneObject
from navigation.floor import plane_from_camera
from navigation.grid import map_axes

HEIGHT, PITCH = 1.3, 15.0
BOX = ((0.3, 0.7), (2.3, 2.7), 0.5)            # map x range, y range, height (metres)
BOX_CENTRE = (0.5, 2.5)
HOLE = (slice(400, 440), slice(100, 160))      # rows, cols of floor pixels without depth


def rays(width=640, height=480):
    """Per-pixel camera rays with z = 1 (so the distance along a ray is the depth)."""
    u = (np.arange(width) + 1.0 - NYU_RGB.cx) / NYU_RGB.fx
    v = (np.arange(height) + 1.0 - NYU_RGB.cy) / NYU_RGB.fy
    return np.stack(np.broadcast_arrays(u[None, :], v[:, None], np.ones((height, width))), axis=-1)


def box_scene(*, floor_label: str | None = "floor", scene_id: str = "box", hole: bool = True,
              height: float = HEIGHT, pitch: float = PITCH, box=BOX) -> Scene:
    axes = map_axes(plane_from_camera(height, pitch))
    r = rays() @ axes                           # ray directions in the map frame (x, y, z up)
    origin = np.array([0.0, 0.0, height])
    with np.errstate(divide="ignore", invalid="ignore"):
        t_floor = np.where(r[..., 2] < 0, -height / r[..., 2], np.inf)
        lo = np.array([box[0][0], box[1][0], 0.0])
        hi = np.array([box[0][1], box[1][1], box[2]])
        t1, t2 = (lo - origin) / r, (hi - origin) / r
        near = np.nanmax(np.minimum(t1, t2), axis=-1)
        far = np.nanmin(np.maximum(t1, t2), axis=-1)
    on_box = (near <= far) & (near > 0)
    depth = np.where(on_box, near, t_floor)
    depth = np.where(np.isfinite(depth) & (depth < 10), depth, 0.0).astype(np.float32)
    instance = np.where(on_box, 1, 0).astype(np.int32)
    objects = [SceneObject(id=1, label="stove")]
    if floor_label:
        instance[(instance == 0) & (depth > 0)] = 2
        objects.append(SceneObject(id=2, label=floor_label))
    if hole:
        depth[HOLE] = 0.0
    scene = Scene(scene_id, 640, 480, objects, instance_map=instance,
                  rgb=np.full((480, 640, 3), 128, np.uint8), depth_m=depth, intrinsics=NYU_RGB)
    return attach_geometry(scene)


def hole_centre_on_floor() -> tuple[float, float]:
    """Map x, y of the floor point seen through the middle of the depth hole."""
    axes = map_axes(plane_from_camera(HEIGHT, PITCH))
    ray = rays()[(HOLE[0].start + HOLE[0].stop) // 2, (HOLE[1].start + HOLE[1].stop) // 2] @ axes
    t = -HEIGHT / ray[2]
    return float(t * ray[0]), float(t * ray[1])
