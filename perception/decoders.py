"""Decoders for the output layouts of the ONNX detectors users bring.

Each decoder turns a model's raw outputs into candidate boxes (x0, y0, x1, y1 in the model's
input pixels), scores and 0-based class indices, before thresholding and NMS:

- ``yolov5``: one output ``[1, N, 5 + C]`` = cx, cy, w, h, objectness, class probabilities
  (YOLOv5/v7 exports, and the shipped YOLOv3-tiny); score = objectness × class probability.
- ``yolov8``: one output ``[1, 4 + C, N]`` = cx, cy, w, h, class scores (YOLOv8/v11 exports,
  no objectness; the transposed ``[1, N, 4 + C]`` is accepted too).
- ``ssd``: boxes ``[1, N, 4]`` + scores ``[1, N]`` + classes ``[1, N]`` (optionally
  ``num_detections``), as TF Object Detection API and torchvision exports write them; boxes
  normalised or in pixels, ``y0, x0, y1, x1`` when the output is named ``detection_boxes`` (TF),
  else ``x0, y0, x1, y1``; class ids 1-based (0 = background) unless the model's metadata says
  ``class_offset=0``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from warehouse.errors import UserError

LAYOUTS = ("yolov5", "yolov8", "ssd")


@dataclass
class Candidates:
    boxes: np.ndarray      # K×4 float32, x0, y0, x1, y1 in input pixels
    scores: np.ndarray     # K float32
    classes: np.ndarray    # K int64, 0-based class index


def guess_layout(outputs: list[tuple[str, tuple]], n_classes: int | None) -> str:
    """The layout from the outputs' names and shapes (``[(name, shape), …]``); one sentence if none fits."""
    if len(outputs) >= 3 and _ssd_roles([n for n, _ in outputs]) is not None:
        return "ssd"
    if len(outputs) >= 1:
        shape = tuple(outputs[0][1])
        if len(shape) == 3:
            a, b = shape[1], shape[2]
            if n_classes is not None:
                if b == 5 + n_classes:
                    return "yolov5"
                if a == 4 + n_classes or b == 4 + n_classes:
                    return "yolov8"
            elif isinstance(a, int) and isinstance(b, int):
                return "yolov8" if a < b else "yolov5"
    described = ", ".join(f"{n} {list(s)}" for n, s in outputs)
    counted = f" with C = {n_classes} class names" if n_classes is not None else ""
    raise UserError(f"No decoder knows this model's outputs ({described}); homerisk decodes YOLOv5 [1, N, 5+C], "
                    f"YOLOv8/11 [1, 4+C, N] and SSD (boxes, scores, classes) exports{counted} "
                    "(check --classes, or name the layout).")


def _ssd_roles(names: list[str]) -> dict[str, int] | None:
    roles: dict[str, int] = {}
    for i, name in enumerate(names):
        low = name.lower()
        for role, keys in (("num", ("num",)), ("boxes", ("box",)), ("scores", ("score",)), ("classes", ("class", "label"))):
            if role not in roles and any(k in low for k in keys):
                roles[role] = i
                break
    return roles if {"boxes", "scores", "classes"} <= set(roles) else None


def decode(layout: str, outputs: list[np.ndarray], names: list[str], input_size: tuple[int, int],
           *, threshold: float, n_classes: int, class_offset: int = 1) -> Candidates:
    """Raw outputs → the candidates above ``threshold``."""
    if layout == "yolov5":
        return _yolo(outputs[0], objectness=True, threshold=threshold, n_classes=n_classes)
    if layout == "yolov8":
        return _yolo(outputs[0], objectness=False, threshold=threshold, n_classes=n_classes)
    if layout == "ssd":
        return _ssd(outputs, names, input_size, threshold=threshold, class_offset=class_offset)
    raise UserError(f"Unknown detector output layout {layout!r}; use one of {', '.join(LAYOUTS)}.")


def _yolo(raw: np.ndarray, *, objectness: bool, threshold: float, n_classes: int) -> Candidates:
    pred = np.asarray(raw, dtype=np.float32)
    if pred.ndim == 3:
        pred = pred[0]
    if pred.ndim != 2:
        raise UserError(f"A YOLO output must be [1, N, K] or [1, K, N], not {list(np.shape(raw))}.")
    if not objectness and pred.shape[1] != 4 + n_classes and pred.shape[0] == 4 + n_classes:
        pred = pred.T                                   # [4 + C, N] → [N, 4 + C]
    first = 5 if objectness else 4
    if pred.shape[1] <= first:
        raise UserError(f"A YOLO output row has {pred.shape[1]} values; it needs 4 box values"
                        f"{', objectness' if objectness else ''} and class scores.")
    cls = pred[:, first:]
    if objectness:
        keep = pred[:, 4] >= threshold                  # score = obj × p ≤ obj: a cheap first cut
        pred, cls = pred[keep], cls[keep] * pred[keep, 4:5]
    best = cls.argmax(axis=1)
    score = cls[np.arange(len(cls)), best]
    keep = score >= threshold
    xywh = pred[keep, :4]
    boxes = np.concatenate([xywh[:, :2] - xywh[:, 2:] / 2, xywh[:, :2] + xywh[:, 2:] / 2], axis=1)
    return Candidates(boxes.astype(np.float32), score[keep].astype(np.float32), best[keep].astype(np.int64))


def _ssd(outputs: list[np.ndarray], names: list[str], input_size: tuple[int, int], *, threshold: float,
         class_offset: int) -> Candidates:
    roles = _ssd_roles(names)
    if roles is None:
        raise UserError("An SSD-style model must have outputs named like boxes, scores and classes/labels.")
    boxes = np.asarray(outputs[roles["boxes"]], dtype=np.float32).reshape(-1, 4)
    scores = np.asarray(outputs[roles["scores"]], dtype=np.float32).reshape(-1)
    classes = np.asarray(outputs[roles["classes"]]).reshape(-1)
    if not (len(boxes) == len(scores) == len(classes)):
        raise UserError(f"The SSD outputs disagree: {len(boxes)} boxes, {len(scores)} scores, {len(classes)} classes.")
    if "num" in roles:
        n = int(np.asarray(outputs[roles["num"]]).reshape(-1)[0])
        boxes, scores, classes = boxes[:n], scores[:n], classes[:n]
    if "detection_boxes" in names[roles["boxes"]].lower():
        boxes = boxes[:, [1, 0, 3, 2]]                  # TF: y0, x0, y1, x1
    if boxes.size and float(np.abs(boxes).max()) <= 1.5:  # normalised coordinates
        boxes = boxes * np.array([input_size[0], input_size[1]] * 2, dtype=np.float32)
    keep = scores >= threshold
    return Candidates(boxes[keep], scores[keep], np.round(classes[keep]).astype(np.int64) - class_offset)
