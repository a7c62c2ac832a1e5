"""RGB-D frames in, scenes out: load → detect → fuse (in memory), and scene JSON on disk (DESIGN §6).

``detect_scenes`` is the on-board path (no disk). ``write_scene_json`` writes what ``homerisk
detect`` and ``score --detector`` hand to the estimator: one scene JSON whose objects carry label,
score, bbox, a mask PNG and the centroid, with the RGB and depth beside it and every detection's
fate under ``detections``. The masks are disjoint (taken from the fused instance map) and the
centroids written out, so scoring the file gives exactly what scoring the fused scenes in memory
gives.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Iterable, Iterator

import cv2
import numpy as np

from estimator.geometry import NYU_RGB
from estimator.scene import Scene
from estimator.sources import load_scenes, source_kind
from warehouse.atomic import replace_folder
from warehouse.errors import UserError

from .classes import ClassMap
from .fusion import MIN_AREA, fuse
from .runtime import Detector

KIND = "homerisk-detections/1"
DEPTH_SCALES = (1e-3, 1e-4)          # metres per unit, coarsest first: the first that keeps every value


def load_frames(source, frames=None, **options) -> Iterator[Scene]:
    """``estimator.sources.load_scenes`` with label PNGs optional in frame folders (a robot's RGB-D frame)."""
    if source_kind(source) == "frames":
        options.setdefault("labels", "optional")
    return load_scenes(source, frames, **options)


def robot_frame(rgb: np.ndarray, depth_m: np.ndarray | None, intrinsics=None, scene_id: str = "frame") -> Scene:
    """One RGB-D frame as a Scene with no objects yet (on board: the detector brings them)."""
    rgb = np.asarray(rgb)
    h, w = rgb.shape[:2]
    if depth_m is not None and np.shape(depth_m) != (h, w):
        raise UserError(f"Frame {scene_id}: depth is {np.shape(depth_m)} but the RGB is {(h, w)}; the sizes must match.")
    depth = None if depth_m is None else np.asarray(depth_m, dtype=np.float32)
    return Scene(scene_id=scene_id, width=w, height=h, objects=[], instance_map=np.zeros((h, w), np.int32),
                 rgb=rgb, depth_m=depth, intrinsics=intrinsics or NYU_RGB, meta={"source": "arrays"})


def detect_scenes(scenes: Iterable[Scene], detector: Detector, class_map: ClassMap, *,
                  min_area: int = MIN_AREA, ahead: bool = True) -> Iterator[Scene]:
    """Each scene with the detector's objects fused in (perception.fusion).

    ``ahead``: the next frame is detected on a second thread while the caller works on this one
    (ONNX Runtime releases the GIL), so detection and fusion + scoring run on two cores at once."""
    def detect(scene: Scene):
        return detector.detect(scene.rgb, where=f"Scene {scene.scene_id}")

    if not ahead:
        for scene in scenes:
            yield fuse(scene, detect(scene), class_map, min_area=min_area)
        return

    frames = iter(scenes)
    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="homerisk-detect") as pool:
        scene = next(frames, None)
        pending = pool.submit(detect, scene) if scene is not None else None
        while scene is not None:
            following = next(frames, None)
            found = pending.result()
            pending = pool.submit(detect, following) if following is not None else None
            yield fuse(scene, found, class_map, min_area=min_area)
            scene = following


def summary(scenes: list[dict]) -> dict:
    """Counts over written scene dicts: scenes, objects, detections by fate, unmapped classes."""
    fates = Counter(d["fate"] for s in scenes for d in s["detections"])
    unmapped = Counter(d["detector_class"] for s in scenes for d in s["detections"] if d["fate"] == "unmapped")
    return {"scenes": len(scenes), "objects": sum(len(s["objects"]) for s in scenes),
            "detections": sum(len(s["detections"]) for s in scenes), "fates": dict(sorted(fates.items())),
            "unmapped": dict(unmapped.most_common())}


