"""Costmap files in ROS 2 ``map_server``'s formats (nav2 costmap filter masks), per scene and type.

``<out>/<scene>/``:

- ``<scene>_<type>_speed.png`` + ``.yaml`` — Speed Filter mask: 8-bit grey + alpha, ``mode: scale``,
  ``negate: 0``, ``occupied_thresh: 1.0``, ``free_thresh: 0.0``; map_server turns a pixel into
  ``rint((1 − grey/255)·100)`` and a transparent one into −1 (unknown), so the OccupancyGrid value is
  ``rint(100·risk)`` (the grey is chosen from that percentage, exactly as ``map_saver`` writes it);
- ``<scene>_<type>_keepout.pgm`` + ``.yaml`` — Keepout Filter mask, ``mode: trinary``: 0 (black,
  occupied) where risk ≥ the keep-out threshold, 254 (free) where seen, 205 where unknown, with
  ``occupied_thresh: 0.65``, ``free_thresh: 0.196`` (205 decodes to unknown, 254 to free);
- ``costmap.npz`` — float grids, point counts, the cell→camera and map→camera transforms, the plane;
- ``costmap.json`` — the summary (plane source and residual, coverage, files with sha256);
- ``preview.png`` — the top-down picture.

Each scene folder is written into a staging folder and renamed into place; ``export.json`` lists
every file with its sha256.
"""
from __future__ import annotations

import hashlib
import json
import shutil
import uuid
from pathlib import Path

import cv2
import numpy as np
import yaml
from PIL import Image

from estimator.runs import heatmap_name
from navigation.grid import Costmap
from navigation.preview import preview

FREE, UNKNOWN, OCCUPIED = 254, 205, 0
SPEED_THRESHOLDS = {"occupied_thresh": 1.0, "free_thresh": 0.0}
KEEPOUT_THRESHOLDS = {"occupied_thresh": 0.65, "free_thresh": 0.196}
# costmap_filter_info_server for the speed mask: speed limit (% of maximum) = base + multiplier × value,
# value = 100 × risk; 0 (free) means no limit. Risk 1 → 20 % of the maximum speed.
SPEED_FILTER_INFO = {"type": 1, "base": 100.0, "multiplier": -0.8}
KEEPOUT_FILTER_INFO = {"type": 0, "base": 0.0, "multiplier": 1.0}


def folder_name(scene_id: str) -> str:
    """A scene's folder (and file prefix): the id, percent-encoded where it is not a plain name."""
    return heatmap_name(scene_id)[:-len(".npz")]


def occupancy(costmap: Costmap, kind: str) -> np.ndarray:
    """The OccupancyGrid values the speed mask decodes to (image order): ``rint(100·risk)``, −1 unknown."""
    grid = costmap.risk[kind]
    out = np.rint(np.clip(np.nan_to_num(grid, nan=0.0), 0.0, 1.0) * 100.0).astype(np.int8)
    out[~costmap.seen] = -1
    return out


def speed_image(costmap: Costmap, kind: str) -> np.ndarray:
    """rows × cols × 2 uint8 (grey, alpha): grey = rint(255·(100 − value)/100), transparent where unknown."""
    value = occupancy(costmap, kind).astype(np.float64)
    grey = np.rint(255.0 * (100.0 - np.maximum(value, 0.0)) / 100.0).astype(np.uint8)
    grey[value < 0] = 128
    alpha = np.where(value < 0, 0, 255).astype(np.uint8)
    return np.dstack([grey, alpha])


def keepout_image(costmap: Costmap, kind: str) -> np.ndarray:
    """rows × cols uint8 trinary: 0 keep out (risk ≥ threshold), 254 free, 205 unknown."""
    grid = costmap.risk[kind]
    out = np.full(grid.shape, UNKNOWN, np.uint8)
    seen = costmap.seen
    out[seen] = FREE
    out[seen & (np.nan_to_num(grid, nan=-1.0) >= costmap.keepout_level(kind))] = OCCUPIED
    return out


def map_yaml(image: str, costmap: Costmap, mode: str) -> dict:
    """map_server's YAML: ``image``, ``resolution``, ``origin`` [x, y, yaw] of the lower-left cell's
    corner, ``negate``, ``occupied_thresh``, ``free_thresh``, ``mode``."""
    thresholds = SPEED_THRESHOLDS if mode == "scale" else KEEPOUT_THRESHOLDS
    return {"image": image, "mode": mode, "resolution": float(costmap.resolution),
            "origin": [float(costmap.origin[0]), float(costmap.origin[1]), 0.0], "negate": 0, **thresholds}


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _png(path: Path, rgb: np.ndarray) -> None:
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")


