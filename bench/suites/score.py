"""Scoring frames on one core: ``estimator.scoring.Scorer`` (paper mode) against the competent
numpy + OpenCV reference (``bench.references.scoring_numpy``), on NYU-size synthetic frames and
on the real NYU frames (``../shared/data/nyu/frames``).

Both sides do the same work per frame: 3D centroids from depth, the scene graph, propagation
for every accident type, and each type's heatmap after propagation (three maps, as a robot
needs them; ``Scorer(maps="final")``). No disk I/O. The real frames are few (two), so each
repetition scores them :data:`REAL_PASSES` times over; when ``../shared/data`` is absent their
keys are None and ``facts.real_frames`` says why.
"""
from __future__ import annotations

import copy

import numpy as np

from bench import project_prior, single_core
from bench.references import scoring as plain
from bench.references import scoring_numpy as reference
from bench.suites import PROJECT, REFERENCE, Workload, require, scratch_dir, timed
from bench.workloads import nyu, scenes

MODE = "paper"
MAPS = "final"
REAL_PASSES = 10
# where the sides may differ: float32 maps by another division / summation order; risks are
# float64 from the same sequential arithmetic; centroids are medians of the same float64 values
TOLERANCE = {"max_abs_centroid_difference_m": 1e-12, "max_abs_risk_difference": reference.RISK_TOLERANCE,
             "max_abs_heatmap_difference": reference.MAP_TOLERANCE,
             "max_abs_risk_difference_vs_plain": 1e-9, "max_abs_heatmap_difference_vs_plain": 1e-4}


def project_risks(result, types) -> dict[str, list[float]]:
    """Final per-object risks per type (paper mode) from a ``SceneResult``."""
    from estimator.scoring import final_risks

    return final_risks(result, MODE, types)


def project_maps(result, types) -> dict[str, np.ndarray]:
    from estimator.scoring import heatmaps_after

    return heatmaps_after(result, MODE, types)


def project_score(scorer, scene):
    """What a robot runs per frame: centroids from the depth (``attach_geometry``), then score.
    A frame arrives without centroids, so any left from an earlier repetition are dropped."""
    from estimator.geometry import attach_geometry

    for obj in scene.objects:
        obj.centroid_m = None
    return scorer.score(attach_geometry(scene))


def each_frame(score, frames):
    """Score the frames in turn, as a camera delivers them: each frame's result is let go before
    the next frame (a robot acts on it and moves on), so the timing holds the per-frame work, not
    the allocator handing a repetition's 20 frames of maps back to the system and faulting them
    in again (≈ 900 page faults, 1.2–1.5 ms a frame of kernel time, measured). Returns the last result."""
    result = None
    for frame in frames:
        result = None
        result = score(frame)
    return result


def arriving(frames: list) -> list:
    """Copies of ``frames`` as a camera delivers them: without centroids (a frame loader computes
    them, and the real frames come through one), so each side computes its own."""
    out = copy.deepcopy(frames)
    for frame in out:
        for obj in frame.objects:
            obj.centroid_m = None
    return out


def _sides(frames, scorer, dense) -> dict:
    """Both sides over ``frames``; each side its own copies (the project's fills centroids in)."""
    theirs, mine = arriving(frames), arriving(frames)
    return {REFERENCE: lambda: each_frame(lambda f: reference.score(f, dense), theirs),
            PROJECT: lambda: each_frame(lambda f: project_score(scorer, f), mine)}


