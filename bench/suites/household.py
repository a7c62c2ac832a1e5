"""Scoring for a household against scoring for nobody in particular: the same frames and the same
per-frame path as the ``score`` suite (``attach_geometry`` + ``Scorer(prior, modes=("paper",),
maps="final").score``), once with ``household=`` three residents (2, 38 and 81 years old: three
different populations) and once without. The residents' priors are merged into one label table
when the Scorer is built, so a frame costs the same: the ratio (none / household) should stay
≥ 0.9, i.e. within 10 %.
"""
from __future__ import annotations

import copy

import numpy as np

from bench import project_prior, single_core
from bench.suites import PROJECT, REFERENCE, Workload, require, scratch_dir, timed
from bench.suites.score import MAPS, MODE, project_score
from bench.workloads import scenes

PRIOR_TOLERANCE = 1e-12   # the household's priors against the pandas computation
RESIDENTS = ({"name": "toddler", "age": 2}, {"name": "parent", "age": 38}, {"name": "grandparent", "age": 81})


def household():
    from estimator.household import Household

    return Household.from_dict({"residents": [dict(r) for r in RESIDENTS]})


def expected_priors(prior, labels, assignments) -> np.ndarray:
    """The household's R(o, a), straight from the population tables with pandas: per resident and
    object the most specific of the resident's populations that keeps the object, then per object
    and type the highest over the residents."""
    import pandas as pd

    from estimator.household import contains, definitions, specificity

    populations = definitions(prior)
    order = list(populations)
    per_resident = []
    for a in assignments:
        chain = sorted((n for n in order if contains(populations[n], a.resident)),
                       key=lambda n: (specificity(populations[n]), -order.index(n)), reverse=True)
        parts = []
        for rank, name in enumerate(chain):
            table = prior.population(name).object_risk
            parts.append(table.loc[~table["excluded"].astype(bool), ["object", "accident_type", "risk"]].assign(rank=rank))
        rows = pd.concat(parts)
        first = rows[rows["rank"] == rows.groupby("object")["rank"].transform("min")]
        per_resident.append(first[["object", "accident_type", "risk"]])
    best = pd.concat(per_resident).groupby(["object", "accident_type"])["risk"].max()
    out = np.full((len(labels), len(prior.types)), np.nan)
    for k, label in enumerate(labels):
        for t, kind in enumerate(prior.types):
            out[k, t] = best.get((label, kind), np.nan)
    return out


def prepare(size) -> Workload:
    from estimator.scoring import Scorer

    scratch = scratch_dir("household")
    from estimator.household import HOUSEHOLD_POPULATIONS

    prior, source = project_prior.build(scratch, populations=HOUSEHOLD_POPULATIONS)
    frames = scenes.frames(size.frames, labels=project_prior.scene_labels(prior), n_objects=size.objects_per_frame)
    plain_frames, household_frames = copy.deepcopy(frames), copy.deepcopy(frames)
    plain = Scorer(prior, modes=(MODE,), maps=MAPS)
    from estimator.household import HouseholdPrior

    for_them = Scorer(HouseholdPrior(prior, household()), modes=(MODE,), maps=MAPS)
    sides = {
        REFERENCE: lambda: [project_score(plain, f) for f in plain_frames],
        PROJECT: lambda: [project_score(for_them, f) for f in household_frames],
    }
    facts = {"frames": len(frames), "objects_per_frame": float(np.mean([len(f.objects) for f in frames])),
             "frame_size": f"{frames[0].width}x{frames[0].height}", "types": list(prior.types), "mode": MODE,
             "maps": MAPS, "prior_from": source.origin, "residents": for_them.household.mapping,
             "kept_objects": {p: int((~prior.population(p).object_risk.drop_duplicates("object")["excluded"]
                                      .astype(bool)).sum()) for p in prior.populations}}
    empty = [a.population for a in for_them.household.assignments if not facts["kept_objects"][a.population]]
    if empty:   # a household scored from empty populations would time a scene with no nodes
        workload = Workload(sides=sides, facts=facts, scratch=scratch)
        workload.close()
        raise RuntimeError(f"the seed's reports fill no object of population(s) {', '.join(empty)} "
                           "(no age or location ingested?)")
    workload = Workload(sides=sides, facts=facts, scratch=scratch)
    workload.frames, workload.plain, workload.for_them, workload.prior = frames, plain, for_them, prior
    return workload


def agreement(workload, frames: int = 2) -> dict:
    """The household's initial risks against the pandas computation, and how many (object, type)
    priors of the frames differ from population ``all``'s."""
    worst, differ, cells = 0.0, 0, 0
    for scene in workload.frames[:frames]:
        got = project_score(workload.for_them, copy.deepcopy(scene))
        base = project_score(workload.plain, copy.deepcopy(scene))
        labels = scene.labels
        want = expected_priors(workload.prior, labels, workload.for_them.household.assignments)
        kept = ~got.excluded
        worst = max(worst, float(np.nanmax(np.abs(got.prior[kept] - want[kept]), initial=0.0)))
        both = ~np.isnan(got.prior) & ~np.isnan(base.prior)
        differ += int((np.abs(got.prior - base.prior)[both] > 1e-12).sum())
        cells += int(both.sum())
    return {"max_abs_prior_difference": worst, "priors_changed_by_household": differ, "prior_cells": cells,
            "problems": [f"max_abs_prior_difference {worst:.3g} > {PRIOR_TOLERANCE:g}"] if worst > PRIOR_TOLERANCE else []}


def cpu_times(workload, repetitions: int) -> dict:
    """The process's CPU seconds per side, interleaved (the sides are single-threaded, so on a
    shared machine this is steadier than wall time): medians and their ratio."""
    import statistics
    import time

    samples = {REFERENCE: [], PROJECT: []}
    for _ in range(repetitions):
        for side in (REFERENCE, PROJECT):
            start = time.process_time()
            workload.sides[side]()
            samples[side].append(time.process_time() - start)
    medians = {side: statistics.median(v) for side, v in samples.items()}
    return {"median_s": medians, "samples_s": samples, "ratio": medians[REFERENCE] / medians[PROJECT]}


def run(size) -> dict:
    before = single_core.pin_libraries()
    workload = prepare(size)
    try:
        agree = require(agreement(workload))
        timing = timed(workload, size.score_repetitions)
        cpu = cpu_times(workload, size.score_repetitions)
    finally:
        workload.close()
        single_core.restore(before)
    frames = workload.facts["frames"]
    return {"facts": workload.facts, "agreement": agree, "timing": timing, "cpu": cpu,
            "ms_per_frame": {side: 1000 * timing["median_s"][side] / frames for side in (REFERENCE, PROJECT)},
            "cpu_ms_per_frame": {side: 1000 * cpu["median_s"][side] / frames for side in (REFERENCE, PROJECT)}}
