"""A detection's mask from the depth inside its box: the pixels at the object's own depth.

A box also holds what lies behind and around the object (the wall behind a chair, the floor under
it). The object's depth is the median valid depth of the box's central half; its mask is the valid
pixels within a band around that depth (``max(BAND_M, BAND_REL × depth)``) that are connected to
the central half. Without enough valid depth the mask is the box itself.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

BAND_M = 0.15        # metres either side of the object's depth …
BAND_REL = 0.10      # … or this share of it, whichever is larger
MIN_VALID = 0.05     # below this share of valid depth in the box, the mask is the box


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
    if valid.sum() < max(16, MIN_VALID * h * w):
        return whole, False
    cy0, cy1, cx0, cx1 = h // 4, h - h // 4, w // 4, w - w // 4
    centre = np.zeros_like(valid)
    centre[cy0:max(cy1, cy0 + 1), cx0:max(cx1, cx0 + 1)] = True
    core = d[valid & centre]
    depth = float(np.median(core if core.size else d[valid]))
    band = max(BAND_M, BAND_REL * depth)
    near = valid & (np.abs(d - depth) <= band)
    n, labels = cv2.connectedComponents(near.view(np.uint8), connectivity=8)
    if n > 1:
        touching = np.unique(labels[near & centre])
        touching = touching[touching > 0]
        if touching.size:
            near = np.isin(labels, touching)
    return (near if near.any() else whole), bool(near.any())
