"""Scoring one frame the way a competent numpy + OpenCV user would write it: the yardstick for
``estimator.scoring.Scorer`` (paper mode, maps after propagation).

What it does, per frame, with no Python loop over pixels or masks:

- **centroids in one pass**: the valid depth pixels of all objects are back-projected at once,
  grouped by object with one stable sort of their ids (a radix sort on 16-bit ids) and
  ``np.bincount`` for the group sizes; each group's per-axis ``np.median`` is the centroid
  (LAYOUT.md: 1-based pixel grid, RGB intrinsics);
- **the graph from dense tables**: the prior is turned once (untimed, as the project's
  ``LabelTables`` is) into a risk table ``[labels, T]`` and a φ tensor ``[T, labels, labels]``,
  so a frame's risks and pair correlations are two fancy-index look-ups; distances are one
  broadcast;
- **propagation compiled with numba**: Algorithm 1 updates in place node by node (DESIGN §1),
  so its node loop cannot be vectorised; numpy over each node's neighbours and all types at
  once still makes ≈ 2,500 dependent rounds of small numpy calls per frame of 25 objects (a trial
  while writing this module was slower than the pure-Python reference), so a competent user
  writes the 20-line loop and ``@njit``s it;
- **heatmaps by a look-up table**: ``cv2.LUT`` over the 8-bit ids paints every object of a type at once,
  ``cv2.GaussianBlur`` in float32 (σ = 3, OpenCV's default reflect-101 border) smooths, and the
  map is divided by its maximum.

Why it is fair: every step is the standard vectorised idiom a reviewer would ask for instead of
the pure-Python reference (``bench.references.scoring``); OpenCV's blur is the library the
project itself calls. What remains between the two is the project's own work: a compiled
propagation kernel, centroids by one compiled bucketing pass plus ``np.partition``, and the same
Gaussian taps applied by two 1-D ``cv2.filter2D`` passes (``estimator.heatmaps.smooth``).
The maps equal the project's within :data:`MAP_TOLERANCE` (checked by the score suite and
``tests/test_bench_references.py``).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from numba import njit

from estimator.propagation import PAPER_EPSILON, PAPER_MAX_ITERATIONS, PAPER_TOLERANCE

SIGMA_PX = 3.0
MAP_TOLERANCE = 1e-6      # float32 maps: a different division and summation order, no more
RISK_TOLERANCE = 1e-9


@dataclass
class DensePrior:
    """A prior version as arrays indexed by label: built once per prior, never per frame."""

    types: tuple[str, ...]
    index: dict[str, int]          # label -> row; unknown labels are not in it
    risk: np.ndarray               # [labels, T] smoothed risk
    phi: np.ndarray                # [T, labels, labels] φ_accrel, the fallback where the table lacks a pair
    node: np.ndarray               # [labels] bool: known and not excluded

    @classmethod
    def from_tables(cls, object_risk, pair_risk, types, missing_phi) -> "DensePrior":
        """From ``object_risk`` / ``pair_risk`` DataFrames (DESIGN §4) and ``{type: φ}`` for absent pairs."""
        types = tuple(types)
        labels = sorted(set(object_risk["object"]))
        index = {label: k for k, label in enumerate(labels)}
        t_of = {t: a for a, t in enumerate(types)}
        risk = np.zeros((len(labels), len(types)))
        rows = object_risk[object_risk["accident_type"].isin(types)]
        risk[rows["object"].map(index).to_numpy(), rows["accident_type"].map(t_of).to_numpy()] = rows["risk"].to_numpy()
        excluded = set(object_risk.loc[object_risk["excluded"].astype(bool), "object"])
        node = np.array([label not in excluded for label in labels], dtype=bool)
        phi = np.empty((len(types), len(labels), len(labels)))
        phi[:] = np.array([missing_phi[t] for t in types])[:, None, None]
        pairs = pair_risk[pair_risk["accident_type"].isin(types) & pair_risk["object_a"].isin(index)
                          & pair_risk["object_b"].isin(index)]
        a = pairs["accident_type"].map(t_of).to_numpy()
        i, j = pairs["object_a"].map(index).to_numpy(), pairs["object_b"].map(index).to_numpy()
        phi[a, i, j] = phi[a, j, i] = pairs["phi"].to_numpy()
        return cls(types, index, risk, phi, node)


def centroids(scene) -> np.ndarray:
    """``[n, 3]`` per-axis medians of each object's back-projected valid pixels; NaN rows for an
    object without one (or without depth)."""
    n = len(scene.objects)
    out = np.full((n, 3), np.nan)
    known = np.array([o.centroid_m is not None for o in scene.objects], dtype=bool)
    if known.any():
        out[known] = [o.centroid_m for o in scene.objects if o.centroid_m is not None]
    if scene.instance_map is None or scene.depth_m is None or scene.intrinsics is None or known.all():
        return out
    ids, z = scene.instance_map.ravel(), scene.depth_m.ravel()
    at = np.flatnonzero((ids > 0) & (z > 0) & (z < np.inf))       # valid pixels, raster order
    label = ids[at].astype(np.uint16)
    at = at[np.argsort(label, kind="stable")]      # radix sort: raster order kept within each object
    zz = z[at].astype(np.float64)
    v, u = np.divmod(at, scene.instance_map.shape[1])
    k = scene.intrinsics
    axes = ((u + 1 - k.cx) * zz / k.fx, (v + 1 - k.cy) * zz / k.fy, zz)
    counts = np.bincount(label, minlength=n + 1)[1:n + 1]
    ends = np.cumsum(counts)
    for obj in np.flatnonzero((counts > 0) & ~known):
        start, end = ends[obj] - counts[obj], ends[obj]
        out[obj] = [np.median(axis[start:end]) for axis in axes]
    return out


@njit(cache=True)
def propagate(risk, w, epsilon=PAPER_EPSILON, tolerance=PAPER_TOLERANCE, max_iterations=PAPER_MAX_ITERATIONS):
    """Algorithm 1 (paper mode) for each type: ``risk`` [T, n], ``w`` [T, n, n] → final [T, n].

    The loop DESIGN §1 spells out, compiled: min-max normalise, sweep the nodes in place, clip,
    re-normalise after each sweep, stop below ``tolerance`` or after ``max_iterations``."""
    r = risk.copy()
    t_count, n = r.shape
    for a in range(t_count):
        row = r[a]
        if n == 0:
            continue
        _minmax(row)
        for _ in range(max_iterations):
            largest = 0.0
            for i in range(n):
                ri = row[i]
                influence = 0.0
                total = 0.0
                for j in range(n):
                    if j != i and row[j] > ri:
                        influence += w[a, i, j] * (row[j] - ri)
                        total += abs(w[a, i, j])
                delta = influence / (total + epsilon)
                row[i] = min(max(ri + delta, 0.0), 1.0)
                largest = max(largest, abs(delta))
            _minmax(row)
            if largest < tolerance:
                break
    return r


@njit(cache=True)
def _minmax(row):
    lo, hi = row.min(), row.max()
    if hi > lo:
        row[:] = (row - lo) / (hi - lo)


def paint(ids: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values[k - 1]`` on the pixels of id ``k`` (0 on the background) by one table look-up:
    ``cv2.LUT`` over 8-bit ids (fewer than 256 objects), else ``np.take``."""
    lut = np.zeros(256 if ids.dtype == np.uint8 else len(values) + 1, dtype=np.float32)
    lut[1:len(values) + 1] = np.nan_to_num(values, nan=0.0)
    return cv2.LUT(ids, lut) if ids.dtype == np.uint8 else np.take(lut, ids)


