"""Propagation alone on many scene graphs: the batched torch implementation
(``estimator.batched``) against the project's per-scene implementation
(``estimator.propagation``) looping over scenes and types, both on one core, paper mode."""
from __future__ import annotations

import numpy as np

from bench import single_core
from bench.references import algorithm1
from bench.suites import PROJECT, REFERENCE, Workload, timed
from bench.workloads import scenes

MODE = "paper"
TYPES = 3


def weights(batch: dict) -> np.ndarray:
    """``w[s, a, i, j] = φ_accrel · (1 − φ_distance)`` with a zero diagonal, per scene."""
    c = batch["centroids"]
    d = np.sqrt(((c[:, :, None, :] - c[:, None, :, :]) ** 2).sum(-1))
    phi_distance = d / d.max(axis=(1, 2), keepdims=True)
    w = batch["phi"] * (1.0 - phi_distance)[:, None, :, :]
    n = w.shape[-1]
    w[..., np.arange(n), np.arange(n)] = 0.0
    return w


def per_scene(batch: dict, w: np.ndarray) -> np.ndarray:
    """Final risks [S, n, T] from ``estimator.propagation``, one scene and type at a time."""
    from estimator.propagation import propagate

    initial = batch["initial"]
    out = np.empty_like(initial)
    for s in range(initial.shape[0]):
        for a in range(initial.shape[2]):
            out[s, :, a] = propagate(MODE, initial[s, :, a], w[s, a]).final
    return out


def batched(batch: dict, w: np.ndarray) -> np.ndarray:
    """Final risks [S, n, T] from ``estimator.batched``: pad the scenes into one tensor, then
    propagate every (scene, type) row at once (padding is part of the timed work)."""
    import torch

    from estimator.batched import pad, propagate_batched

    padded = pad(list(batch["initial"]), list(w), device=torch.device("cpu"))
    result = propagate_batched(MODE, padded)
    return result.final.cpu().numpy().transpose(0, 2, 1)


def prepare(size) -> Workload:
    batch = scenes.graphs(size.scenes, size.objects_per_scene, TYPES)
    w = weights(batch)
    sides = {REFERENCE: lambda: per_scene(batch, w), PROJECT: lambda: batched(batch, w)}
    workload = Workload(sides=sides, facts={"scenes": size.scenes, "objects_per_scene": size.objects_per_scene,
                                            "types": TYPES, "mode": MODE})
    workload.batch, workload.w = batch, w
    return workload


def agreement(workload, scenes_checked: int = 3) -> dict:
    """The batched result against the per-scene one on all scenes, and the per-scene one against
    the pure-Python Algorithm 1 on the first scenes."""
    ref, got = per_scene(workload.batch, workload.w), batched(workload.batch, workload.w)
    worst_python = 0.0
    for s in range(min(scenes_checked, ref.shape[0])):
        for a in range(ref.shape[2]):
            r, _ = algorithm1.propagate(workload.batch["initial"][s, :, a].tolist(), workload.w[s, a].tolist(),
                                        np.zeros_like(workload.w[s, a]).tolist())
            worst_python = max(worst_python, float(np.max(np.abs(np.asarray(r) - ref[s, :, a]))))
    return {"max_abs_difference_batched_vs_per_scene": float(np.max(np.abs(ref - got))),
            "max_abs_difference_per_scene_vs_pure_python": worst_python}


def run(size) -> dict:
    before = single_core.pin_libraries()
    try:
        workload = prepare(size)
        agree = agreement(workload)
        timing = timed(workload, size.batched_repetitions)
    finally:
        single_core.restore(before)
    return {"facts": workload.facts, "agreement": agree, "timing": timing,
            "scenes_per_second": {side: size.scenes / timing["median_s"][side] for side in (REFERENCE, PROJECT)}}
