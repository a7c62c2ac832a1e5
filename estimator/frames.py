"""Frame folders (DESIGN §6): RGB PNG + depth PNG + class-label PNG → a Scene.

A folder is one frame, or holds frame sub-folders (``frames/0001``, ``frames/1407``…). Objects are
the connected components (8-connected) of each class in the label image; components smaller
than ``min_area`` pixels (default 64, 0.02 % of a 640×480 frame) are specks and stay background.
An optional ``frame.json`` sidecar describes frames that the file names do not (see docs/scenes.md).
"""
from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from warehouse.errors import UserError

from .classes import ClassTable, builtin, class_table
from .geometry import GUPTA_CROP, NYU_RGB, attach_geometry, cropped, warn_without_depth
from .images import image_size
from .scene import MAX_OBJECTS, Intrinsics, Scene, SceneObject

SIDECAR = "frame.json"
DEFAULT_MIN_AREA = 64
# label file name → class set, finest first
LABEL_FILES = (("labels.png", "nyu894"), ("label.png", "nyu894"), ("label894.png", "nyu894"),
               ("label40.png", "nyu40"), ("label13.png", "nyu13"))
SIDECAR_KEYS = {"scene_id", "frame", "rgb", "depth", "raw_depth", "labels", "label_set", "depth_scale_m",
                "intrinsics", "crop_offset", "min_area", "scene_type"}


def _is_rgb(name: str) -> bool:
    return "rgb" in name or name in ("image.png", "color.png")


def is_frame_folder(path: Path, labels: str = "required") -> bool:
    """A folder with a sidecar or a label PNG is a frame; with ``labels="optional"`` (a detector
    makes the objects) so is one with an RGB PNG."""
    if (path / SIDECAR).is_file():
        return True
    if any((path / name).is_file() for name, _ in LABEL_FILES):
        return True
    return labels == "optional" and any(_is_rgb(p.name.lower()) for p in path.glob("*.png"))


def frame_folders(root: str | Path, labels: str = "required") -> list[Path]:
    """``root`` itself if it is a frame folder, else its frame sub-folders in name order."""
    root = Path(root)
    if not root.is_dir():
        raise UserError(f"Frame folder {root} does not exist.")
    if is_frame_folder(root, labels):
        return [root]
    subs = sorted(p for p in root.iterdir() if p.is_dir() and is_frame_folder(p, labels))
    if not subs:
        expected = "a label PNG (label40.png, label13.png, labels.png)" + (
            ", an RGB PNG (*rgb*.png)" if labels == "optional" else "")
        raise UserError(f"{root} holds no frame: expected {expected} or a {SIDECAR} in it or in its sub-folders.")
    return subs


def frame_number(folder: Path, sidecar: dict) -> int | None:
    """The NYU frame number (sidecar ``frame``, else a numeric folder name such as ``0001``)."""
    if "frame" in sidecar:
        value = sidecar["frame"]
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise UserError(f"{folder / SIDECAR}: frame must be a 1-based NYU frame number, not {value!r}.")
        return value
    return int(folder.name) if folder.name.isdigit() else None


def iter_frame_folders(root: str | Path, frames: list[int] | None = None, **options) -> Iterator[Scene]:
    """Scenes of every frame folder under ``root``; ``frames`` keeps only those NYU frame numbers."""
    wanted = set(frames) if frames else None
    folders = [f for f in frame_folders(root, options.get("labels", "required"))
               if wanted is None or frame_number(f, read_sidecar(f)) in wanted]
    if wanted is not None and not folders:
        raise UserError(f"None of the frames {sorted(wanted)} is under {root}.")
    return (load_frame_folder(folder, **options) for folder in folders)


def read_sidecar(folder: Path) -> dict:
    path = folder / SIDECAR
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise UserError(f"{path} is not valid JSON ({err}).") from None
    if not isinstance(data, dict):
        raise UserError(f"{path} must hold one JSON object.")
    unknown = set(data) - SIDECAR_KEYS
    if unknown:
        raise UserError(f"{path} has unknown key(s) {', '.join(sorted(unknown))}; allowed: {', '.join(sorted(SIDECAR_KEYS))}.")
    return data


