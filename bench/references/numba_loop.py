"""Propagation scene by scene with the production numba kernel (``estimator.kernels.paper_kernel``),
the yardstick for batched torch propagation (``estimator.batched``).

What a competent user would write: a plain loop over scenes calling the compiled per-frame
kernel that ``estimator.scoring.Scorer`` itself runs for every frame (all accident types of a
scene in one call, float64, paper mode). It is fair because it is the fastest per-scene path the
project has, not the readable numpy code in ``estimator.propagation``: batched torch has to beat
what production already does on CPU, or it is the GPU path only.
"""
from __future__ import annotations

import numpy as np

from estimator.kernels import paper_kernel
from estimator.propagation import PAPER_EPSILON, PAPER_MAX_ITERATIONS, PAPER_TOLERANCE


def per_scene(initial: np.ndarray, w: np.ndarray, max_iterations: int = PAPER_MAX_ITERATIONS) -> np.ndarray:
    """Final risks [S, n, T] of ``initial`` [S, n, T] with weights ``w`` [S, T, n, n], one scene per call."""
    out = np.empty_like(initial)
    for s in range(initial.shape[0]):
        _, final, _, _ = paper_kernel(np.ascontiguousarray(initial[s].T), w[s], PAPER_EPSILON, PAPER_TOLERANCE,
                                      max_iterations)
        out[s] = final.T
    return out