def prepare(size) -> Workload:
    from estimator.scoring import Scorer

    scratch = scratch_dir("score")
    prior, source = project_prior.build(scratch)
    missing = {t: prior.missing_phi(t) for t in prior.types}
    dense = reference.DensePrior.from_tables(prior.object_risk, prior.pair_risk, prior.types, missing)
    frames = scenes.frames(size.frames, labels=project_prior.scene_labels(prior),
                           n_objects=size.objects_per_frame)
    real, real_source = nyu.frames()
    # the paper as written knows no roles: surfaces are painted like any object, on both sides
    scorer = Scorer(prior, modes=(MODE,), maps=MAPS, surfaces="paint")
    facts = {"frames": len(frames), "objects_per_frame": float(np.mean([len(f.objects) for f in frames])),
             "frame_size": f"{frames[0].width}x{frames[0].height}", "types": list(prior.types),
             "mode": MODE, "maps": MAPS, "prior_from": source.origin, "real_frames": real_source,
             "real_frames_per_repetition": len(real) * REAL_PASSES}
    workload = Workload(sides=_sides(frames, scorer, dense), facts=facts, scratch=scratch)
    workload.real = Workload(sides=_sides(real * REAL_PASSES, scorer, dense)) if real else None
    workload.frames, workload.real_frames, workload.scorer, workload.dense = frames, real, scorer, dense
    workload.plain = plain.ReferencePrior.from_tables(prior.object_risk, prior.pair_risk, prior.types, missing)
    return workload


def agreement(workload, frames: int = 2) -> dict:
    """Largest differences between the sides on the first synthetic frames and every real frame:
    the project against the competent reference (centroids, risks, maps), and against the plain
    pure-Python reference (risks, maps; fed the project's centroids, since paper-mode propagation
    amplifies any difference in them)."""
    worst = dict.fromkeys(TOLERANCE, 0.0)
    types = workload.dense.types

    def more(key, a, b):
        worst[key] = max(worst[key], float(np.max(np.abs(np.subtract(a, b)), initial=0.0)))

    for scene in arriving(workload.frames[:frames] + workload.real_frames):
        got = project_score(workload.scorer, copy.deepcopy(scene))
        theirs = reference.score(scene, workload.dense)
        c = reference.centroids(scene)
        if (np.isnan(c) != np.isnan(got.centroids)).any():
            worst["max_abs_centroid_difference_m"] = float("inf")     # one side located an object the other did not
        more("max_abs_centroid_difference_m", np.nan_to_num(c), np.nan_to_num(got.centroids))
        fed = copy.deepcopy(scene)
        for k, obj in enumerate(fed.objects):
            obj.centroid_m = None if np.isnan(c[k]).any() else tuple(c[k])
        slow = plain.score(fed, workload.plain, maps=MAPS)
        risks, maps = project_risks(got, types), project_maps(got, types)
        for a in types:
            more("max_abs_risk_difference", theirs["final"][a], risks[a])
            more("max_abs_heatmap_difference", theirs["maps_final"][a], maps[a])
            more("max_abs_risk_difference_vs_plain", slow["final"][a], risks[a])
            more("max_abs_heatmap_difference_vs_plain", slow["maps_final"][a], maps[a])
    worst["tolerance"] = dict(TOLERANCE)
    worst["problems"] = [f"{key} {worst[key]:.3g} > {limit:g}" for key, limit in TOLERANCE.items()
                         if worst[key] > limit]
    return worst


def per_frame(timing: dict, frames: int) -> dict:
    """Frames per second and ms per frame of each side, from wall and from CPU medians."""
    sides = timing["sides"]
    return {"frames_per_second": {s: frames / timing["median_s"][s] for s in sides},
            "frames_per_second_cpu": {s: frames / timing["median_cpu_s"][s] for s in sides},
            "ms_per_frame": {s: 1000 * timing["median_s"][s] / frames for s in sides},
            # one thread per side, so the CPU time is the frame's cost without the waiting a
            # shared machine adds (the headline keys stay on wall time)
            "cpu_ms_per_frame": {s: 1000 * timing["median_cpu_s"][s] / frames for s in sides}}


def run(size) -> dict:
    before = single_core.pin_libraries()
    workload = prepare(size)
    try:
        agree = require(agreement(workload))
        timing = timed(workload, size.score_repetitions)
        real = timed(workload.real, size.score_repetitions) if workload.real else None
    finally:
        workload.close()
        single_core.restore(before)
    out = {"facts": workload.facts, "agreement": agree, "timing": timing,
           **per_frame(timing, workload.facts["frames"]), "real": None}
    if real is not None:
        out["real"] = {"timing": real, **per_frame(real, workload.facts["real_frames_per_repetition"])}
    return out
