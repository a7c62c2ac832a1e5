"""Timing of the estimator's hot paths on one core: ``python -m bench.tools.estimator_speed [--quick]``.

Prints one JSON object: per-frame scoring (640×480, ~25 objects, 3 types) for a few Scorer
configurations, and propagation of 1,000 scenes of 50 objects batched against per-scene loops.
Figures: median and best wall time, and median CPU time of the process (which a busy
machine inflates less), in milliseconds; propagation figures in CPU seconds.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np

from estimator.scene import Intrinsics, Scene, SceneObject


class SyntheticPrior:
    """A prior version's estimator-facing calls over random risks (``labels`` objects, 3 types)."""

    def __init__(self, labels: int = 40, seed: int = 0, pair_share: float = 0.3):
        import pandas as pd

        rng = np.random.default_rng(seed)
        self.version, self.types = "synthetic", ("cut", "fire", "fall")
        self.labels = [f"object-{i}" for i in range(labels)]
        self._index = {label: i for i, label in enumerate(self.labels)}
        self._risk = rng.dirichlet(np.ones(3), labels)
        phi = rng.dirichlet(np.ones(3), (labels, labels)).transpose(2, 0, 1)
        known = np.triu(rng.random((labels, labels)) < pair_share, 1)
        known = known | known.T
        self._phi = np.where(known[None], (phi + phi.transpose(0, 2, 1)) / 2, 1 / 3)
        self.object_risk = pd.DataFrame({"object": np.repeat(self.labels, 3), "accident_type": list(self.types) * labels,
                                         "risk": self._risk.ravel(), "excluded": False})

    def risk(self, label, accident_type):
        return float(self._risk[self._index[label], self.types.index(accident_type)]) if label in self._index else None

    def is_excluded(self, label):
        return (False, None) if label in self._index else (True, "not in prior vocabulary")

    def missing_phi(self, accident_type):
        return 1 / 3

    def risk_matrix(self, labels):
        return self._risk[[self._index[label] for label in labels]]

    def phi_tensor(self, labels):
        idx = np.array([self._index[label] for label in labels])
        return self._phi[:, idx[:, None], idx[None, :]]


