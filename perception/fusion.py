"""Detections into a scene: each becomes an object with its depth mask, fused with any dataset labels.

Detections are taken best first. A detection whose class maps to no prior object is ``unmapped``
(listed, never silently dropped). Otherwise its depth mask (perception.masks) meets the labelled
objects already in the scene:

- over an object of the same prior label it is a duplicate: ``merged`` into that object, which
  keeps its (dataset) pixels — likewise over an earlier detection of the same label;
- it takes the pixels of *coarse* label regions inside its box (``cabinet``, ``counter``, …, or a
  label the prior vocabulary lacks, such as NYU-40 ``otherprop``: the labels say where the thing
  is, the detector says what it is) and the unlabelled pixels of its depth mask: an oven over
  "cabinet" becomes its own object;
- it leaves the pixels of other specific objects (a chair's mask does not eat the table or the
  floor); if under ``min_area`` pixels remain it is ``covered``.

A frame without labels (a robot's RGB-D frame) has only unlabelled pixels: every mapped detection
becomes an object. Object ids: the label objects keep theirs, detections continue after them.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from estimator.geometry import attach_geometry, object_stats
from estimator.scene import MAX_OBJECTS, Scene, SceneObject

from .classes import ClassMap
from .masks import depth_mask, pixel_box
from .runtime import Detection

COARSE = frozenset({"cabinet", "counter", "shelves", "furniture", "object", "otherprop", "otherfurniture",
                    "otherstructure"})
DUPLICATE = 0.5       # share of the detection's (or the object's) pixels that makes it the same object
MIN_AREA = 64


def fuse(scene: Scene, detections: list[Detection], class_map: ClassMap, *, min_area: int = MIN_AREA) -> Scene:
    """A new Scene: ``scene``'s objects (coarse ones shrunk) plus the detections; ``meta["detections"]``
    records each detection's fate (``object``, ``merged``, ``unmapped``, ``covered``)."""
    h, w = scene.height, scene.width
    inst = (scene.instance_map.copy() if scene.instance_map is not None else np.zeros((h, w), dtype=np.int32))
    objects = [replace(o) for o in scene.objects]
    coarse = np.array([True] + [_is_coarse(o.label, class_map) for o in objects], dtype=bool)  # 0: unlabelled
    records: list[dict] = []
    next_id = 1 + max((o.id for o in objects if isinstance(o.id, int)), default=0)
    for det in detections:
        label = class_map.object(det.detector_class)
        record = {"detector_class": det.detector_class, "label": label, "score": round(det.score, 6),
                  "bbox": [round(v, 2) for v in det.box]}
        records.append(record)
        if label is None:
            record["fate"] = "unmapped"
            continue
        x0, y0, x1, y1 = pixel_box(det.box, w, h)
        mask, shaped = depth_mask(scene.depth_m, (x0, y0, x1, y1))
        window = inst[y0:y1, x0:x1]
        under = window[mask]
        counts = np.bincount(under, minlength=len(objects) + 1)
        same = _duplicate_of(counts, objects, label, int(mask.sum()))
        if same is not None:
            record.update(fate="merged", object_id=objects[same].id)
            continue
        take = (mask & (window == 0)) | (coarse[window] & (window > 0))   # unlabelled at its depth, coarse in its box
        if int(take.sum()) < min_area or len(objects) >= MAX_OBJECTS:
            record["fate"] = "covered"
            continue
        objects.append(SceneObject(id=next_id, label=label, score=float(det.score)))
        coarse = np.append(coarse, False)
        window[take] = len(objects)
        record.update(fate="object", object_id=next_id, depth_mask=shaped)
        next_id += 1
    fused = _renumber(scene, inst, objects, min_area)
    fused.meta = {**scene.meta, "detections": records}
    return attach_geometry(fused)


def _is_coarse(label: str, class_map: ClassMap) -> bool:
    return label in COARSE or label not in class_map.vocabulary


def _duplicate_of(counts: np.ndarray, objects: list[SceneObject], label: str, area: int) -> int | None:
    """The index of an object with ``label`` that holds most of the mask (or whose pixels the mask holds)."""
    best = None
    for idx in np.nonzero(counts[1:])[0]:
        o = objects[idx]
        if o.label != label:
            continue
        size = max(o.pixels, 1)
        if counts[idx + 1] >= DUPLICATE * area or counts[idx + 1] >= DUPLICATE * size:
            if best is None or counts[idx + 1] > counts[best + 1]:
                best = int(idx)
    return best


def _renumber(scene: Scene, inst: np.ndarray, objects: list[SceneObject], min_area: int) -> Scene:
    """Objects that kept at least ``min_area`` pixels (a label object shrunk by detections may not), in order."""
    pixels, boxes = object_stats(inst, len(objects))
    keep = [i for i, o in enumerate(objects) if pixels[i] >= min_area or (pixels[i] > 0 and o.pixels < min_area)]
    remap = np.zeros(len(objects) + 1, dtype=np.int32)
    remap[np.array(keep, dtype=np.int64) + 1] = np.arange(1, len(keep) + 1, dtype=np.int32)
    kept = []
    for i in keep:
        o = objects[i]
        same = int(pixels[i]) == o.pixels                 # untouched: its centroid stands
        kept.append(replace(o, pixels=int(pixels[i]), bbox=tuple(int(b) for b in boxes[i]),
                            centroid_m=o.centroid_m if same else None))
    return Scene(scene_id=scene.scene_id, width=scene.width, height=scene.height, objects=kept,
                 instance_map=np.take(remap, inst), rgb=scene.rgb, depth_m=scene.depth_m,
                 intrinsics=scene.intrinsics, meta=dict(scene.meta))
