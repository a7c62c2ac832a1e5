"""Scoring with surfaces as context against surfaces painted, interleaved in one process on the
bench's score frames (``Scorer(prior, modes=("paper",), maps="final")``, centroids attached
beforehand, so the figure is propagation + three maps): best and median CPU ms per frame.

    python -m bench.surface_speed [--repeats 15]
"""
from __future__ import annotations

import argparse
import copy
import json
import time

import numpy as np


def measure(repeats: int = 15) -> dict:
    from bench.sizes import SIZES
    from bench.suites import score as suite
    from estimator.geometry import attach_geometry
    from estimator.scoring import Scorer

    workload = suite.prepare(SIZES["quick"])
    prior = workload.scorer.prior
    frames = [attach_geometry(copy.deepcopy(f)) for f in workload.frames]
    scorers = {s: Scorer(prior, modes=("paper",), maps="final", surfaces=s) for s in ("paint", "context")}
    samples: dict[str, list[float]] = {s: [] for s in scorers}
    for _ in range(repeats):
        for name, scorer in scorers.items():
            start = time.process_time()
            for frame in frames:
                scorer.score(frame)
            samples[name].append((time.process_time() - start) / len(frames) * 1000)
    labels = {o.label for f in frames for o in f.objects}
    return {"frames": len(frames), "surface_classes_in_frames": sorted(labels & scorers["context"].tables.surfaces),
            "cpu_ms_per_frame": {name: {"best": round(min(v), 3), "median": round(float(np.median(v)), 3)}
                                 for name, v in samples.items()}}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=15)
    print(json.dumps(measure(parser.parse_args(argv).repeats)))


if __name__ == "__main__":
    main()
