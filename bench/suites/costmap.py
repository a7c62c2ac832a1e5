"""Exporting the top-down costmap of one 640×480 frame (navigation), against scoring that frame.

Both sides run per frame on one core, no disk I/O: the "reference" side is what the costmap is
measured against, the scoring a robot runs anyway (centroids from depth, graph, paper-mode
propagation, three heatmaps: ``Scorer(prior, modes=("paper",), maps="final")``); the "project"
side is ``navigation.grid.costmap(result, scene)`` (floor plane from the labelled floor, grids of
the three types at 0.05 m). Frames: the six rendered demo scenes (a real floor, metric depth),
repeated. ``ms_per_frame.project`` is the bench key ``costmap_ms_per_frame``; ``timing.ratio``
is scoring time / costmap time.
"""
from __future__ import annotations

import time

import numpy as np

from bench import project_prior, single_core
from bench.suites import PROJECT, REFERENCE, Workload, scratch_dir, timed

TARGET_MS = 20.0


def prepare(size) -> Workload:
    from demo_data.scenes import demo_scenes
    from estimator.geometry import attach_geometry
    from estimator.scoring import Scorer
    from navigation.grid import costmap

    scratch = scratch_dir("costmap")
    prior, source = project_prior.build(scratch)
    demo = demo_scenes()
    frames = [demo[k % len(demo)] for k in range(max(size.frames, 1))]
    scorer = Scorer(prior, modes=("paper",), maps="final")
    results = [scorer.score(f) for f in frames]

    def score_all():
        for f in frames:
            for obj in f.objects:
                obj.centroid_m = None
            scorer.score(attach_geometry(f))

    sides = {REFERENCE: score_all, PROJECT: lambda: [costmap(r, f) for r, f in zip(results, frames)]}
    maps = [costmap(r, f) for r, f in zip(results, frames)]
    facts = {"frames": len(frames), "frame_size": f"{frames[0].width}x{frames[0].height}",
             "types": list(prior.types), "resolution": maps[0].resolution,
             "cells_per_frame": float(np.mean([m.shape[0] * m.shape[1] for m in maps])),
             "plane_sources": sorted({m.plane.source for m in maps}), "prior_from": source.origin,
             "reference_side": "scoring the frame (paper mode, 3 maps)"}
    return Workload(sides=sides, facts=facts, scratch=scratch)


def cpu_ms(call, frames: int, repetitions: int) -> float:
    """Median CPU time of this process per frame (steadier than wall time on a shared machine)."""
    samples = []
    for _ in range(max(repetitions, 1)):
        start = time.process_time()
        call()
        samples.append(time.process_time() - start)
    return 1000 * float(np.median(samples)) / frames


def run(size) -> dict:
    before = single_core.pin_libraries()
    workload = prepare(size)
    try:
        workload.sides[PROJECT]()
        timing = timed(workload, size.score_repetitions)
        frames = workload.facts["frames"]
        cpu = {side: cpu_ms(workload.sides[side], frames, size.score_repetitions) for side in (REFERENCE, PROJECT)}
    finally:
        workload.close()
        single_core.restore(before)
    ms = {side: 1000 * timing["median_s"][side] / frames for side in (REFERENCE, PROJECT)}
    return {"facts": workload.facts, "timing": timing, "ms_per_frame": {"scoring": ms[REFERENCE], "costmap": ms[PROJECT],
                                                                        REFERENCE: ms[REFERENCE], PROJECT: ms[PROJECT]},
            "costmap_to_scoring": ms[PROJECT] / ms[REFERENCE], "target_ms": TARGET_MS,
            "cpu_ms_per_frame": {"scoring": cpu[REFERENCE], "costmap": cpu[PROJECT]}}
