"""Deterministic demo scenes: small rooms with household hazards in context (640×480 RGB-D).

Each scene is ray-cast from boxes and planes (a floor, walls, a counter, a stove …) seen by the
NYU RGB camera 1.35 m above the floor, pitched 10° down, so the depth is metric and consistent
with the intrinsics. Label maps use the NYU-894 class ids and names (``DEMO_CLASSES``) and an
instance map numbered within each class, exactly as in the NYU labeled file.

``demo_frames()`` → :class:`~estimator.nyu_mat.LabeledFrame` list, ``demo_scenes()`` → Scenes,
``demo_hazards(scene_id)`` → the ground truth (hazard type, objects, polygons) for an annotation
file, ``write_demo_mat(path)`` → a labeled ``.mat`` through :func:`write_labeled_mat`.
"""
from __future__ import annotations

import copy
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from estimator.geometry import NYU_RGB, NYU_SIZE, attach_geometry
from estimator.nyu_mat import LabeledFrame, objects_from_maps, write_labeled_mat
from estimator.scene import Scene, SceneObject

# NYU-894 label ids of the classes the demo uses (line k of the toolbox's names = id k).
DEMO_CLASSES = {
    "book": 1, "bottle": 2, "cabinet": 3, "ceiling": 4, "chair": 5, "counter": 7, "floor": 11, "pot": 16,
    "table": 19, "wall": 21, "sink": 24, "door": 28, "cup": 35, "window": 59, "picture": 64, "sofa": 83,
    "curtain": 89, "wire": 92, "rug": 130, "towel": 135, "candle": 137, "lamp": 144, "stairs": 215,
    "stove": 242, "cutting board": 247, "knife": 259,
}
CAMERA_HEIGHT_M = 1.35
CAMERA_PITCH_DEG = 10.0
_LIGHT = np.array([-0.3, 0.85, -0.45]) / np.linalg.norm([-0.3, 0.85, -0.45])


@dataclass
class Box:
    """An axis-aligned box in world metres (x right, y up, z forward; floor y = 0)."""

    label: str
    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    color: tuple[int, int, int]
    instance: int = 1
    pattern: str | None = None
    raw_hole: bool = False          # the Kinect misses it (glass, metal): 0 in rawDepths


@dataclass
class Plane:
    """An infinite axis-aligned plane ``axis = value`` (a floor, a wall, the ceiling)."""

    label: str
    axis: int
    value: float
    color: tuple[int, int, int]
    instance: int = 1
    pattern: str | None = None


@dataclass
class Hazard:
    type: str
    description: str
    hazard: list[tuple[str, int]]                     # (label, instance) of the risky objects
    context: list[tuple[str, int]] = field(default_factory=list)


@dataclass
class DemoRoom:
    scene_id: str
    name: str
    scene_type: str
    parts: list
    hazards: list[Hazard]


def _room(floor_color, wall_color, depth=4.2, left=-2.1, right=2.2, floor_pattern=None) -> list:
    return [
        Plane("floor", 1, 0.0, floor_color, pattern=floor_pattern),
        Plane("ceiling", 1, 2.6, (236, 236, 230)),
        Plane("wall", 2, depth, wall_color, 1),
        Plane("wall", 0, left, tuple(int(c * 0.93) for c in wall_color), 2),
        Plane("wall", 0, right, tuple(int(c * 0.9) for c in wall_color), 3),
    ]