def write_scene_json(scenes: Iterable[Scene], out: str | Path, *, detector: dict, class_map: ClassMap,
                     source: str | None = None, frames=None) -> dict:
    """Write the scenes as scene JSON at ``out`` (images and masks in ``<stem>_files/`` beside it).

    Staged and renamed into place: a reader sees the old file or the new one. Returns
    :func:`summary` plus ``path`` and ``model``."""
    out = Path(out).resolve()
    if out.suffix.lower() != ".json":
        raise UserError(f"--out {out} must name a .json file.")
    if out.is_dir():
        raise UserError(f"--out {out} is a folder; name the .json file to write.")
    out.parent.mkdir(parents=True, exist_ok=True)
    assets_name = f"{out.stem}_files"
    staging = Path(tempfile.mkdtemp(prefix=f".{out.stem}.", dir=out.parent))
    try:
        written = []
        for scene in scenes:
            written.append(_scene_dict(scene, staging / assets_name, assets_name))
        if not written:
            raise UserError(f"No scene was found in {source}" + (f" for --frames {frames}" if frames else "") + ".")
        doc = {"kind": KIND, "source": source, "frames": frames, "detector": detector,
               "class_map": {"path": class_map.path, "sha256": class_map.sha256}, "scenes": written}
        (staging / out.name).write_text(json.dumps(doc, indent=1, allow_nan=False), encoding="utf-8")

        replace_folder(staging / assets_name, out.parent / assets_name)
        os.replace(staging / out.name, out)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return {**summary(written), "path": str(out), "model": detector}


def _scene_dict(scene: Scene, assets: Path, assets_name: str) -> dict:
    from estimator.runs import heatmap_name  # lazy: 'detect' loads no pandas, pyarrow (~0.5 s) for one name

    folder = heatmap_name(scene.scene_id).removesuffix(".npz")
    where = assets / folder
    where.mkdir(parents=True, exist_ok=True)
    rel = f"{assets_name}/{folder}"
    spec: dict = {"scene_id": scene.scene_id, "width": scene.width, "height": scene.height}
    if scene.intrinsics is not None:
        i = scene.intrinsics
        spec["intrinsics"] = {"fx": i.fx, "fy": i.fy, "cx": i.cx, "cy": i.cy}
    if scene.rgb is not None:
        _write_png(where / "rgb.png", cv2.cvtColor(scene.rgb, cv2.COLOR_RGB2BGR))
        spec["rgb_png"] = f"{rel}/rgb.png"
    if scene.depth_m is not None:
        units, scale = _depth_units(scene.depth_m)
        _write_png(where / "depth.png", units)
        spec.update(depth_png=f"{rel}/depth.png", depth_scale_m=scale)
    detections = scene.meta.get("detections", [])
    detected = {d["object_id"]: d for d in detections if d.get("fate") == "object"}
    objects = []
    inst = scene.instance_map
    for k, o in enumerate(scene.objects, start=1):
        row = {"id": o.id, "label": o.label, "score": o.score, "bbox": list(o.bbox) if o.bbox else None,
               "centroid_m": list(o.centroid_m) if o.centroid_m is not None else None,
               "origin": "detector" if o.id in detected else "labels"}
        if o.id in detected:
            row["detector_class"] = detected[o.id]["detector_class"]
        if inst is not None and o.pixels:
            name = f"mask_{k:04d}.png"
            _write_png(where / name, (inst == k).astype(np.uint8) * 255)
            row["mask_png"] = f"{rel}/{name}"
        objects.append(row)
    spec["objects"] = objects
    spec["detections"] = detections
    return spec


def _depth_units(depth_m: np.ndarray) -> tuple[np.ndarray, float]:
    """Depth as uint16 PNG units: the coarsest scale that gives every value back exactly, else 0.1 mm."""
    d = np.nan_to_num(np.asarray(depth_m, dtype=np.float32), nan=0.0, posinf=0.0, neginf=0.0)
    d = np.where(d > 0, d, 0)
    for scale in DEPTH_SCALES:
        units = np.rint(d.astype(np.float64) / scale)
        if units.max(initial=0) <= 65535 and np.array_equal(units.astype(np.float32) * np.float32(scale), d):
            return units.astype(np.uint16), scale
    scale = DEPTH_SCALES[-1] if d.max(initial=0) / DEPTH_SCALES[-1] <= 65535 else DEPTH_SCALES[0]
    return np.clip(np.rint(d / scale), 0, 65535).astype(np.uint16), scale


def _write_png(path: Path, image: np.ndarray) -> None:
    if not cv2.imwrite(str(path), image):
        raise OSError(f"could not write {path}")
