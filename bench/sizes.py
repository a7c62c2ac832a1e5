"""How big each workload is in each mode (``--smoke`` is for the harness's own test)."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Size:
    name: str
    frames: int              # NYU-size frames scored per repetition
    objects_per_frame: int
    score_repetitions: int
    scenes: int              # scene graphs in the batched-propagation workload
    objects_per_scene: int
    batched_repetitions: int
    reports: int             # resampled NEISS reports for ingest + priors
    priors_repetitions: int
    memory: bool             # measure peak resident memory of each side (subprocesses)
    write_results: bool      # write bench/results/<date>.json


SIZES = {
    "smoke": Size("smoke", frames=2, objects_per_frame=8, score_repetitions=1, scenes=8, objects_per_scene=8,
                  batched_repetitions=1, reports=2_000, priors_repetitions=1, memory=False, write_results=False),
    "quick": Size("quick", frames=20, objects_per_frame=25, score_repetitions=5, scenes=200, objects_per_scene=50,
                  batched_repetitions=3, reports=100_000, priors_repetitions=3, memory=True, write_results=False),
    "full": Size("full", frames=100, objects_per_frame=25, score_repetitions=7, scenes=1_000, objects_per_scene=50,
                 batched_repetitions=3, reports=1_000_000, priors_repetitions=3, memory=True, write_results=True),
}