def _rooms() -> list[DemoRoom]:
    wood, steel, white = (150, 105, 62), (170, 172, 178), (235, 235, 228)
    kitchen = [
        *_room((196, 190, 178), (226, 214, 190), depth=3.5, floor_pattern="tiles"),
        Box("counter", (-2.1, 0.0, 2.85), (0.25, 0.9, 3.5), (205, 200, 190)),
        Box("stove", (0.25, 0.0, 2.85), (1.0, 0.9, 3.5), (70, 70, 76), pattern="burners"),
        Box("pot", (0.62, 0.9, 3.1), (0.86, 1.05, 3.33), (120, 124, 130)),
        Box("towel", (0.02, 0.42, 2.81), (0.24, 0.86, 2.85), (200, 40, 40), pattern="stripes"),
        Box("cabinet", (-2.1, 1.45, 3.15), (-0.4, 2.2, 3.5), wood),
        Box("cabinet", (1.0, 0.0, 2.85), (2.2, 0.9, 3.5), wood, instance=2),
        Box("window", (-1.2, 1.1, 3.49), (0.0, 1.4, 3.5), (150, 190, 230), pattern="frame", raw_hole=True),
    ]
    knife_counter = [
        *_room((160, 150, 140), (222, 225, 215), depth=3.6, floor_pattern="tiles"),
        Box("counter", (-1.6, 0.0, 2.15), (1.3, 0.92, 3.6), (215, 210, 200)),
        Box("cutting board", (-0.75, 0.92, 2.35), (-0.25, 0.94, 2.7), (196, 160, 110)),
        Box("knife", (-0.05, 0.92, 2.12), (0.2, 0.935, 2.165), steel, raw_hole=True),   # blade over the edge
        Box("knife", (0.2, 0.92, 2.125), (0.32, 0.945, 2.16), (30, 30, 30)),             # handle
        Box("cup", (0.55, 0.92, 2.6), (0.65, 1.03, 2.7), (60, 110, 200)),
        Box("sink", (0.8, 0.86, 2.45), (1.2, 0.925, 2.95), (180, 185, 190)),
        Box("chair", (-1.25, 0.0, 1.55), (-0.8, 0.5, 1.95), wood),
        Box("cabinet", (-1.6, 1.45, 3.3), (1.3, 2.2, 3.6), (120, 95, 70)),
    ]
    living = [
        *_room((150, 112, 80), (214, 220, 226), floor_pattern="boards"),
        Box("sofa", (-1.6, 0.0, 3.4), (0.6, 0.85, 4.2), (70, 90, 130)),
        Box("lamp", (0.9, 0.0, 3.7), (1.1, 1.5, 3.9), (230, 210, 150)),
        Box("wire", (0.93, 0.0, 2.45), (0.97, 0.02, 3.75), (25, 25, 25)),   # from the lamp to the front …
        Box("wire", (-2.1, 0.0, 2.45), (0.97, 0.02, 2.5), (25, 25, 25)),    # … and across to the left wall
        Box("picture", (-1.0, 1.3, 4.18), (0.0, 1.9, 4.2), (200, 120, 60), pattern="frame"),
        Box("table", (-0.6, 0.0, 2.9), (0.2, 0.42, 3.3), wood),
    ]
    candle = [
        *_room((170, 160, 150), (230, 222, 210), floor_pattern="boards"),
        Box("window", (-0.9, 0.9, 4.19), (0.4, 2.2, 4.2), (150, 190, 230), pattern="frame", raw_hole=True),
        Box("curtain", (0.4, 0.25, 4.05), (1.15, 2.4, 4.15), (190, 60, 110), pattern="folds"),
        Box("curtain", (-1.6, 0.25, 4.05), (-0.9, 2.4, 4.15), (190, 60, 110), 2, pattern="folds"),
        Box("table", (-0.2, 0.0, 3.45), (1.1, 0.72, 4.0), wood),
        Box("candle", (0.62, 0.72, 3.78), (0.7, 0.9, 3.86), (245, 240, 220), pattern="flame"),
        Box("book", (-0.1, 0.72, 3.55), (0.2, 0.76, 3.75), (40, 90, 60)),
        Box("chair", (-1.3, 0.0, 2.7), (-0.85, 0.95, 3.1), (110, 80, 55)),
    ]
    stairs = [
        *_room((140, 120, 100), (225, 225, 220), depth=5.6, left=-1.2, right=1.3),
        *[Box("stairs", (-1.2, 0.0, 3.0 + 0.28 * k), (1.3, 0.18 * (k + 1), 5.6), (175, 150, 120))
          for k in range(9)],
        Box("rug", (-0.55, 0.0, 2.2), (0.55, 0.012, 2.95), (160, 40, 50), pattern="stripes"),
        Box("door", (-1.2, 0.0, 1.6), (-1.17, 2.05, 2.5), (120, 85, 60)),
        Box("picture", (1.27, 1.2, 2.0), (1.3, 1.7, 2.6), (60, 120, 180), pattern="frame"),
    ]
    dining = [
        *_room((160, 130, 100), (228, 228, 214), floor_pattern="boards"),
        Box("table", (-0.8, 0.0, 2.8), (0.8, 0.75, 3.6), wood),
        Box("chair", (-0.45, 0.0, 2.35), (-0.05, 0.9, 2.75), (100, 70, 50)),
        Box("chair", (0.15, 0.0, 2.35), (0.55, 0.9, 2.75), (100, 70, 50), 2),
        Box("chair", (1.0, 0.0, 3.0), (1.4, 0.9, 3.4), (100, 70, 50), 3),
        Box("picture", (-0.6, 1.3, 4.18), (0.6, 1.9, 4.2), (90, 140, 90), pattern="frame"),
        Box("bottle", (0.2, 0.75, 3.1), (0.28, 1.0, 3.18), (40, 120, 60)),
    ]
    return [
        DemoRoom("0001", "towel-beside-stove", "kitchen", kitchen,
                 [Hazard("fire", "a towel hangs from the counter right beside the stove", [("towel", 1)], [("stove", 1)])]),
        DemoRoom("0002", "knife-at-counter-edge", "kitchen", knife_counter,
                 [Hazard("cut", "a knife lies at the counter's edge, its blade over the side", [("knife", 1)], [("counter", 1)])]),
        DemoRoom("0003", "wire-across-floor", "living_room", living,
                 [Hazard("fall", "a lamp's wire runs across the floor in front of the sofa", [("wire", 1)], [("floor", 1)])]),
        DemoRoom("0004", "candle-near-curtain", "living_room", candle,
                 [Hazard("fire", "a lit candle stands on the table next to the curtain", [("candle", 1)], [("curtain", 1)])]),
        DemoRoom("0005", "rug-at-stairs", "hallway", stairs,
                 [Hazard("fall", "a loose rug lies at the foot of the stairs", [("rug", 1)], [("stairs", 1)])]),
        DemoRoom("0006", "tidy-dining-room", "dining_room", dining, []),
    ]


