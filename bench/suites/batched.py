"""Propagation alone on many scene graphs: the batched torch implementation
(``estimator.batched``) against the production per-scene numba kernel looping over scenes
(``bench.references.numba_loop``), both on one core, paper mode.

Agreement. Paper mode does not converge on these graphs (every row runs all 100 sweeps,
oscillating), and it is not a contraction: a difference of one rounding grows over the sweeps.
The numba loop against itself with the weights scaled by ``1 + 2⁻⁵²`` moves by up to 0.077
after 100 sweeps on the full workload (1,000 scenes), on the same few rows where batched torch
(another summation order) differs. So the check is twofold: after :data:`FEW_SWEEPS` sweeps the
two must agree to :data:`FEW_SWEEPS_TOLERANCE` (the same arithmetic), and after the full 100 at
most :data:`MAX_DIVERGENT_SHARE` of the (scene, type) rows may differ by more than
:data:`ROW_TOLERANCE`; the rounding floor (the loop against its perturbed self) is reported beside.
"""
from __future__ import annotations

import numpy as np

from bench import single_core
from bench.references import algorithm1, numba_loop
from bench.suites import PROJECT, REFERENCE, Workload, require, timed
from bench.workloads import scenes

MODE = "paper"
TYPES = 3
FEW_SWEEPS, FEW_SWEEPS_TOLERANCE = 5, 1e-12
ROW_TOLERANCE, MAX_DIVERGENT_SHARE = 1e-9, 0.01
ULP = 2.0 ** -52


def weights(batch: dict) -> np.ndarray:
    """``w[s, a, i, j] = φ_accrel · (1 − φ_distance)`` with a zero diagonal, per scene."""
    c = batch["centroids"]
    d = np.sqrt(((c[:, :, None, :] - c[:, None, :, :]) ** 2).sum(-1))
    phi_distance = d / d.max(axis=(1, 2), keepdims=True)
    w = batch["phi"] * (1.0 - phi_distance)[:, None, :, :]
    n = w.shape[-1]
    w[..., np.arange(n), np.arange(n)] = 0.0
    return w


def per_scene(batch: dict, w: np.ndarray, max_iterations: int = 100) -> np.ndarray:
    """Final risks [S, n, T] from the production numba kernel, one scene at a time."""
    return numba_loop.per_scene(batch["initial"], w, max_iterations)


def batched(batch: dict, w: np.ndarray, max_iterations: int = 100) -> np.ndarray:
    """Final risks [S, n, T] from ``estimator.batched``: pad the scenes into one tensor, then
    propagate every (scene, type) row at once (padding is part of the timed work)."""
    import torch

    from estimator.batched import pad, propagate_batched

    padded = pad(list(batch["initial"]), list(w), device=torch.device("cpu"))
    result = propagate_batched(MODE, padded, max_iterations=max_iterations)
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
    """Batched against the numba loop (after a few sweeps and after 100), the loop against itself
    with weights one rounding off (the floor), and the loop against pure-Python Algorithm 1 on
    the first scenes."""
    b, w = workload.batch, workload.w
    ref, got = per_scene(b, w), batched(b, w)
    rows = np.abs(ref - got).max(axis=1)                       # [S, T]: worst node per (scene, type)
    floor = np.abs(ref - per_scene(b, w * (1.0 + ULP))).max(axis=1)
    few = float(np.max(np.abs(per_scene(b, w, FEW_SWEEPS) - batched(b, w, FEW_SWEEPS))))
    worst_python = 0.0
    for s in range(min(scenes_checked, ref.shape[0])):
        for a in range(ref.shape[2]):
            r, _ = algorithm1.propagate(b["initial"][s, :, a].tolist(), w[s, a].tolist(),
                                        np.zeros_like(w[s, a]).tolist())
            worst_python = max(worst_python, float(np.max(np.abs(np.asarray(r) - ref[s, :, a]))))
    return {"max_abs_difference_batched_vs_numba_loop": float(rows.max()),
            f"max_abs_difference_after_{FEW_SWEEPS}_sweeps": few,
            "rows_beyond_row_tolerance": int((rows > ROW_TOLERANCE).sum()), "rows": int(rows.size),
            "rounding_floor_max_abs_difference": float(floor.max()),
            "rounding_floor_rows_beyond_row_tolerance": int((floor > ROW_TOLERANCE).sum()),
            "max_abs_difference_numba_loop_vs_pure_python": worst_python}


def check(agree: dict) -> list[str]:
    """What breaks the suite's tolerances (empty when it agrees)."""
    problems = []
    if agree[f"max_abs_difference_after_{FEW_SWEEPS}_sweeps"] > FEW_SWEEPS_TOLERANCE:
        problems.append(f"after {FEW_SWEEPS} sweeps batched and the numba loop differ by "
                        f"{agree[f'max_abs_difference_after_{FEW_SWEEPS}_sweeps']:.3g} > {FEW_SWEEPS_TOLERANCE:g}")
    if agree["rows_beyond_row_tolerance"] > MAX_DIVERGENT_SHARE * agree["rows"]:
        problems.append(f"{agree['rows_beyond_row_tolerance']} of {agree['rows']} rows differ by more than "
                        f"{ROW_TOLERANCE:g} after 100 sweeps (at most {MAX_DIVERGENT_SHARE:.0%} may)")
    if agree["max_abs_difference_numba_loop_vs_pure_python"] > 1e-9:
        problems.append("the numba loop differs from pure-Python Algorithm 1 by "
                        f"{agree['max_abs_difference_numba_loop_vs_pure_python']:.3g} > 1e-9")
    return problems


def run(size) -> dict:
    before = single_core.pin_libraries()
    try:
        workload = prepare(size)
        agree = agreement(workload)
        agree["problems"] = check(agree)
        require(agree)
        timing = timed(workload, size.batched_repetitions)
    finally:
        single_core.restore(before)
    return {"facts": workload.facts, "agreement": agree, "timing": timing,
            "scenes_per_second": {side: size.scenes / timing["median_s"][side] for side in (REFERENCE, PROJECT)}}
