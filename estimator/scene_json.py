"""Scene JSON (DESIGN §6): a detector's output (Detic-like) or hand-made detections → Scenes.

``{"scenes": [{"scene_id", "width", "height", "intrinsics", "depth_png", "depth_scale_m",
"rgb_png", "objects": [{"id", "label", "score", "bbox", "mask_png", "centroid_m"}]}]}``.
File paths are relative to the JSON file. An object without a mask is painted as its box; where
masks/boxes overlap, the smaller object keeps the pixel (so a knife stays visible on a counter).
An object with ``centroid_m`` keeps it and needs no depth; the others get the median of the
valid depth in their pixels, or ``depth_valid=False``.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from warehouse.errors import UserError

from .frames import read_png
from .images import MAX_PIXELS, MAX_SIDE, image_size
from .geometry import NYU_RGB, attach_geometry, warn_without_depth
from .scene import MAX_OBJECTS, Intrinsics, Scene, SceneObject



def read_scene_json(path: str | Path) -> list[dict]:
    """The list of scene dicts in the file (``{"scenes": [...]}`` or one scene object)."""
    path = Path(path)
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UserError(f"Scene JSON {path} does not exist.") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise UserError(f"{path} is not valid JSON ({err}).") from None
    except RecursionError:
        raise UserError(f"Scene JSON {path} nests arrays or objects too deeply to read.") from None
    if isinstance(data, dict) and "scenes" in data:
        scenes = data["scenes"]
    elif isinstance(data, dict) and "objects" in data:
        scenes = [data]
    else:
        raise UserError(f"{path} must hold {{\"scenes\": [...]}} (DESIGN §6).")
    if not isinstance(scenes, list) or not all(isinstance(s, dict) for s in scenes):
        raise UserError(f"{path}: \"scenes\" must be a list of scene objects.")
    return scenes


def iter_scene_json(path: str | Path, frames: list[int] | None = None) -> Iterator[Scene]:
    """Scenes of a scene JSON file; ``frames`` keeps the scenes at those 1-based positions."""
    path = Path(path)
    scenes = read_scene_json(path)
    wanted = set(frames) if frames else None
    return (scene_from_dict(spec, base=path.parent, where=f"{path} scene {pos}")
            for pos, spec in enumerate(scenes, start=1) if wanted is None or pos in wanted)


def _number(value: Any, what: str, where: str) -> float:
    """A finite JSON number (``NaN``/``Infinity``, which ``json`` accepts, are refused)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise UserError(f"{where}: {what} must be a number, not {value!r}.")
    value = float(value)
    if not math.isfinite(value):
        raise UserError(f"{where}: {what} must be a finite number, not {value!r}.")
    return value


def _file(spec: dict, key: str, base: Path, where: str) -> Path:
    """A file named by ``key``, relative to the JSON file: a non-empty string."""
    name = spec[key]
    if not isinstance(name, str) or not name.strip():
        raise UserError(f"{where}: {key} must name a file, not {name!r}.")
    return base / name


def _side(value: Any, what: str, where: str) -> int:
    number = _number(value, what, where)
    if number != int(number) or not 1 <= number <= MAX_SIDE:
        raise UserError(f"{where}: {what} must be a whole number of pixels from 1 to {MAX_SIDE}, not {value!r}.")
    return int(number)


def _image_size(spec: dict, base: Path, where: str) -> tuple[int, int]:
    if "width" in spec and "height" in spec:
        w, h = _side(spec["width"], "width", where), _side(spec["height"], "height", where)
    else:
        for key in ("rgb_png", "depth_png"):
            if key in spec:
                w, h = image_size(_file(spec, key, base, where))
                break
        else:
            raise UserError(f"{where} gives neither width/height nor an image to take them from.")
    if w * h > MAX_PIXELS:
        raise UserError(f"{where}: {w}x{h} is more than the {MAX_PIXELS:,} pixels a scene may have.")
    return w, h


def scene_from_dict(spec: dict, *, base: Path = Path("."), where: str = "scene") -> Scene:
    """One scene dict → Scene (instance map from masks/boxes, depth, centroids)."""
    scene_id = str(spec.get("scene_id", where))
    where = f"{where} ({scene_id})" if "scene_id" in spec else where
    w, h = _image_size(spec, base, where)
    intr_spec = spec.get("intrinsics")
    if intr_spec is not None:
        try:
            intr = Intrinsics(**{k: _number(intr_spec[k], k, where) for k in ("fx", "fy", "cx", "cy")})
        except (KeyError, TypeError):
            raise UserError(f"{where}: intrinsics need fx, fy, cx and cy.") from None
        if intr.fx <= 0 or intr.fy <= 0:
            raise UserError(f"{where}: intrinsics fx and fy must be positive.")
    else:
        intr = NYU_RGB

    rgb = None
    if "rgb_png" in spec:
        rgb = read_png(_file(spec, "rgb_png", base, where), color=True)
        _same_size(rgb, w, h, spec["rgb_png"], where)
    depth_m = None
    if "depth_png" in spec:
        if "depth_scale_m" not in spec:
            raise UserError(f"{where} gives depth_png but no depth_scale_m (metres per depth unit).")
        scale = _number(spec["depth_scale_m"], "depth_scale_m", where)
        if scale <= 0:
            raise UserError(f"{where}: depth_scale_m must be positive (metres per depth unit).")
        raw = read_png(_file(spec, "depth_png", base, where))
        if raw.ndim != 2:
            raise UserError(f"{where}: {spec['depth_png']} must be a single-channel depth PNG.")
        _same_size(raw, w, h, spec["depth_png"], where)
        depth_m = raw.astype(np.float32) * np.float32(scale)

    raw_objects = spec.get("objects", [])
    if not isinstance(raw_objects, list):
        raise UserError(f"{where}: objects must be a list.")
    if len(raw_objects) > MAX_OBJECTS:
        raise UserError(f"{where} has {len(raw_objects):,} objects, more than the {MAX_OBJECTS:,} a scene may have; "
                        "split it or keep the detections above a score threshold.")
    objects, masks = [], []
    for k, o in enumerate(raw_objects, start=1):
        obj, mask = _object(o, k, base, w, h, where)
        objects.append(obj)
        masks.append(mask)
    ids = [o.id for o in objects]
    if len(set(map(str, ids))) != len(ids):
        raise UserError(f"{where}: object ids must be unique.")

    instance_map = paint(masks, w, h) if any(m is not None for m in masks) else None
    scene = Scene(scene_id=scene_id, width=w, height=h, objects=objects, instance_map=instance_map,
                  rgb=rgb, depth_m=depth_m, intrinsics=intr,
                  meta={"source": "scene_json", "intrinsics_given": intr_spec is not None})
    return warn_without_depth(attach_geometry(scene), where)