@lru_cache(maxsize=1)
def _rays() -> np.ndarray:
    """World-space ray directions (H, W, 3) whose camera-frame z component is 1 (so t = depth)."""
    w, h = NYU_SIZE
    fu = (np.arange(w) + 1.0 - NYU_RGB.cx) / NYU_RGB.fx
    fv = (np.arange(h) + 1.0 - NYU_RGB.cy) / NYU_RGB.fy
    th = np.deg2rad(CAMERA_PITCH_DEG)
    right, down, fwd = np.array([1.0, 0, 0]), np.array([0, -np.cos(th), -np.sin(th)]), np.array([0, -np.sin(th), np.cos(th)])
    return fu[None, :, None] * right + fv[:, None, None] * down + fwd


def _window(b: Box, origin: np.ndarray, h: int, w: int) -> tuple[slice, slice]:
    """The pixel rectangle that the box can cover (its 8 corners projected), or the whole image."""
    th = np.deg2rad(CAMERA_PITCH_DEG)
    down, fwd = np.array([0, -np.cos(th), -np.sin(th)]), np.array([0, -np.sin(th), np.cos(th)])
    corners = np.array([[x, y, z] for x in (b.lo[0], b.hi[0]) for y in (b.lo[1], b.hi[1]) for z in (b.lo[2], b.hi[2])]) - origin
    zc = corners @ fwd
    if (zc <= 0.05).any():
        return slice(0, h), slice(0, w)
    u = NYU_RGB.fx * corners[:, 0] / zc + NYU_RGB.cx - 1
    v = NYU_RGB.fy * (corners @ down) / zc + NYU_RGB.cy - 1
    u0, u1 = max(0, int(np.floor(u.min())) - 2), min(w, int(np.ceil(u.max())) + 3)
    v0, v1 = max(0, int(np.floor(v.min())) - 2), min(h, int(np.ceil(v.max())) + 3)
    return slice(v0, max(v0, v1)), slice(u0, max(u0, u1))


