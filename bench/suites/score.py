"""Scoring NYU-size frames on one core: ``estimator.scoring.Scorer`` (paper mode) against the
straightforward reference (pure-Python Algorithm 1, per-object mask loops, SciPy smoothing).

Both sides do the same work per frame: 3D centroids from depth, the scene graph, propagation
for every accident type, and each type's heatmap after propagation (three maps, as a robot
needs them; ``Scorer(maps="final")``). No disk I/O.
"""
from __future__ import annotations

import copy

import numpy as np

from bench import project_prior, single_core
from bench.references import scoring as reference
from bench.suites import PROJECT, REFERENCE, Workload, scratch_dir, timed
from bench.workloads import scenes

MODE = "paper"
MAPS = "final"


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


def prepare(size) -> Workload:
    from estimator.scoring import Scorer

    scratch = scratch_dir("score")
    prior, source = project_prior.build(scratch)
    ref_prior = reference.ReferencePrior.from_tables(prior.object_risk, prior.pair_risk, prior.types,
                                                     {t: prior.missing_phi(t) for t in prior.types})
    frames = scenes.frames(size.frames, labels=project_prior.scene_labels(prior),
                           n_objects=size.objects_per_frame)
    mine = copy.deepcopy(frames)      # each side its own objects: the project's side fills centroids in
    # the reference is the paper as written, which knows no roles: surfaces are painted like any object
    scorer = Scorer(prior, modes=(MODE,), maps=MAPS, surfaces="paint")
    sides = {
        REFERENCE: lambda: each_frame(lambda f: reference.score(f, ref_prior, maps=MAPS), frames),
        PROJECT: lambda: each_frame(lambda f: project_score(scorer, f), mine),
    }
    facts = {"frames": len(frames), "objects_per_frame": float(np.mean([len(f.objects) for f in frames])),
             "frame_size": f"{frames[0].width}x{frames[0].height}", "types": list(prior.types),
             "mode": MODE, "maps": MAPS, "prior_from": source.origin}
    workload = Workload(sides=sides, facts=facts, scratch=scratch)
    workload.frames, workload.mine, workload.scorer, workload.ref_prior = frames, mine, scorer, ref_prior
    return workload


def agreement(workload, frames: int = 2) -> dict:
    """Largest differences between the two sides on the first frames.

    Centroids are compared on their own (the project's equal the reference's per-object
    ``np.median`` bit for bit); risks and maps are compared with the reference fed the project's
    centroids all the same, since paper-mode propagation (100 oscillating sweeps) would amplify
    any difference in them.
    """
    worst_centroid = worst_risk = worst_map = 0.0
    types = workload.ref_prior.types
    for scene, own in zip(workload.frames[:frames], workload.mine[:frames]):
        got = project_score(workload.scorer, own)
        same = copy.deepcopy(scene)
        for k, (mine, theirs) in enumerate(zip(same.objects, own.objects)):
            ours = reference.centroid(scene, k)
            if ours is not None and theirs.centroid_m is not None:
                worst_centroid = max(worst_centroid, float(np.max(np.abs(np.subtract(ours, theirs.centroid_m)))))
            mine.centroid_m = theirs.centroid_m
        ref = reference.score(same, workload.ref_prior, maps=MAPS)
        risks, maps = project_risks(got, types), project_maps(got, types)
        for a in types:
            worst_risk = max(worst_risk, float(np.max(np.abs(np.subtract(ref["final"][a], risks[a])), initial=0)))
            worst_map = max(worst_map, float(np.max(np.abs(ref["maps_final"][a] - maps[a]), initial=0)))
    return {"max_abs_centroid_difference_m": worst_centroid, "max_abs_risk_difference": worst_risk,
            "max_abs_heatmap_difference": worst_map}


def run(size) -> dict:
    before = single_core.pin_libraries()
    workload = prepare(size)
    try:
        agree = agreement(workload)
        timing = timed(workload, size.score_repetitions)
    finally:
        workload.close()
        single_core.restore(before)
    frames = workload.facts["frames"]
    return {"facts": workload.facts, "agreement": agree, "timing": timing,
            "frames_per_second": {side: frames / timing["median_s"][side] for side in (REFERENCE, PROJECT)},
            "ms_per_frame": {side: 1000 * timing["median_s"][side] / frames for side in (REFERENCE, PROJECT)},
            # one thread per side, so the process's CPU time is the frame's cost without the
            # waiting a shared machine adds (the headline keys stay on wall time)
            "cpu_ms_per_frame": {side: 1000 * timing["median_cpu_s"][side] / frames for side in (REFERENCE, PROJECT)}}