def heatmap(ids: np.ndarray, values: np.ndarray, sigma: float = SIGMA_PX) -> np.ndarray:
    """Paint by a look-up table, smooth with OpenCV in float32, divide by the maximum."""
    smooth = cv2.GaussianBlur(paint(ids, values), (0, 0), sigma, borderType=cv2.BORDER_REFLECT_101)
    peak = float(smooth.max()) if smooth.size else 0.0
    if peak <= 0.0:
        return np.zeros_like(smooth)
    smooth /= peak                 # a blur of values >= 0 with positive weights stays >= 0
    return smooth


def score(scene, prior: DensePrior, sigma: float = SIGMA_PX) -> dict:
    """Final risk of every object per type (``final``: {type: [n]}) and each type's map after
    propagation (``maps_final``). Excluded and unknown objects keep their prior (0 when
    unknown) and take no part in propagation; a node without a centroid has no weight on its edges."""
    rows = np.array([prior.index.get(o.label, -1) for o in scene.objects], dtype=np.int64)
    seen = rows >= 0
    initial = np.zeros((len(rows), len(prior.types)))
    initial[seen] = prior.risk[rows[seen]]
    nodes = np.flatnonzero(seen & prior.node[np.maximum(rows, 0)])
    c = centroids(scene)[nodes]
    d = np.sqrt(((c[:, None, :] - c[None, :, :]) ** 2).sum(-1))
    located = ~np.isnan(d)
    off = located & ~np.eye(len(nodes), dtype=bool)
    biggest = d[off].max(initial=0.0)
    phi_distance = np.where(located, d / biggest if biggest > 0 else 0.0, 1.0)
    np.fill_diagonal(phi_distance, 0.0)
    idx = rows[nodes]
    w = prior.phi[:, idx][:, :, idx] * (1.0 - phi_distance)[None]
    w[:, np.arange(len(nodes)), np.arange(len(nodes))] = 0.0
    final = initial.copy()
    final[nodes] = propagate(np.ascontiguousarray(initial[nodes].T), w).T
    out = {"final": {a: final[:, k].tolist() for k, a in enumerate(prior.types)}, "maps_final": {}}
    if scene.instance_map is not None:
        ids = scene.instance_map.astype(np.uint8) if len(rows) < 256 else scene.instance_map
        for k, a in enumerate(prior.types):
            out["maps_final"][a] = heatmap(ids, final[:, k], sigma)
    return out
