"""The held-out scores' counts and loss, shared by ``priors.evaluate`` and ``priors.oracle``."""
from __future__ import annotations

import numpy as np

EPS = 1e-6   # predictions are clipped to [EPS, 1-EPS] for log-loss (the raw baseline hits 0 and 1)


def log_loss(p: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Per-case Bernoulli log-loss of predictions ``p`` against outcomes ``y``."""
    p = np.clip(p, EPS, 1 - EPS)
    return -(y * np.log(p) + (1 - y) * np.log(1 - p))


def counts(keys: np.ndarray, y_cases: np.ndarray, n_keys: int) -> tuple[np.ndarray, np.ndarray]:
    """Per key the cases of each type ``count`` [keys, T] and all its cases ``total`` [keys]."""
    total = np.bincount(keys, minlength=n_keys).astype(np.float64)
    count = np.stack([np.bincount(keys, weights=y_cases[:, t], minlength=n_keys) for t in range(y_cases.shape[1])], axis=1)
    return count, total
