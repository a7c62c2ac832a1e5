"""The scenes of an annotation set: what the page shows, looked up by position, never by a path.

Loaded once at start from a scene source (``estimator.sources.load_scenes``) or from a score
run's ``run.json`` source; the RGB is kept JPEG-encoded in memory. A scene without RGB (a
detector JSON without ``rgb_png``) is shown as its objects' labelled boxes on grey.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import cv2
import numpy as np

from estimator.heatmaps import jet
from estimator.run_folders import run_source
from estimator.runs import heatmap_name
from estimator.sources import load_scenes
from warehouse.errors import UserError

DEFAULT_TYPES = ("cut", "fire", "fall")
JPEG_QUALITY = 92


@dataclass
class SceneImage:
    """One scene as the page sees it."""

    scene_id: str
    width: int
    height: int
    jpeg: bytes
    has_rgb: bool


@dataclass
class SceneSet:
    """The scenes in order, the accident types, and (for a run) where the model's maps are."""

    scenes: list[SceneImage]
    types: tuple[str, ...] = DEFAULT_TYPES
    source: str | None = None
    frames: object = None
    run_dir: Path | None = None
    _index: dict[str, int] = field(default_factory=dict, repr=False)

    def __post_init__(self):
        self._index = {s.scene_id: i for i, s in enumerate(self.scenes)}
        if len(self._index) != len(self.scenes):
            raise UserError("The source holds the same scene id twice; an annotation set needs unique ids.")

    def __len__(self) -> int:
        return len(self.scenes)

    def position(self, scene_id: str) -> int | None:
        """Where ``scene_id`` is in the set, None if it is not in it."""
        return self._index.get(scene_id) if isinstance(scene_id, str) else None

    def model_overlay(self, position: int, kind: str) -> bytes | None:
        """The run's final map of type ``kind`` for the scene at ``position`` as an RGBA PNG (jet, alpha = risk)."""
        if self.run_dir is None or kind not in self.types:
            return None
        return _overlay(self.run_dir, self.scenes[position].scene_id, kind)


@lru_cache(maxsize=256)
def _overlay(run_dir: Path, scene_id: str, kind: str) -> bytes | None:
    path = run_dir / "heatmaps" / heatmap_name(scene_id)
    if not path.is_file():
        return None
    with np.load(path) as maps:
        if kind not in maps.files:
            return None
        value = np.clip(np.nan_to_num(maps[kind].astype(np.float32)), 0.0, 1.0)
    bgr = cv2.cvtColor(jet(value), cv2.COLOR_RGB2BGR)        # the reports' colour map
    alpha = np.rint(value * 200).astype(np.uint8)
    ok, png = cv2.imencode(".png", np.dstack([bgr, alpha]))
    return png.tobytes() if ok else None


def _encode(scene) -> SceneImage:
    if scene.rgb is not None:
        bgr = cv2.cvtColor(np.ascontiguousarray(scene.rgb), cv2.COLOR_RGB2BGR)
        has_rgb = True
    else:  # no picture in the source: the detected objects' boxes, so that people still see the layout
        bgr = np.full((scene.height, scene.width, 3), 128, np.uint8)
        for o in scene.objects:
            if o.bbox is not None:
                x0, y0, x1, y1 = (int(v) for v in o.bbox)
                cv2.rectangle(bgr, (x0, y0), (x1 - 1, y1 - 1), (255, 255, 255), 1)
                cv2.putText(bgr, o.label, (x0 + 3, y0 + 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1)
        has_rgb = False
    ok, jpeg = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise UserError(f"Scene {scene.scene_id}'s picture could not be encoded.")
    return SceneImage(str(scene.scene_id), int(bgr.shape[1]), int(bgr.shape[0]), jpeg.tobytes(), has_rgb)


def scenes_from_source(source, frames=None, *, types=DEFAULT_TYPES, progress=None, **options) -> SceneSet:
    """Every scene of a source (NYU ``.mat``, frame folders, scene JSON; DESIGN §6), in order."""
    images = []
    for scene in load_scenes(source, frames=frames, **options):
        images.append(_encode(scene))
        if progress:
            progress(1)
    if not images:
        raise UserError(f"Scene source {source} holds no scenes to annotate.")
    named = str(source) if isinstance(source, (str, Path)) else None      # scenes in memory have no path
    return SceneSet(images, tuple(types), source=named, frames=frames)


def scenes_from_run(run_dir: str | Path, *, progress=None) -> SceneSet:
    """The scenes of a score run, reloaded from its ``run.json`` source, in the run's order and types."""
    run_dir = Path(run_dir)
    meta = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))
    source, frames = run_source(meta)
    if not source or not Path(source).exists():
        raise UserError(f"Run {run_dir.name}'s scene source {source!r} is not available, and annotating needs its pictures.")
    types = tuple(meta.get("types") or (meta.get("params") or {}).get("types") or DEFAULT_TYPES)
    loaded = scenes_from_source(source, frames, types=types, progress=progress)
    wanted = [str(s) for s in meta.get("scene_ids") or []]
    if wanted:
        by_id = {s.scene_id: s for s in loaded.scenes}
        missing = [s for s in wanted if s not in by_id]
        if missing:
            raise UserError(f"Run {run_dir.name}'s source no longer holds scene {missing[0]!r}.")
        loaded = SceneSet([by_id[s] for s in wanted], types, source=loaded.source, frames=frames)
    loaded.run_dir = run_dir.resolve()
    return loaded
