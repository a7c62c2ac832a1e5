"""A detection's mask from the depth inside its box: the pixels nearer than what lies behind it.

A box also holds what is behind and around the object (the wall behind a chair, the floor under
it). Inside the box, the valid depths split in two by Otsu's threshold: the nearer cluster is the
object, kept where it connects to the box's central half. When the two clusters lie less than
``SEPARATION_M`` apart (the box is all object, or all background) or too little depth is valid,
the mask is the box itself. ``bench.perception_quality`` measures it against NYU's label masks.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

SEPARATION_M = 0.15  # the object's depth and its background's must differ by this much
MIN_VALID = 0.05     # below this share of valid depth in the box, the mask is the box
SAMPLE = 4096        # depths the split is found on (a regular subsample of a larger box)


def pixel_box(box, width: int, height: int) -> tuple[int, int, int, int]:
    """A float box → whole pixels (x1, y1 exclusive) inside the image."""
    x0, y0, x1, y1 = box
    x0, y0 = max(0, min(width, math.floor(x0))), max(0, min(height, math.floor(y0)))
    x1, y1 = max(x0, min(width, math.ceil(x1))), max(y0, min(height, math.ceil(y1)))
    return x0, y0, x1, y1


def depth_mask(depth_m: np.ndarray | None, box: tuple[int, int, int, int]) -> tuple[np.ndarray, bool]:
    """The object's pixels inside ``box`` (a bool array of the box's size) and whether depth shaped it."""
    x0, y0, x1, y1 = box
    h, w = y1 - y0, x1 - x0
    whole = np.ones((h, w), dtype=bool)
    if depth_m is None or h == 0 or w == 0:
        return whole, False
    d = depth_m[y0:y1, x0:x1]
    valid = np.isfinite(d) & (d > 0)
    values = d[valid]
    if values.size < max(16, MIN_VALID * h * w):
        return whole, False
    sample = values[::max(1, values.size // SAMPLE)]
    lo, hi = np.percentile(sample, (2, 98))
    if hi - lo < SEPARATION_M:
        return whole, False
    scale = 255.0 / (hi - lo)
    cut, _ = cv2.threshold(np.clip((sample - lo) * scale, 0, 255).astype(np.uint8).reshape(-1, 1), 0, 255,
                           cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    split = lo + (cut + 0.5) / scale                     # the threshold back in metres
    front, back = sample[sample < split], sample[sample >= split]
    if not front.size or not back.size or np.median(back) - np.median(front) < SEPARATION_M:
        return whole, False
    near = valid & (d < split)
    centre = np.zeros_like(valid)
    centre[h // 4:max(h - h // 4, h // 4 + 1), w // 4:max(w - w // 4, w // 4 + 1)] = True
    n, labels = cv2.connectedComponents(near.view(np.uint8), connectivity=8)
    touching = np.unique(labels[near & centre])
    touching = touching[touching > 0]
    return (np.isin(labels, touching) if touching.size else near), True
