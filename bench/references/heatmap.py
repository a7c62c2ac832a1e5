"""Heatmaps the plain way: a Python loop over objects paints masks, SciPy smooths."""
from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.ndimage import gaussian_filter

SIGMA_PX = 3.0


def paint(instance_map: np.ndarray, risks: Sequence[float]) -> np.ndarray:
    """Each object's risk into its mask (``instance_map == i + 1``), one object at a time."""
    canvas = np.zeros(instance_map.shape, dtype=np.float64)
    for i, risk in enumerate(risks):
        canvas[instance_map == i + 1] = risk
    return canvas


def normalise(values: np.ndarray) -> np.ndarray:
    """Scale into [0, 1] by the map's maximum (an all-zero map stays zero)."""
    peak = float(values.max()) if values.size else 0.0
    if peak <= 0.0:
        return np.zeros_like(values)
    return np.clip(values / peak, 0.0, 1.0)


def heatmap(instance_map: np.ndarray, risks: Sequence[float], sigma: float = SIGMA_PX) -> np.ndarray:
    """Paint, Gaussian-smooth (σ in pixels; mirrored borders like OpenCV's default), normalise."""
    smooth = gaussian_filter(paint(instance_map, risks), sigma=sigma, mode="mirror", truncate=4.0)
    return normalise(smooth).astype(np.float32)
