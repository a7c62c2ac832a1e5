"""A small annotation set for the app's tests: scene JSON with RGB pictures, and a score run of it."""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from evaluation_fakes import write_fake_run

SIZE = (240, 320)           # H, W
BOXES = {"0001": (40, 60, 140, 160), "0002": (180, 30, 260, 120), "0003": (100, 100, 200, 200), "0004": (10, 150, 90, 230)}


def write_scene_json(folder: Path) -> Path:
    """Four 320×240 scenes, one object each, with an RGB PNG (a coloured box on a gradient)."""
    folder.mkdir(parents=True, exist_ok=True)
    h, w = SIZE
    scenes = []
    for k, (sid, (x0, y0, x1, y1)) in enumerate(BOXES.items()):
        rgb = np.zeros((h, w, 3), np.uint8)
        rgb[..., 0] = np.linspace(40, 200, w, dtype=np.uint8)[None, :]
        rgb[..., 1] = np.linspace(60, 160, h, dtype=np.uint8)[:, None]
        rgb[y0:y1, x0:x1] = (200, 60 + 60 * k, 40)
        cv2.imwrite(str(folder / f"{sid}.png"), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
        scenes.append({"scene_id": sid, "width": w, "height": h, "rgb_png": f"{sid}.png",
                       "objects": [{"id": 1, "label": "stove", "bbox": [x0, y0, x1, y1], "centroid_m": [0.1, 0.0, 2.0]}]})
    path = folder / "scenes.json"
    path.write_text(json.dumps({"scenes": scenes}))
    return path


def write_run_of(source: Path, scores: Path, run_id: str = "run-1") -> Path:
    """A score run (documented layout) of the scenes in ``source``, its run.json pointing at it."""
    objects = lambda box: [{"label": "stove", "box": box, "initial": {"cut": 0.1, "fire": 0.6, "fall": 0.1},   # noqa: E731
                            "final": {"cut": 0.1, "fire": 0.8, "fall": 0.1}}]
    run_dir = write_fake_run(scores, {sid: {"shape": SIZE, "objects": objects(box)} for sid, box in BOXES.items()},
                             run_id=run_id)
    meta = json.loads((run_dir / "run.json").read_text())
    meta.update(source=str(source), types=["cut", "fire", "fall"], scene_ids=list(BOXES))
    (run_dir / "run.json").write_text(json.dumps(meta))
    return run_dir