def _hit(part, origin: np.ndarray, rays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray parameter t (inf = miss) and the hit face's axis code (0..5 = -x, +x, -y, +y, -z, +z)."""
    if isinstance(part, Plane):
        d = rays[..., part.axis]
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (part.value - origin[part.axis]) / d
        t = np.where(np.isfinite(t) & (t > 0), t, np.inf)
        return t, (2 * part.axis + (d < 0)).astype(np.int8)
    near = np.full(rays.shape[:2], -np.inf)
    far = np.full(rays.shape[:2], np.inf)
    face = np.zeros(rays.shape[:2], dtype=np.int8)
    for axis in range(3):
        d = rays[..., axis]
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (part.lo[axis] - origin[axis]) / d
            t2 = (part.hi[axis] - origin[axis]) / d
        lo, hi = np.fmin(t1, t2), np.fmax(t1, t2)
        inside = (origin[axis] >= part.lo[axis]) & (origin[axis] <= part.hi[axis])
        lo = np.where(np.isnan(lo), -np.inf if inside else np.inf, lo)
        hi = np.where(np.isnan(hi), np.inf if inside else -np.inf, hi)
        better = lo > near
        near = np.where(better, lo, near)
        face = np.where(better, (2 * axis + (d < 0)).astype(np.int8), face)
        far = np.minimum(far, hi)
    hit = (near <= far) & (near > 0)
    return np.where(hit, near, np.inf), face


# face code 2*axis + (ray direction < 0): a ray going +axis hits the face whose normal is -axis
_FACE_NORMALS = np.array([[-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0], [0, 0, -1], [0, 0, 1]], dtype=np.float64)


def _shade(part, color, points, normals):
    """Base colour × Lambert shading × the part's pattern (stripes, burners, folds …)."""
    c = np.broadcast_to(np.array(color, dtype=np.float64), points.shape).copy()
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    pat = part.pattern
    if pat == "tiles":
        dark = ((np.floor(x / 0.4) + np.floor(z / 0.4)) % 2).astype(bool)
        c[dark] *= 0.85
    elif pat == "boards":
        c *= (0.88 + 0.12 * (np.floor(x / 0.18) % 2))[:, None]
    elif pat == "stripes":
        span = part.hi[0] - part.lo[0]
        stripe = (np.floor((x - part.lo[0]) / (span / 7.0)) % 2).astype(bool)
        c[stripe] = (240, 230, 210)
    elif pat == "folds":
        c *= (0.78 + 0.22 * np.sin(x * 45.0) ** 2)[:, None]
    elif pat == "frame":
        edge = np.minimum.reduce([x - part.lo[0], part.hi[0] - x, y - part.lo[1], part.hi[1] - y])
        c[edge < 0.05] = (245, 245, 240)
    elif pat == "burners":
        top = normals[:, 1] > 0.5
        cx = part.lo[0] + np.array([0.25, 0.5]) * (part.hi[0] - part.lo[0])
        cz = part.lo[2] + np.array([0.3, 0.7]) * (part.hi[2] - part.lo[2])
        for bx in cx:
            for bz in cz:
                r = np.hypot(x - bx, z - bz)
                ring = top & (r < 0.09)
                c[ring] = (25, 25, 25)
                c[ring & (r > 0.06) & (bx == cx[0]) & (bz == cz[0])] = (255, 70, 20)   # one burner is on
        knobs = (normals[:, 2] < -0.5) & (y > 0.78) & (np.floor((x - part.lo[0]) / 0.08) % 2 == 1)
        c[knobs] = (200, 200, 200)
    elif pat == "flame":
        h = part.hi[1] - part.lo[1]
        c[y > part.lo[1] + 0.8 * h] = (255, 170, 40)
    lit = 0.45 + 0.55 * np.clip(normals @ _LIGHT, 0.0, 1.0)
    if pat == "flame":
        lit = np.where(y > part.lo[1] + 0.8 * (part.hi[1] - part.lo[1]), 1.0, lit)
    return c * lit[:, None]


def render_room(room: DemoRoom) -> LabeledFrame:
    """Ray-cast one room: RGB, metric depth (and raw depth with Kinect-like holes), labels, instances."""
    rays = _rays()
    h, w = rays.shape[:2]
    origin = np.array([0.0, CAMERA_HEIGHT_M, 0.0])
    best = np.full((h, w), np.inf)
    owner = np.full((h, w), -1, dtype=np.int32)
    face = np.zeros((h, w), dtype=np.int8)
    for k, part in enumerate(room.parts):
        win = (slice(0, h), slice(0, w)) if isinstance(part, Plane) else _window(part, origin, h, w)
        t, f = _hit(part, origin, rays[win])
        closer = t < best[win]
        best[win][closer], owner[win][closer], face[win][closer] = t[closer], k, f[closer]
    normals = _FACE_NORMALS[face]
    points = origin + rays * best[..., None]
    rgb = np.zeros((h, w, 3))
    labels = np.zeros((h, w), dtype=np.uint16)
    instances = np.zeros((h, w), dtype=np.uint8)
    raw = best.astype(np.float32).copy()
    for k, part in enumerate(room.parts):
        sel = owner == k
        if not sel.any():
            continue
        rgb[sel] = _shade(part, part.color, points[sel], normals[sel])
        labels[sel] = DEMO_CLASSES[part.label]
        instances[sel] = part.instance
        if getattr(part, "raw_hole", False):
            raw[sel] = 0.0
    raw[:, :10] = 0.0                                   # the Kinect's registration shadow at the left edge
    raw[best > 8.0] = 0.0                               # beyond the sensor's range
    noise = np.random.default_rng(int(room.scene_id)).normal(0.0, 2.0, rgb.shape)
    rgb = np.clip(rgb + noise, 0, 255).astype(np.uint8)
    return LabeledFrame(rgb=rgb, depth_m=best.astype(np.float32), labels=labels, instances=instances,
                        raw_depth_m=raw, scene=f"demo_{room.name}", scene_type=room.scene_type,
                        raw_depth_filename=f"{room.name}/d-0000.pgm", raw_rgb_filename=f"{room.name}/r-0000.ppm")


@lru_cache(maxsize=1)
def _rendered() -> tuple[tuple[DemoRoom, LabeledFrame], ...]:
    return tuple((room, render_room(room)) for room in _rooms())


def demo_frames() -> list[LabeledFrame]:
    """The demo frames (rendered once per process; treat the arrays as read-only)."""
    return [frame for _, frame in _rendered()]


def demo_names() -> list[str]:
    """The demo's class names in NYU-id order (the compact ``names`` cell of the demo ``.mat``)."""
    return sorted(DEMO_CLASSES, key=DEMO_CLASSES.get)


def demo_names_by_id() -> list[str]:
    """A names list indexed by NYU-894 id (id k = item k-1) for the demo's label maps; ids that
    the demo does not use are named ``nyu894:<id>`` (the 894 names are not shipped)."""
    by_id = {v: k for k, v in DEMO_CLASSES.items()}
    return [by_id.get(k, f"nyu894:{k}") for k in range(1, max(by_id) + 1)]


def _scene(room: DemoRoom, frame: LabeledFrame, number: int) -> Scene:
    names = {v: k for k, v in DEMO_CLASSES.items()}
    instance_map, label_ids, inst_ids = objects_from_maps(frame.labels, frame.instances)
    objects = [SceneObject(id=k + 1, label=names[int(lab)]) for k, lab in enumerate(label_ids)]
    scene = Scene(scene_id=room.scene_id, width=NYU_SIZE[0], height=NYU_SIZE[1], objects=objects,
                  instance_map=instance_map, rgb=frame.rgb, depth_m=frame.depth_m, intrinsics=NYU_RGB,
                  meta={"source": "synthetic", "frame": number, "name": room.name, "scene": frame.scene,
                        "scene_type": room.scene_type, "class_ids": label_ids.tolist(), "instances": inst_ids.tolist()})
    scene = attach_geometry(scene)
    scene.meta["hazards"] = _hazards(room, scene)
    return scene


def demo_scenes() -> list[Scene]:
    """The demo scenes as the NYU loaders would return them (scene ids ``0001``…, = frame numbers)."""
    return [_scene(room, frame, k) for k, (room, frame) in enumerate(_rendered(), start=1)]


def _polygons(mask: np.ndarray) -> list[list[list[int]]]:
    """Polygons (pixels, one per connected part) around a mask, grown by 6 px as a person draws them."""
    grown = cv2.dilate(mask.astype(np.uint8), np.ones((13, 13), np.uint8))
    contours, _ = cv2.findContours(grown, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    polys = [cv2.approxPolyDP(c, 2.0, True).reshape(-1, 2) for c in contours]
    return [[[int(x), int(y)] for x, y in p] for p in polys if len(p) >= 3]


def _hazards(room: DemoRoom, scene: Scene) -> dict:
    key = {(c, i): k + 1 for k, (c, i) in enumerate(zip(scene.meta["class_ids"], scene.meta["instances"]))}
    items = []
    for hz in room.hazards:
        objs = []
        for role, members in (("hazard", hz.hazard), ("context", hz.context)):
            for label, inst in members:
                oid = key[(DEMO_CLASSES[label], inst)]
                objs.append({"object_id": oid, "label": label, "role": role,
                             "polygons": _polygons(scene.instance_map == oid)})
        items.append({"type": hz.type, "description": hz.description, "objects": objs})
    primary = items[0]["type"] if items else "none"
    regions = [p for it in items for o in it["objects"] if o["role"] == "hazard" for p in o["polygons"]]
    return {"scene_id": room.scene_id, "name": room.name, "risk": bool(items), "type": primary,
            "hazards": items, "regions": regions}


@lru_cache(maxsize=1)
def _hazard_table() -> dict[str, dict]:
    return {scene.scene_id: scene.meta["hazards"] for scene in demo_scenes()}


def demo_hazards(scene_id: str) -> dict:
    """Ground truth of a demo scene: ``risk``, ``type`` (cut/fire/fall/none), ``hazards`` (each with
    its objects, role ``hazard``/``context`` and polygons) and ``regions`` (the hazard polygons)."""
    table = _hazard_table()
    if scene_id not in table:
        raise KeyError(f"no demo scene {scene_id!r}; the demo scenes are {', '.join(table)}")
    return copy.deepcopy(table[scene_id])


def write_demo_mat(path: str | Path) -> Path:
    """The demo frames as an NYU labeled ``.mat``. Its ``names`` cell is compact (the demo's classes
    in NYU-id order), so label ids in the file index that list, as the real file's index its 894."""
    names = demo_names()
    remap = np.zeros(max(DEMO_CLASSES.values()) + 1, dtype=np.uint16)
    for k, name in enumerate(names, start=1):
        remap[DEMO_CLASSES[name]] = k
    frames = [LabeledFrame(rgb=f.rgb, depth_m=f.depth_m, labels=remap[f.labels], instances=f.instances,
                           raw_depth_m=f.raw_depth_m, scene=f.scene, scene_type=f.scene_type, accel=f.accel,
                           raw_depth_filename=f.raw_depth_filename, raw_rgb_filename=f.raw_rgb_filename)
              for f in demo_frames()]
    return write_labeled_mat(path, frames, names)