def _find(folder: Path, sidecar: dict, key: str, test) -> Path | None:
    if key in sidecar:
        if not isinstance(sidecar[key], str) or not sidecar[key].strip():
            raise UserError(f"{folder / SIDECAR}: {key} must name a file, not {sidecar[key]!r}.")
        path = folder / sidecar[key]
        if not path.is_file():
            raise UserError(f"{folder / SIDECAR} names {key} file {sidecar[key]!r}, which does not exist.")
        return path
    hits = sorted(p for p in folder.glob("*.png") if test(p.name.lower()))
    if len(hits) > 1:
        raise UserError(f"{folder} has several {key} PNGs ({', '.join(p.name for p in hits)}); name one in {SIDECAR}.")
    return hits[0] if hits else None


def read_png(path: Path, *, color: bool = False) -> np.ndarray:
    """A PNG as stored (8/16-bit; colour as RGB); one sentence if missing or unreadable."""
    if not path.is_file():
        raise UserError(f"Image {path} does not exist.")
    image_size(path)                     # refused from its header, before anything is decoded
    img = cv2.imread(str(path), cv2.IMREAD_COLOR_RGB if color else cv2.IMREAD_UNCHANGED)
    if img is None:
        raise UserError(f"{path} is not a readable image.")
    return img


def read_label_png(path: Path) -> np.ndarray:
    """Class ids from a single-channel PNG, a grey PNG stored as 3 equal channels, or a palette PNG
    (Pascal-VOC style: the ids are the palette indices, read as such; OpenCV would expand the colours)."""
    if not path.is_file():
        raise UserError(f"Image {path} does not exist.")
    image_size(path)                     # bounded from its header before Pillow or OpenCV decode it
    palette = _palette_indices(path)
    if palette is not None:
        return palette
    img = read_png(path)
    if img.ndim == 3:
        if not (np.array_equal(img[..., 0], img[..., 1]) and np.array_equal(img[..., 0], img[..., 2])):
            raise UserError(f"{path} is a colour image; a label PNG must hold one class id per pixel.")
        img = img[..., 0]
    if img.dtype not in (np.uint8, np.uint16):
        raise UserError(f"{path} must be an 8- or 16-bit PNG of class ids.")
    return img


def _palette_indices(path: Path) -> np.ndarray | None:
    """A palette PNG's indices (uint8, H×W), or None for any other image (or a file Pillow cannot read)."""
    try:
        with Image.open(path) as image:
            return np.array(image, dtype=np.uint8) if image.mode == "P" else None
    except (OSError, UnidentifiedImageError):
        return None


def depth_scale(path: Path, sidecar: dict) -> float:
    """Metres per depth unit: sidecar ``depth_scale_m``, else from the name (``_1e-4m``, ``_mm``)."""
    if "depth_scale_m" in sidecar:
        value = sidecar["depth_scale_m"]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise UserError(f"depth_scale_m in {path.parent / SIDECAR} must be a positive number (metres per unit).")
        return float(value)
    name = path.stem.lower()
    match = re.search(r"(\d+(?:\.\d+)?e-?\d+)m(?:$|_)", name)
    if match:
        return float(match.group(1))
    if re.search(r"(?:^|_)mm(?:$|_)", name):
        return 0.001
    raise UserError(f"The depth scale of {path} is unknown: name it like depth_u16_mm.png / depth_u16_1e-4m.png "
                    f"or give depth_scale_m in {SIDECAR}.")


def _label_file(folder: Path, sidecar: dict, classes) -> tuple[Path, ClassTable]:
    if "labels" in sidecar:
        path = _find(folder, sidecar, "labels", lambda n: False)
        spec = sidecar.get("label_set", "nyu894")
    else:
        found = [(folder / n, s) for n, s in LABEL_FILES if (folder / n).is_file()]
        if not found:
            raise UserError(f"{folder} has no label PNG (labels.png, label40.png or label13.png).")
        path, spec = found[0]
        spec = sidecar.get("label_set", spec)
    if spec == "nyu894":
        if classes is None:
            raise UserError(f"{path} holds NYU-894 class ids; pass --classes FILE with the 894 names (line k = id k).")
        return path, class_table(classes)
    if spec in ("nyu40", "nyu13"):
        return path, builtin(spec)
    if not isinstance(spec, str) or not spec.strip():
        raise UserError(f"{folder / SIDECAR}: label_set must be nyu894, nyu40, nyu13 or a names file, not {spec!r}.")
    return path, class_table(folder / spec)


