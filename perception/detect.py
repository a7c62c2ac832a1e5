"""``homerisk detect`` and ``score --detector`` as one plain call: a scene source in, scene JSON out."""
from __future__ import annotations

import uuid
from datetime import datetime, timezone
from pathlib import Path

from .classes import load_class_map, read_classes_file
from .models import resolve_model
from .runtime import Detector, parse_input_size
from .scenes import detect_scenes, load_frames, write_scene_json


def make_detector(model: str, models_dir: Path, *, classes: str | None = None, threshold: float | None = None,
                  input_size: str | tuple[int, int] | None = None, threads: int | None = None) -> Detector:
    """A :class:`Detector` for ``model`` (``default``, a shipped name or an ONNX path); checked before any frame is read."""
    size = parse_input_size(input_size) if isinstance(input_size, str) or input_size is None else tuple(input_size)
    names = read_classes_file(classes) if classes else None
    return Detector(resolve_model(model, models_dir, input_size=size), classes=names, threshold=threshold,
                    input_size=size, threads=threads)


def new_detection_id() -> str:
    return datetime.now(timezone.utc).strftime("d%Y%m%dT%H%M%S") + "-" + uuid.uuid4().hex[:6]


def detect_source(source, detector: Detector, out: Path, *, frames=None, class_map: str | None = None,
                  source_options: dict | None = None, progress=None) -> dict:
    """Detect in every scene of ``source`` and write scene JSON at ``out``; the summary (scenes,
    objects, detections, fates, unmapped, path, model, class_map)."""
    table = load_class_map(class_map)
    scenes = load_frames(source, frames, **{k: v for k, v in (source_options or {}).items() if v is not None})

    def counted():
        for scene in detect_scenes(scenes, detector, table):
            if progress:
                progress()
            yield scene

    lineage = {**detector.lineage(), "class_map_sha256": table.sha256}
    out_summary = write_scene_json(counted(), out, detector=lineage, class_map=table, source=str(source), frames=frames)
    return {**out_summary, "class_map": {"path": table.path, "sha256": table.sha256}}
