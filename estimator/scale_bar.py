"""A scale bar for top-down pictures: a round length in metres, drawn at the picture's own pixels
per metre (the costmap preview and the report's top-down panels share it)."""
from __future__ import annotations

import cv2
import numpy as np

NICE_M = (0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0)
BAR_MAX_PX = 160
STRIP_PX = 22            # the strip's height
FONT = cv2.FONT_HERSHEY_SIMPLEX


def bar_length(px_per_m: float, max_px: int = BAR_MAX_PX) -> tuple[float, int]:
    """The longest round length (``NICE_M``) whose bar fits in ``max_px``: (metres, pixels)."""
    fits = [m for m in NICE_M if m * px_per_m <= max_px] or [NICE_M[0]]
    return fits[-1], max(1, int(round(fits[-1] * px_per_m)))


def scale_bar(px_per_m: float, width: int) -> np.ndarray:
    """A white strip ``width`` wide with a black bar of a round length and its label (RGB uint8)."""
    metres, length = bar_length(px_per_m, min(BAR_MAX_PX, max(1, width - 80)))
    strip = np.full((STRIP_PX, width, 3), 255, np.uint8)
    x0, y = 8, 12
    strip[y - 1:y + 2, x0:x0 + length] = 0
    strip[y - 5:y + 5, x0:x0 + 2] = 0
    strip[y - 5:y + 5, x0 + length - 2:x0 + length] = 0
    text = f"{metres:g} m"
    cv2.putText(strip, text, (x0 + length + 6, y + 4), FONT, 0.38, (29, 35, 48), 1, cv2.LINE_AA)
    return strip