def _sidecar_intrinsics(folder: Path, spec) -> Intrinsics:
    try:
        values = {k: float(spec[k]) for k in ("fx", "fy", "cx", "cy")}
    except (KeyError, TypeError, ValueError):
        raise UserError(f"{folder / SIDECAR}: intrinsics must give numbers fx, fy, cx and cy.") from None
    if not all(map(math.isfinite, values.values())):
        raise UserError(f"{folder / SIDECAR}: intrinsics must be finite numbers, not {spec!r}.")
    if values["fx"] <= 0 or values["fy"] <= 0:
        raise UserError(f"{folder / SIDECAR}: intrinsics fx and fy must be positive.")
    return Intrinsics(**values)


def _sidecar_offset(folder: Path, spec) -> tuple[int, int]:
    if not (isinstance(spec, list) and len(spec) == 2 and all(isinstance(v, int) and v >= 0 for v in spec)):
        raise UserError(f"{folder / SIDECAR}: crop_offset must be [x0, y0], two non-negative integers.")
    return spec[0], spec[1]


def load_frame_folder(folder: str | Path, *, classes=None, depth: str = "filled",
                      min_area: int | None = None, labels: str = "required") -> Scene:
    """One frame folder → Scene with objects, instance map, metric depth and (cropped) intrinsics.

    ``depth``: ``filled`` (the in-painted depth) or ``raw`` (0 = missing); ``classes``: names for
    894-class label PNGs (a path, ``nyu40``/``nyu13``, or a :class:`ClassTable`); ``labels``:
    ``required``, or ``optional`` (a robot's frame: RGB + depth, objects to come from a detector).
    """
    folder = Path(folder)
    if depth not in ("filled", "raw"):
        raise UserError(f"depth must be 'filled' or 'raw', not {depth!r}.")
    if labels not in ("required", "optional"):
        raise UserError(f"labels must be 'required' or 'optional', not {labels!r}.")
    side = read_sidecar(folder)
    rgb_path = _find(folder, side, "rgb", _is_rgb)
    raw_path = _find(folder, side, "raw_depth", lambda n: "depth" in n and "raw" in n)
    depth_path = raw_path if depth == "raw" else _find(folder, side, "depth", lambda n: "depth" in n and "raw" not in n)
    if depth == "raw" and raw_path is None:
        raise UserError(f"{folder} has no raw depth PNG (*rawdepth*.png or raw_depth in {SIDECAR}).")
    if depth_path is None and raw_path is not None:
        depth, depth_path = "raw", raw_path    # only the raw depth is there: use it, holes and all
    has_labels = "labels" in side or any((folder / n).is_file() for n, _ in LABEL_FILES)
    if labels == "optional" and not has_labels:
        if rgb_path is None:
            raise UserError(f"{folder} has no RGB PNG (*rgb*.png) for the detector and no label PNG.")
        label_path, table = None, None
    else:
        label_path, table = _label_file(folder, side, classes)

    rgb = read_png(rgb_path, color=True) if rgb_path else None
    depth_m = None
    if depth_path is not None:
        raw = read_png(depth_path)
        if raw.ndim != 2:
            raise UserError(f"{depth_path} must be a single-channel depth PNG.")
        depth_m = raw.astype(np.float32) * np.float32(depth_scale(depth_path, side))
    rgb_size = rgb.shape[:2] if rgb is not None else None
    ids = read_label_png(label_path) if label_path else np.zeros(rgb_size, dtype=np.uint8)

    shapes = {p.name: a.shape[:2] for p, a in ((rgb_path, rgb), (depth_path, depth_m)) if a is not None}
    if len(set(shapes.values())) > 1:
        raise UserError(f"{folder}: image sizes differ ({', '.join(f'{k} {v[1]}x{v[0]}' for k, v in shapes.items())}).")
    h, w = next(iter(shapes.values())) if shapes else ids.shape

    intr = _sidecar_intrinsics(folder, side["intrinsics"]) if "intrinsics" in side else NYU_RGB
    if "crop_offset" in side:
        x0, y0 = _sidecar_offset(folder, side["crop_offset"])
    elif "intrinsics" not in side and (w, h) == (560, 425):
        x0, y0 = GUPTA_CROP   # the common NYU crop, recognised by its size
    else:
        x0, y0 = 0, 0
    intr = cropped(intr, x0, y0)
    if ids.shape != (h, w):
        if ids.shape[0] >= y0 + h and ids.shape[1] >= x0 + w and (x0 or y0):
            ids = ids[y0:y0 + h, x0:x0 + w]
        else:
            raise UserError(f"{label_path} is {ids.shape[1]}x{ids.shape[0]} but the images are {w}x{h} "
                            f"(give crop_offset in {SIDECAR} if they are a crop).")
    if table is not None:
        table.check_ids(ids, str(label_path))

    area = min_area if min_area is not None else side.get("min_area", DEFAULT_MIN_AREA)
    if isinstance(area, bool) or not isinstance(area, int) or area < 0:
        raise UserError(f"{folder}: min_area must be a non-negative whole number of pixels, not {area!r}.")
    instance_map, class_ids, bboxes, areas = components_per_class(ids, area)
    if len(class_ids) > MAX_OBJECTS:
        raise UserError(f"{label_path} gives {len(class_ids):,} objects (connected components of at least {area} px), "
                        f"more than the {MAX_OBJECTS:,} a scene may have; raise min_area in {SIDECAR}.")
    objects = [SceneObject(id=i + 1, label=table.name(int(c)), bbox=b, pixels=a)
               for i, (c, b, a) in enumerate(zip(class_ids, bboxes, areas))]
    number = frame_number(folder, side)
    scene = Scene(
        scene_id=str(side.get("scene_id", folder.name)), width=w, height=h, objects=objects,
        instance_map=instance_map, rgb=rgb, depth_m=depth_m, intrinsics=intr,
        meta={"source": "frames", "path": str(folder), "frame": number, "label_set": table.set_name if table else None,
              "crop_offset": [x0, y0], "depth": depth if depth_path else None,
              "class_ids": [int(c) for c in class_ids], "min_area": area,
              **({"scene_type": side["scene_type"]} if "scene_type" in side else {})},
    )
    return warn_without_depth(attach_geometry(scene), str(folder))


