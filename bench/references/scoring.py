"""A straightforward scorer for one scene: per-object loops for centroids and masks, dictionary
look-ups for the priors, pure-Python Algorithm 1, SciPy smoothing. The yardstick for
``estimator.scoring.Scorer`` (paper mode)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from bench.references import algorithm1, heatmap


@dataclass
class ReferencePrior:
    """A prior version as plain dictionaries (built from the DESIGN §4 tables)."""

    types: tuple[str, ...]
    risk: dict[tuple[str, str], float]                 # (object, type) -> smoothed risk
    phi: dict[tuple[str, str, str], float]             # (object_a, object_b, type), a < b -> phi
    missing_phi: dict[str, float]                      # type -> phi of a pair the table lacks
    excluded: set[str] = field(default_factory=set)    # objects kept out of propagation

    @classmethod
    def from_tables(cls, object_risk, pair_risk, types, missing_phi) -> "ReferencePrior":
        """From ``object_risk`` / ``pair_risk`` DataFrames and ``{type: phi}`` for absent pairs."""
        risk = {(o, a): float(r) for o, a, r in zip(object_risk["object"], object_risk["accident_type"],
                                                    object_risk["risk"])}
        excluded = {o for o, x in zip(object_risk["object"], object_risk["excluded"]) if bool(x)}
        phi = {(a, b, t): float(p) for a, b, t, p in zip(pair_risk["object_a"], pair_risk["object_b"],
                                                         pair_risk["accident_type"], pair_risk["phi"])}
        return cls(tuple(types), risk, phi, dict(missing_phi), excluded)

    def is_node(self, label: str) -> bool:
        """Known to the prior and not excluded by the share filter."""
        return label not in self.excluded and (label, self.types[0]) in self.risk

    def pair_phi(self, a: str, b: str, accident_type: str) -> float:
        key = (a, b, accident_type) if a < b else (b, a, accident_type)
        return self.phi.get(key, self.missing_phi[accident_type])


def centroid(scene, index: int) -> tuple[float, float, float] | None:
    """The object's 3D centroid: per-axis median of its mask's back-projected valid depth pixels
    (LAYOUT.md: 1-based pixel grid, RGB intrinsics); its own ``centroid_m`` when given."""
    obj = scene.objects[index]
    if obj.centroid_m is not None:
        return tuple(float(c) for c in obj.centroid_m)
    if scene.instance_map is None or scene.depth_m is None or scene.intrinsics is None:
        return None
    rows, cols = np.nonzero(scene.instance_map == index + 1)
    z = scene.depth_m[rows, cols].astype(np.float64)
    valid = np.isfinite(z) & (z > 0)
    if not valid.any():
        return None
    rows, cols, z = rows[valid], cols[valid], z[valid]
    k = scene.intrinsics
    x = (cols + 1 - k.cx) * z / k.fx
    y = (rows + 1 - k.cy) * z / k.fy
    return float(np.median(x)), float(np.median(y)), float(np.median(z))


def score(scene, prior: ReferencePrior, sigma: float = heatmap.SIGMA_PX, maps: str = "final") -> dict:
    """Initial and final risk of every object per type, and each type's map after propagation
    (``maps="all"``: also before).

    Excluded and unknown objects keep their prior (0 when unknown) and take no part in
    propagation; a node without a centroid takes part with no weight on its edges.
    """
    labels = [o.label for o in scene.objects]
    centroids = [centroid(scene, i) for i in range(len(labels))]
    nodes = [i for i, label in enumerate(labels) if prior.is_node(label)]
    phi_distance = algorithm1.distance_matrix([centroids[i] for i in nodes])
    result = {"initial": {}, "final": {}, "maps_initial": {}, "maps_final": {}, "sweeps": {}}
    for a in prior.types:
        initial = [prior.risk.get((label, a), 0.0) for label in labels]
        phi = [[prior.pair_phi(labels[i], labels[j], a) for j in nodes] for i in nodes]
        propagated, sweeps = algorithm1.propagate([initial[i] for i in nodes], phi, phi_distance)
        final = list(initial)
        for position, i in enumerate(nodes):
            final[i] = propagated[position]
        result["initial"][a], result["final"][a], result["sweeps"][a] = initial, final, sweeps
        if scene.instance_map is not None:
            if maps == "all":
                result["maps_initial"][a] = heatmap.heatmap(scene.instance_map, initial, sigma)
            result["maps_final"][a] = heatmap.heatmap(scene.instance_map, final, sigma)
    return result


def max_abs_difference(a, b) -> float:
    """Largest absolute difference between two equal-length sequences of floats."""
    return max((abs(x - y) for x, y in zip(a, b)), default=0.0) if len(a) == len(b) else math.inf
