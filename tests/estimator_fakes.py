"""Small stand-ins for the estimator tests: a PriorVersion with the contract's methods
(docs/architecture.md) built from dictionaries, and synthetic scenes."""
from __future__ import annotations

import numpy as np
import pandas as pd

from estimator.scene import Intrinsics, Scene, SceneObject

TYPES = ("cut", "fire", "fall")


class FakePrior:
    """``risks``: label -> {type: R}; ``pairs``: (a, b) -> {type: phi}; ``excluded``: label -> reason."""

    def __init__(self, risks: dict, pairs: dict | None = None, *, k: float = 1.0, types=TYPES,
                 excluded: dict | None = None, version: str = "v-test"):
        self.version = version
        self.types = tuple(types)
        self.k = k
        self.manifest = {"version": version, "params": {"k": k, "types": list(types)}}
        self._risks = risks
        self._pairs = {tuple(sorted(p)): v for p, v in (pairs or {}).items()}
        self._excluded = excluded or {}
        self.object_risk = pd.DataFrame([
            {"object": o, "accident_type": a, "risk": r[a], "excluded": o in self._excluded,
             "exclusion_reason": self._excluded.get(o)} for o, r in risks.items() for a in self.types])
        self.pair_risk = pd.DataFrame([
            {"object_a": a, "object_b": b, "accident_type": t, "phi": v[t]}
            for (a, b), v in self._pairs.items() for t in self.types],
            columns=["object_a", "object_b", "accident_type", "phi"])

    def risk(self, label, accident_type):
        return self._risks[label][accident_type] if label in self._risks else None

    def is_excluded(self, label):
        if label not in self._risks:
            return True, "not in prior vocabulary"
        if label in self._excluded:
            return True, self._excluded[label]
        return False, None

    def missing_phi(self, accident_type):
        return self.k / (self.k * len(self.types))

    def phi(self, a, b, accident_type):
        pair = self._pairs.get(tuple(sorted((a, b))))
        return pair[accident_type] if pair is not None else self.missing_phi(accident_type)

    def risk_matrix(self, labels):
        return np.array([[self._risks[label][a] for a in self.types] for label in labels], dtype=float).reshape(len(labels), len(self.types))

    def phi_tensor(self, labels):
        n = len(labels)
        out = np.empty((len(self.types), n, n))
        for t, a in enumerate(self.types):
            for i in range(n):
                for j in range(n):
                    out[t, i, j] = self.phi(labels[i], labels[j], a)
        return out


KITCHEN = FakePrior(
    risks={
        "knife": {"cut": 0.80, "fire": 0.05, "fall": 0.15},
        "stove": {"cut": 0.05, "fire": 0.70, "fall": 0.25},
        "towel": {"cut": 0.10, "fire": 0.20, "fall": 0.70},
        "cutting board": {"cut": 0.40, "fire": 0.10, "fall": 0.50},
        "chair": {"cut": 0.10, "fire": 0.05, "fall": 0.85},
        "lamp": {"cut": 0.10, "fire": 0.40, "fall": 0.50},
    },
    pairs={("stove", "towel"): {"cut": 1 / 13, "fire": 7 / 13, "fall": 5 / 13},
           ("cutting board", "knife"): {"cut": 0.75, "fire": 0.05, "fall": 0.20}},
    excluded={"lamp": "share 0.001 below min_share 0.005"},
)


def random_scene(rng: np.random.Generator, labels, *, width: int = 64, height: int = 48, scene_id: str = "s",
                 with_masks: bool = True) -> Scene:
    """A scene with one rectangular mask (and bbox) per object and random centroids."""
    inst = np.zeros((height, width), np.int32)
    objects = []
    for k, label in enumerate(labels):
        x0, y0 = int(rng.integers(0, width - 8)), int(rng.integers(0, height - 8))
        x1, y1 = x0 + int(rng.integers(3, 9)), y0 + int(rng.integers(3, 9))
        if with_masks:
            inst[y0:y1, x0:x1] = k + 1
        objects.append(SceneObject(id=k + 1, label=label, bbox=(x0, y0, x1, y1),
                                   centroid_m=tuple(float(v) for v in rng.uniform(-2, 2, 3))))
    for k, obj in enumerate(objects):
        obj.pixels = int((inst == k + 1).sum())
    return Scene(scene_id=scene_id, width=width, height=height, objects=objects,
                 instance_map=inst if with_masks else None, intrinsics=Intrinsics(500.0, 500.0, width / 2, height / 2))
