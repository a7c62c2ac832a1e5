"""The scene graph: one node per non-excluded object, with its initial risks and edge weights.

Grain: a :class:`SceneGraph` holds, for one scene, ``n`` nodes (the scene's objects that the prior
does not exclude, in input order) and ``T`` accident types. Edge weights follow DESIGN §1:
``w[a, i, j] = φ_accrel[a, i, j] · (1 − φ_distance[i, j])``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np


class Prior(Protocol):
    """What the estimator needs of a ``priors.store.PriorVersion`` (docs/architecture.md)."""

    version: str
    types: tuple[str, ...]

    def is_excluded(self, label: str) -> tuple[bool, str | None]: ...
    def risk_matrix(self, labels: Sequence[str]) -> np.ndarray: ...
    def phi_tensor(self, labels: Sequence[str]) -> np.ndarray: ...
    def missing_phi(self, accident_type: str) -> float: ...


@dataclass
class SceneGraph:
    """Nodes, initial risks and edges of one scene (``n`` nodes, ``T`` types).

    ``nodes[k]`` is the index in ``Scene.objects`` of node ``k``; ``prior_risk`` is ``R(o, a)``
    (n×T); ``phi`` is ``φ_accrel`` (T×n×n); ``phi_distance`` (n×n) is ``d_ij / max d``, and 1 for
    a pair in which an object has no centroid (so that pair carries no weight).
    """

    types: tuple[str, ...]
    nodes: np.ndarray
    labels: list[str]
    prior_risk: np.ndarray
    phi: np.ndarray
    phi_distance: np.ndarray
    phi_missing: np.ndarray | None = None


    @property
    def n(self) -> int:
        return len(self.nodes)

    def weights(self, mode: str = "paper") -> np.ndarray:
        """Edge weights ``w[a, i, j]`` (T×n×n), zero on the diagonal.

        ``paper``: ``φ_accrel · (1 − φ_distance)``. ``damped``: ``lift · (1 − φ_distance)`` with
        ``lift = max(0, φ − φ₀) / (1 − φ₀)``, ``φ₀`` the version's missing-pair φ, so that a pair
        the accident data say nothing (or nothing more than chance) about carries no context.
        """
        phi = self.phi
        if mode == "damped":
            base = np.zeros(len(self.types)) if self.phi_missing is None else self.phi_missing
            base = np.asarray(base, dtype=np.float64)[:, None, None]
            phi = np.clip((phi - base) / np.maximum(1.0 - base, 1e-12), 0.0, 1.0)
        w = phi * (1.0 - self.phi_distance)[None, :, :]
        idx = np.arange(self.n)
        w[:, idx, idx] = 0.0
        return w


def phi_distance(centroids: np.ndarray) -> np.ndarray:
    """``d_ij / max d`` over the pairs whose centroids are known (n×3, NaN rows = unknown).

    Pairs with an unknown centroid get 1 (no weight); when every known distance is 0 they get 0.
    """
    c = np.asarray(centroids, dtype=np.float64).reshape(-1, 3)
    d = np.sqrt(((c[:, None, :] - c[None, :, :]) ** 2).sum(-1))
    known = np.isfinite(d)
    np.fill_diagonal(known, False)
    dmax = d[known].max() if known.any() else 0.0
    out = np.ones_like(d)
    out[known] = d[known] / dmax if dmax > 0 else 0.0
    np.fill_diagonal(out, 0.0)
    return out


def build_graph(labels: Sequence[str], centroids: Sequence | np.ndarray, prior: Prior,
                excluded: Sequence[bool] | None = None) -> SceneGraph:
    """Build the graph of one scene from its object labels and 3D centroids (None = unknown).

    ``excluded`` (per object) defaults to ``prior.is_excluded``; excluded objects are not nodes.
    """
    labels = list(labels)
    if excluded is None:
        excluded = [prior.is_excluded(label)[0] for label in labels]
    nodes = np.flatnonzero(~np.asarray(excluded, dtype=bool)) if labels else np.zeros(0, dtype=np.int64)
    node_labels = [labels[i] for i in nodes]
    cents = np.full((len(nodes), 3), np.nan)
    for k, i in enumerate(nodes):
        c = centroids[i]
        if c is not None:
            cents[k] = c
    types = tuple(prior.types)
    if len(nodes):
        risk = np.asarray(prior.risk_matrix(node_labels), dtype=np.float64).reshape(len(nodes), len(types))
        phi = np.asarray(prior.phi_tensor(node_labels), dtype=np.float64).reshape(len(types), len(nodes), len(nodes))
    else:
        risk = np.zeros((0, len(types)))
        phi = np.zeros((len(types), 0, 0))
    missing = np.array([prior.missing_phi(a) for a in types], dtype=np.float64)
    return SceneGraph(types=types, nodes=nodes, labels=node_labels, prior_risk=risk, phi=phi,
                      phi_distance=phi_distance(cents), phi_missing=missing)
