"""A scene's type by highest activation: the one rule that scoring and evaluation share.

The type whose map has the highest peak wins; peaks within :data:`PEAK_TIE` of the highest are
tied (the paper's maps are divided by their maximum, so every painted type peaks at 1.0), and a
tie goes to the type whose map has the highest mean activation (the most risk over the scene),
then to the first type in the prior's order.
"""
from __future__ import annotations

from typing import Callable, Mapping, Sequence

import cv2
import numpy as np

PEAK_TIE = 1e-6


def map_mean(heat: np.ndarray) -> float:
    """A map's mean activation (accumulated in float64; the same number wherever it is asked)."""
    if heat.ndim == 2 and heat.size and heat.dtype in (np.float32, np.float64) and heat.flags.c_contiguous:
        return float(cv2.mean(heat)[0])
    return float(np.mean(heat, dtype=np.float64)) if heat.size else 0.0


def highest_activation(types: Sequence[str], peak: Mapping[str, float],
                       mean: Mapping[str, float] | Callable[[str], float]) -> str | None:
    """The scene's type among ``types`` (those in ``peak``), or None when there is none.

    ``mean`` (a mapping or a function of the type) is consulted only for types tied on the peak,
    so a caller can compute it lazily.
    """
    present = [t for t in types if t in peak]
    if not present:
        return None
    top = max(float(peak[t]) for t in present)
    tied = [t for t in present if float(peak[t]) >= top - PEAK_TIE]
    if len(tied) == 1:
        return tied[0]
    mean_of = mean if callable(mean) else mean.__getitem__
    means = {t: float(mean_of(t)) for t in tied}
    best = max(means.values())
    return next(t for t in tied if means[t] == best)   # the first type in order among equal means