def components_per_class(labels: np.ndarray, min_area: int = DEFAULT_MIN_AREA
                         ) -> tuple[np.ndarray, list[int], list[tuple[int, int, int, int]], list[int]]:
    """Instance map (H×W int32), class ids, bboxes and areas of the connected components of
    every class id > 0.

    Objects are ordered by class id, then by OpenCV's component order (raster scan); components
    below ``min_area`` pixels are left at 0. Each class is labelled only inside its bounding box.
    """
    h, w = labels.shape
    instance_map = np.zeros((h, w), dtype=np.int32)
    ids = labels.astype(np.int32, copy=False)
    n_cls = int(ids.max()) + 1 if ids.size else 1
    rows = np.bincount((ids * h + np.arange(h)[:, None]).ravel(), minlength=n_cls * h).reshape(n_cls, h)
    cols = np.bincount((ids * w + np.arange(w)[None, :]).ravel(), minlength=n_cls * w).reshape(n_cls, w)
    class_ids: list[int] = []
    bboxes: list[tuple[int, int, int, int]] = []
    areas: list[int] = []
    for c in np.nonzero(rows.sum(axis=1))[0]:
        if c == 0:
            continue
        r = np.nonzero(rows[c])[0]
        q = np.nonzero(cols[c])[0]
        y0, y1, x0, x1 = r[0], r[-1] + 1, q[0], q[-1] + 1
        mask = (ids[y0:y1, x0:x1] == c).view(np.uint8)
        n, cc, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8, ltype=cv2.CV_32S)
        keep = np.nonzero(stats[1:, cv2.CC_STAT_AREA] >= min_area)[0] + 1
        if keep.size == 0:
            continue
        remap = np.zeros(n, dtype=np.int32)   # background and specks → 0
        remap[keep] = np.arange(len(class_ids) + 1, len(class_ids) + 1 + keep.size, dtype=np.int32)
        instance_map[y0:y1, x0:x1] += np.take(remap, cc)   # classes are disjoint: this fills class c only
        for k in keep:
            sx, sy, sw, sh = stats[k, :4]
            bboxes.append((int(x0 + sx), int(y0 + sy), int(x0 + sx + sw), int(y0 + sy + sh)))
            areas.append(int(stats[k, cv2.CC_STAT_AREA]))
            class_ids.append(int(c))
    return instance_map, class_ids, bboxes, areas
