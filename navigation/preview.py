"""Top-down pictures of a costmap: the report's colours (``estimator.heatmaps.jet``: red = high
risk, blue = none), unknown cells grey, keep-out cells outlined in white, the camera a black
triangle at the point under it looking up the picture (forward); the preview has a scale bar
(``estimator.scale_bar``, shared with the report's top-down panels)."""
from __future__ import annotations

import cv2
import numpy as np

from estimator.heatmaps import jet
from estimator.scale_bar import scale_bar
from navigation.grid import Costmap

UNKNOWN_RGB = (205, 208, 214)
TARGET_PX = 320          # the longer side of a picture, at least (cells are drawn as squares)
TITLE_PX = 22
FONT = cv2.FONT_HERSHEY_SIMPLEX


def cell_px(costmap: Costmap, target_px: int = TARGET_PX) -> int:
    """Picture pixels per grid cell (cells are drawn as squares, the longer side at least ``target_px``)."""
    rows, cols = costmap.shape
    return max(1, int(np.ceil(target_px / max(rows, cols))))


def px_per_m(costmap: Costmap, target_px: int = TARGET_PX) -> float:
    """Pixels per metre of :func:`topdown`'s pictures."""
    return cell_px(costmap, target_px) / costmap.resolution


def topdown(costmap: Costmap, kind: str, target_px: int = TARGET_PX) -> np.ndarray:
    """One type's grid as an RGB uint8 picture (row 0 = far side, as the map image)."""
    grid = costmap.risk[kind]
    rows, cols = grid.shape
    scale = cell_px(costmap, target_px)
    image = jet(grid)
    image[~costmap.seen] = UNKNOWN_RGB
    image = cv2.resize(image, (cols * scale, rows * scale), interpolation=cv2.INTER_NEAREST)
    keepout = np.nan_to_num(grid, nan=-1.0) >= costmap.keepout_level(kind)
    if keepout.any():
        big = cv2.resize(keepout.astype(np.uint8), (cols * scale, rows * scale), interpolation=cv2.INTER_NEAREST)
        contours, _ = cv2.findContours(big, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(image, contours, -1, (255, 255, 255), 1)
    row, col = costmap.cell_of(0.0, 0.0)        # the camera's foot point, often below the grid's edge
    cx = int(np.clip((col + 0.5) * scale, 0, cols * scale - 1))
    cy = int(np.clip((row + 0.5) * scale, 0, rows * scale - 1))
    size = max(5, scale)
    triangle = np.array([[cx, cy - size], [cx - size // 2 - 2, cy + size // 2], [cx + size // 2 + 2, cy + size // 2]], np.int32)
    cv2.fillPoly(image, [triangle], (0, 0, 0))
    return image


def _levels_text(costmap: Costmap) -> str:
    t = costmap.keepout_threshold
    return ", ".join(f"{k} {float(v):g}" for k, v in t.items()) if isinstance(t, dict) else f"{t:g}"


def preview(costmap: Costmap) -> np.ndarray:
    """All types side by side, titled, with a scale bar and a one-line key (RGB uint8)."""
    tiles = []
    for kind in costmap.types:
        picture = topdown(costmap, kind)
        tile = np.full((picture.shape[0] + TITLE_PX, picture.shape[1] + 8, 3), 255, np.uint8)
        tile[TITLE_PX:, 4:-4] = picture
        cv2.putText(tile, f"{costmap.scene_id} {kind}", (6, 16), FONT, 0.45, (29, 35, 48), 1, cv2.LINE_AA)
        tiles.append(tile)
    height = max(t.shape[0] for t in tiles)
    tiles = [np.vstack([t, np.full((height - t.shape[0], t.shape[1], 3), 255, np.uint8)]) for t in tiles]
    body = np.hstack(tiles)
    bar = scale_bar(px_per_m(costmap), body.shape[1])
    key = np.full((24, body.shape[1], 3), 255, np.uint8)
    cv2.putText(key, f"{costmap.resolution:g} m cells; grey: unknown, blue: free, red: risk 1; white: keep-out "
                f"(risk >= {_levels_text(costmap)})", (6, 16), FONT, 0.38, (60, 60, 60), 1, cv2.LINE_AA)
    return np.vstack([body, bar, key])
