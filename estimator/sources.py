"""One entry point for scene inputs (DESIGN §6): ``load_scenes(source, frames=None, **options)``.

The loader is picked by what ``source`` is: a ``.mat`` file → NYU labeled file; a ``.json`` file →
scene JSON; a folder → frame folder(s); a Scene or an iterable of Scenes passes through.
"""
from __future__ import annotations

import re
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from warehouse.errors import UserError

from .classes import ClassTable, class_table
from .scene import Scene, SceneObject

_PART = re.compile(r"^\s*(\d+)\s*(?:-\s*(\d+)\s*)?$")
MAX_FRAME = 1_000_000        # the largest frame number (and the most frames) one selection may name


def parse_frames(spec: str | int | Iterable[int] | None) -> list[int] | None:
    """``"1-20,25"`` → sorted unique 1-based frame numbers; None/"" → None (all frames)."""
    if spec is None or (isinstance(spec, str) and not spec.strip()):
        return None
    if isinstance(spec, int):
        spec = [spec]
    if not isinstance(spec, str):
        numbers = sorted({int(n) for n in spec})
        if numbers and numbers[0] < 1:
            raise UserError(f"Frame numbers are 1-based; {numbers[0]} is not a frame.")
        if numbers and numbers[-1] > MAX_FRAME:
            raise UserError(f"Frame number {numbers[-1]} is above {MAX_FRAME:,}, the largest a selection may name.")
        return numbers
    numbers: set[int] = set()
    for part in spec.split(","):
        match = _PART.match(part)
        if not match:
            raise UserError(f"--frames {spec!r}: {part.strip()!r} is not a frame number or range like 1-20.")
        lo = int(match.group(1))
        hi = int(match.group(2) or lo)
        if lo < 1 or hi < lo:
            raise UserError(f"--frames {spec!r}: {part.strip()!r} is not a range of 1-based frame numbers.")
        if hi > MAX_FRAME:
            raise UserError(f"--frames {spec!r}: {hi} is above {MAX_FRAME:,}, the largest frame number a selection may name.")
        numbers.update(range(lo, hi + 1))
    return sorted(numbers)


def source_kind(source) -> str:
    """``nyu_mat``, ``scene_json``, ``frames`` or ``scenes`` (already Scene objects)."""
    if isinstance(source, Scene):
        return "scenes"
    if isinstance(source, (str, Path)):
        path = Path(source)
        if path.is_symlink() and not path.exists():
            raise UserError(f"Scene source {path} is a symbolic link that leads nowhere (broken, or a loop).")
        if path.is_dir():
            return "frames"
        if not path.exists():
            raise UserError(f"Scene source {path} does not exist.")
        suffix = path.suffix.lower()
        if suffix == ".mat":
            return "nyu_mat"
        if suffix == ".json":
            return "scene_json"
        raise UserError(f"Scene source {path} is neither a .mat file, a .json scene file nor a frame folder.")
    if isinstance(source, Iterable):
        return "scenes"
    raise UserError(f"Scene source {source!r} is not a path or scenes.")


def load_scenes(source, frames=None, **options) -> Iterator[Scene]:
    """Scenes of ``source``, lazily. ``frames`` (``"1-20,25"`` or numbers) selects NYU frame numbers
    (for a scene JSON: 1-based positions in the file). Options: ``depth="filled"|"raw"``
    (.mat and folders), ``classes=`` (names for 894-class label PNGs), ``min_area=`` (folders),
    ``labels="optional"`` (folders: RGB + depth without a label PNG, for a detector)."""
    wanted = parse_frames(frames)
    kind = source_kind(source)
    allowed = {"nyu_mat": {"depth"}, "frames": {"depth", "classes", "min_area", "labels"}, "scene_json": set(),
               "scenes": set()}[kind]
    unknown = {k for k, v in options.items() if v is not None} - allowed
    if unknown:
        raise UserError(f"Option(s) {', '.join(sorted(unknown))} do not apply to a {kind.replace('_', ' ')} source.")
    options = {k: v for k, v in options.items() if v is not None}
    if kind == "nyu_mat":
        from .nyu_mat import iter_labeled_mat  # lazy: each reader loads its own stack (h5py, cv2, numba: ~0.3 s)
        return iter_labeled_mat(source, wanted, **options)
    if kind == "scene_json":
        from .scene_json import iter_scene_json
        return iter_scene_json(source, wanted)
    if kind == "frames":
        from .frames import iter_frame_folders
        return iter_frame_folders(source, wanted, **options)
    scenes = [source] if isinstance(source, Scene) else source
    return (s for i, s in enumerate(scenes, start=1) if wanted is None or i in wanted)


def scene_from_arrays(labels, *, names, instances=None, depth_m=None, rgb=None, intrinsics=None,
                      scene_id: str = "frame", min_area: int | None = None, meta: dict | None = None) -> Scene:
    """One frame's arrays → Scene, without touching disk (the on-board path).

    ``labels``: H×W class ids (0 = none); ``names``: ``nyu40``/``nyu13``, a names file, a
    :class:`~estimator.classes.ClassTable` or a sequence (id k = ``names[k-1]``). With ``instances``
    (H×W, NYU style) objects are the unique (label, instance) pairs; without, the connected
    components per class (specks under ``min_area`` px dropped). ``depth_m`` in metres (0/NaN =
    missing); ``intrinsics`` default to NYU RGB.
    """
    from .frames import DEFAULT_MIN_AREA, components_per_class  # lazy: cv2, numba, h5py (~0.3 s) only for arrays
    from .geometry import NYU_RGB, attach_geometry
    from .nyu_mat import objects_from_maps

    labels = np.asarray(labels)
    if labels.ndim != 2 or labels.dtype.kind not in "ui":
        raise UserError(f"Scene {scene_id}: labels must be an H×W integer array, not {labels.dtype} {labels.shape}.")
    h, w = labels.shape
    for name, arr, shape in (("instances", instances, (h, w)), ("depth_m", depth_m, (h, w)), ("rgb", rgb, (h, w, 3))):
        if arr is not None and np.shape(arr) != shape:
            raise UserError(f"Scene {scene_id}: {name} is {np.shape(arr)} but labels are {labels.shape}; the sizes must match.")
    table = names if isinstance(names, ClassTable) else (
        class_table(names) if isinstance(names, str) else ClassTable("names", tuple(names)))
    table.check_ids(labels, f"Scene {scene_id} labels")
    if instances is not None:
        instance_map, class_ids, _ = objects_from_maps(labels, np.asarray(instances))
        objects = [SceneObject(id=k + 1, label=table.name(int(c))) for k, c in enumerate(class_ids)]
    else:
        instance_map, class_ids, bboxes, areas = components_per_class(
            labels, DEFAULT_MIN_AREA if min_area is None else min_area)
        objects = [SceneObject(id=k + 1, label=table.name(int(c)), bbox=b, pixels=a)
                   for k, (c, b, a) in enumerate(zip(class_ids, bboxes, areas))]
    depth = None if depth_m is None else np.asarray(depth_m, dtype=np.float32)
    scene = Scene(scene_id=scene_id, width=w, height=h, objects=objects, instance_map=instance_map,
                  rgb=rgb, depth_m=depth, intrinsics=intrinsics or NYU_RGB,
                  meta={"source": "arrays", "class_ids": [int(c) for c in class_ids], **(meta or {})})
    return attach_geometry(scene)
