"""Regions drawn on a scene: polygon checks, and brush strokes turned into polygons (OpenCV contours)."""
from __future__ import annotations

import math

import cv2
import numpy as np

MAX_POLYGONS = 200
MAX_POINTS = 5000
MAX_STROKES = 200
MAX_RADIUS = 200


class RegionError(ValueError):
    """A region that cannot be stored; the message is one sentence for the client."""


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_polygons(regions, width: int, height: int) -> list[list[list[float]]]:
    """``regions`` as a list of polygons of finite ``[x, y]`` points inside the image, 3 points at least."""
    if regions is None:
        return []
    if not isinstance(regions, list):
        raise RegionError("regions must be a list of polygons.")
    if len(regions) > MAX_POLYGONS:
        raise RegionError(f"A scene takes at most {MAX_POLYGONS} regions.")
    out = []
    for k, polygon in enumerate(regions, start=1):
        if not isinstance(polygon, list) or len(polygon) < 3:
            raise RegionError(f"Region {k} must be a list of at least 3 [x, y] points.")
        if len(polygon) > MAX_POINTS:
            raise RegionError(f"Region {k} has more than {MAX_POINTS} points.")
        points = []
        for point in polygon:
            if not isinstance(point, list) or len(point) != 2 or not all(_number(v) for v in point):
                raise RegionError(f"Region {k} has a point that is not a pair of finite numbers.")
            x, y = float(point[0]), float(point[1])
            if not (0.0 <= x <= width and 0.0 <= y <= height):
                raise RegionError(f"Region {k} has the point [{x:g}, {y:g}] outside the {width}×{height} image.")
            points.append([round(x, 2), round(y, 2)])
        out.append(points)
    return out


def brush_polygons(strokes, radius, width: int, height: int) -> list[list[list[float]]]:
    """Paint the strokes (lists of ``[x, y]``) with a round brush of ``radius`` px onto an H×W mask and
    return the outer contours of what was painted as polygons (``cv2.findContours``, simplified)."""
    if not _number(radius) or not 0.5 <= radius <= MAX_RADIUS:
        raise RegionError(f"The brush radius must be a number between 0.5 and {MAX_RADIUS} pixels.")
    if not isinstance(strokes, list) or not strokes or len(strokes) > MAX_STROKES:
        raise RegionError(f"strokes must be a list of 1 to {MAX_STROKES} strokes.")
    mask = np.zeros((height, width), np.uint8)
    r = max(1, int(round(radius)))
    for k, stroke in enumerate(strokes, start=1):
        if not isinstance(stroke, list) or not stroke or len(stroke) > MAX_POINTS:
            raise RegionError(f"Stroke {k} must be a list of 1 to {MAX_POINTS} [x, y] points.")
        if not all(isinstance(p, list) and len(p) == 2 and all(_number(v) for v in p) for p in stroke):
            raise RegionError(f"Stroke {k} has a point that is not a pair of finite numbers.")
        pts = np.clip(np.rint(np.asarray(stroke, np.float64)), [-r, -r], [width + r, height + r]).astype(np.int32)
        for x, y in pts:
            cv2.circle(mask, (int(x), int(y)), r, 1, -1)
        if len(pts) > 1:
            cv2.polylines(mask, [pts.reshape(-1, 1, 2)], False, 1, thickness=2 * r)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    out = []
    for contour in contours:
        simple = cv2.approxPolyDP(contour, 1.0, True).reshape(-1, 2)
        if len(simple) < 3:
            simple = contour.reshape(-1, 2)
        if len(simple) >= 3:
            out.append([[float(x), float(y)] for x, y in simple])
    return out[:MAX_POLYGONS]