def _same_size(img: np.ndarray, w: int, h: int, name: str, where: str) -> None:
    if img.shape[:2] != (h, w):
        raise UserError(f"{where}: {name} is {img.shape[1]}x{img.shape[0]} but the scene is {w}x{h}.")


def _object(o: Any, k: int, base: Path, w: int, h: int, where: str) -> tuple[SceneObject, np.ndarray | None]:
    if not isinstance(o, dict) or not isinstance(o.get("label"), str) or not o["label"].strip():
        raise UserError(f"{where}: object {k} needs a non-empty \"label\".")
    object_id = o.get("id", k)
    if isinstance(object_id, bool) or not isinstance(object_id, (int, str)) or object_id == "":
        raise UserError(f"{where}: object {k} has id {object_id!r}; an id must be an integer or a non-empty string.")
    at = f"{where} object {object_id}"
    bbox = None
    if o.get("bbox") is not None:
        b = o["bbox"]
        if not isinstance(b, list) or len(b) != 4:
            raise UserError(f"{at}: bbox must be [x0, y0, x1, y1].")
        x0, y0, x1, y1 = (int(round(_number(v, "bbox", at))) for v in b)
        x0, x1 = max(0, min(x0, w)), max(0, min(x1, w))
        y0, y1 = max(0, min(y0, h)), max(0, min(y1, h))
        if x1 <= x0 or y1 <= y0:
            raise UserError(f"{at}: bbox {b} is empty inside the {w}x{h} image.")
        bbox = (x0, y0, x1, y1)
    centroid = None
    if o.get("centroid_m") is not None:
        c = o["centroid_m"]
        if not isinstance(c, list) or len(c) != 3:
            raise UserError(f"{at}: centroid_m must be [x, y, z] in metres.")
        centroid = tuple(_number(v, "centroid_m", at) for v in c)
    mask = None
    if o.get("mask_png"):
        img = read_png(_file(o, "mask_png", base, at))
        _same_size(img, w, h, o["mask_png"], at)
        mask = _cropped_mask((img.max(axis=2) if img.ndim == 3 else img) > 0)
    elif bbox is not None:
        mask = Mask(*bbox, area=(bbox[2] - bbox[0]) * (bbox[3] - bbox[1]))
    if mask is None and centroid is None:
        raise UserError(f"{at} has no mask_png, bbox or centroid_m, so it cannot be placed.")
    score = _number(o.get("score", 1.0), "score", at)
    obj = SceneObject(id=object_id, label=o["label"].strip(), score=score, bbox=bbox, centroid_m=centroid)
    return obj, mask


@dataclass(frozen=True)
class Mask:
    """An object's pixels, kept small: a box (``pixels`` None: all of it) or the mask inside its box,
    never a full-size image per object."""

    x0: int
    y0: int
    x1: int
    y1: int
    area: int
    pixels: np.ndarray | None = None


def _cropped_mask(full: np.ndarray) -> Mask:
    rows, cols = np.flatnonzero(full.any(axis=1)), np.flatnonzero(full.any(axis=0))
    if not len(rows):
        return Mask(0, 0, 0, 0, 0)
    y0, y1, x0, x1 = int(rows[0]), int(rows[-1]) + 1, int(cols[0]), int(cols[-1]) + 1
    pixels = full[y0:y1, x0:x1].copy()
    return Mask(x0, y0, x1, y1, int(pixels.sum()), pixels)


def paint(masks: list[Mask | None], w: int, h: int) -> np.ndarray:
    """Instance map from per-object masks/boxes: larger objects first, so smaller ones stay on top."""
    instance_map = np.zeros((h, w), dtype=np.int32)
    areas = [m.area if m is not None else 0 for m in masks]
    for i in sorted(range(len(masks)), key=lambda i: -areas[i]):
        m = masks[i]
        if m is None or m.area == 0:
            continue
        window = instance_map[m.y0:m.y1, m.x0:m.x1]
        if m.pixels is None:
            window[:] = i + 1
        else:
            window[m.pixels] = i + 1
    return instance_map