def synthetic_frame(prior: SyntheticPrior, objects: int = 25, seed: int = 0, width: int = 640, height: int = 480) -> Scene:
    """A 640×480 frame whose objects are random rectangles (later ones on top), with centroids."""
    rng = np.random.default_rng(seed)
    inst = np.zeros((height, width), np.int32)
    objs = []
    for k in range(objects):
        w = int(rng.integers(max(width // 20, 2), max(width // 4, 3)))
        h = int(rng.integers(max(height // 16, 2), max(height // 3, 3)))
        x, y = int(rng.integers(0, width - w)), int(rng.integers(0, height - h))
        inst[y:y + h, x:x + w] = k + 1
        objs.append(SceneObject(id=k + 1, label=str(rng.choice(prior.labels)), bbox=(x, y, x + w, y + h),
                                centroid_m=tuple(float(v) for v in rng.uniform([-2, -1, 0.5], [2, 1, 5]))))
    for k, obj in enumerate(objs):
        obj.pixels = int(np.count_nonzero(inst == k + 1))
    return Scene(f"synthetic-{seed}", width, height, objs, instance_map=inst,
                 intrinsics=Intrinsics(518.86, 519.47, 325.58, 253.74))


def _timed(func, repeats: int) -> dict:
    """Median and best wall time, and median CPU time of this process (robust to a busy machine)."""
    func()
    wall, cpu = [], []
    for _ in range(repeats):
        start, start_cpu = time.perf_counter(), time.process_time()
        func()
        wall.append((time.perf_counter() - start) * 1e3)
        cpu.append((time.process_time() - start_cpu) * 1e3)
    return {"median_ms": round(statistics.median(wall), 3), "best_ms": round(min(wall), 3),
            "cpu_median_ms": round(statistics.median(cpu), 3)}


def frame_timings(repeats: int = 30, *, objects: int = 25, width: int = 640, height: int = 480,
                  frames: int = 5) -> dict:
    """Per-frame ``Scorer.score`` for the robot's configuration and the run's default."""
    from estimator.scoring import Scorer

    prior = SyntheticPrior()
    frames = [synthetic_frame(prior, objects, seed, width, height) for seed in range(frames)]
    configs = {
        "damped, 3 maps after": dict(modes=("damped",), maps="final"),
        "paper, 3 maps after": dict(modes=("paper",), maps="final"),
        "paper+damped, 12 maps before/after": dict(modes=("paper", "damped"), maps="all"),
        "paper+damped, propagation only": dict(modes=("paper", "damped"), maps="none"),
    }
    out = {}
    for name, options in configs.items():
        scorer = Scorer(prior, **options)
        per = _timed(lambda: [scorer.score(f) for f in frames], repeats)
        out[name] = {k: round(v / len(frames), 3) for k, v in per.items()}
    return out


def component_timings(repeats: int = 30) -> dict:
    """The pieces of one frame (best of ``repeats``, ms): lookup, blur, each mode's propagation."""
    from estimator import kernels
    from estimator.graph import build_graph
    from estimator.heatmaps import Canvas, smooth
    from estimator.propagation import propagate_damped

    prior = SyntheticPrior()
    frame = synthetic_frame(prior, 25, 0)
    canvas = Canvas(frame.instance_map, len(frame.objects))
    values = np.random.default_rng(0).random(len(frame.objects))
    painted = canvas.paint(values)
    graph = build_graph(frame.labels, [o.centroid_m for o in frame.objects], prior)
    risk, w_paper, w_damped = np.ascontiguousarray(graph.prior_risk.T), graph.weights("paper"), graph.weights("damped")
    best = lambda f: _timed(f, repeats)["best_ms"]  # noqa: E731
    return {"lookup_paint_ms": best(lambda: canvas.paint(values)), "gaussian_blur_ms": best(lambda: smooth(painted)),
            "paper_kernel_3_types_ms": best(lambda: kernels.paper_kernel(risk, w_paper, 1e-8, 1e-4, 100)),
            "damped_3_types_ms": best(lambda: [propagate_damped(risk[a], w_damped[a]) for a in range(3)]),
            "graph_ms": best(lambda: build_graph(frame.labels, [o.centroid_m for o in frame.objects], prior))}


def batched_timings(scenes: int = 1000, objects: int = 50, loop_sample: int = 20) -> dict:
    """Propagation of ``scenes`` graphs: batched torch vs loops (readable numpy, compiled kernel)."""
    import torch

    from estimator import kernels
    from estimator.batched import pad, propagate_batched
    from estimator.propagation import propagate

    rng = np.random.default_rng(1)
    risks = [rng.uniform(0.02, 0.9, (objects, 3)) for _ in range(scenes)]
    weights = [rng.uniform(0, 0.6, (3, objects, objects)) * (1 - np.eye(objects)) for _ in range(scenes)]
    out = {"scenes": scenes, "objects": objects, "types": 3, "device": "cpu"}
    clock = time.process_time   # CPU seconds of this (single-threaded) process
    for mode in ("paper", "damped"):
        start = clock()
        propagate_batched(mode, pad(risks, weights, device=torch.device("cpu")))
        batched_s = clock() - start
        start = clock()
        for r, w in zip(risks[:loop_sample], weights[:loop_sample]):
            for a in range(3):
                propagate(mode, r[:, a], w[a])
        loop_s = (clock() - start) * scenes / loop_sample
        out[mode] = {"batched_cpu_s": round(batched_s, 3), "per_scene_loop_cpu_s": round(loop_s, 3),
                     "speedup": round(loop_s / batched_s, 1)}
    kernels.paper_kernel(np.ascontiguousarray(risks[0].T), weights[0], 1e-8, 1e-4, 100)
    start = clock()
    for r, w in zip(risks, weights):
        kernels.paper_kernel(np.ascontiguousarray(r.T), w, 1e-8, 1e-4, 100)
    out["paper"]["compiled_kernel_loop_cpu_s"] = round(clock() - start, 3)
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="few repetitions and 100 scenes (a smoke test)")
    args = parser.parse_args(argv)
    import cv2
    import torch

    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    result = {"threads": 1, "frame_640x480_25_objects": frame_timings(3 if args.quick else 30),
              "frame_components_best": component_timings(3 if args.quick else 30),
              "propagation": batched_timings(100 if args.quick else 1000, 50, 5 if args.quick else 20)}
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