def write_scene(costmap: Costmap, folder: Path) -> list[dict]:
    """Every file of one scene into ``folder`` (which must exist); one dict per file."""
    prefix = folder_name(costmap.scene_id)
    files = []

    def record(path: Path, kind: str, accident_type: str | None = None) -> None:
        files.append({"path": path.name, "kind": kind, "type": accident_type})

    for kind in costmap.types:
        speed = folder / f"{prefix}_{kind}_speed.png"
        Image.fromarray(speed_image(costmap, kind), mode="LA").save(speed)
        record(speed, "speed_mask", kind)
        keepout = folder / f"{prefix}_{kind}_keepout.pgm"
        if not cv2.imwrite(str(keepout), keepout_image(costmap, kind)):
            raise OSError(f"could not write {keepout}")
        record(keepout, "keepout_mask", kind)
        for image, mode, name in ((speed, "scale", "speed_yaml"), (keepout, "trinary", "keepout_yaml")):
            path = image.with_suffix(".yaml")
            path.write_text(yaml.safe_dump(map_yaml(image.name, costmap, mode), sort_keys=False, default_flow_style=None), encoding="utf-8")
            record(path, name, kind)
    npz = folder / "costmap.npz"
    np.savez_compressed(
        npz, **{f"risk_{k}": g for k, g in costmap.risk.items()}, points=costmap.points,
        types=np.array(costmap.types), resolution=np.float64(costmap.resolution),
        origin=np.array(costmap.origin, np.float64), map_to_camera=costmap.map_to_camera,
        cell_to_camera=costmap.cell_to_camera, plane_normal=np.array(costmap.plane.normal),
        plane_offset=np.float64(costmap.plane.offset), plane_source=np.array(costmap.plane.source),
        plane_residual_m=np.float64(np.nan if costmap.plane.residual_m is None else costmap.plane.residual_m),
        keepout_threshold=np.array([costmap.keepout_level(t) for t in costmap.types], np.float64)
        if isinstance(costmap.keepout_threshold, dict) else np.float64(costmap.keepout_threshold))
    record(npz, "grids")
    picture = folder / "preview.png"
    _png(picture, preview(costmap))
    record(picture, "preview")
    for item in files:
        path = folder / item["path"]
        item.update(sha256=_sha256(path), bytes=path.stat().st_size)
    summary = {**costmap.summary(), "files": files,
               "filter_info": {"speed": SPEED_FILTER_INFO, "keepout": KEEPOUT_FILTER_INFO}}
    (folder / "costmap.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return files


def write_costmaps(costmaps: list[Costmap], out_dir, *, meta: dict | None = None) -> dict:
    """Write each scene's folder under ``out_dir`` (staged, then renamed into place, replacing an
    earlier export of that scene) and ``export.json``; returns that manifest."""
    out_dir = Path(out_dir)
    created = not out_dir.exists()
    out_dir.mkdir(parents=True, exist_ok=True)
    token = uuid.uuid4().hex[:8]
    staged = []
    try:
        for cm in costmaps:
            folder = out_dir / f".{folder_name(cm.scene_id)}.partial-{token}"
            folder.mkdir()
            staged.append((cm, folder, write_scene(cm, folder)))
    except BaseException:
        for _, folder, _ in staged:
            shutil.rmtree(folder, ignore_errors=True)
        for leftover in out_dir.glob(f".*.partial-{token}"):
            shutil.rmtree(leftover, ignore_errors=True)
        if created and not any(out_dir.iterdir()):
            out_dir.rmdir()
        raise
    scenes = []
    for cm, folder, files in staged:
        final = out_dir / folder_name(cm.scene_id)
        old = out_dir / f".{final.name}.old-{token}"
        if final.exists():
            final.rename(old)
        folder.rename(final)
        shutil.rmtree(old, ignore_errors=True)
        scenes.append({**cm.summary(), "folder": str(final),
                       "files": [{**f, "path": str(final / f["path"])} for f in files]})
    manifest = {**(meta or {}), "out": str(out_dir), "scenes": scenes,
                "files": [f for s in scenes for f in s["files"]]}
    tmp = out_dir / f".export.json.{token}"
    tmp.write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")
    tmp.replace(out_dir / "export.json")
    return manifest
