"""The held-out scores' loss, shared by ``priors.evaluate`` and ``priors.oracle``."""
from __future__ import annotations

import numpy as np

EPS = 1e-6   # predictions are clipped to [EPS, 1-EPS] for log-loss (the raw baseline hits 0 and 1)


def log_loss(p: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Per-case Bernoulli log-loss of predictions ``p`` against outcomes ``y``."""
    p = np.clip(p, EPS, 1 - EPS)
    return -(y * np.log(p) + (1 - y) * np.log(1 - p))
