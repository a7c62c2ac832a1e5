"""Scoring in chunks, without Prefect: stage scenes to files, score a chunk file, collect results.

The score flow streams scenes from ``estimator.sources.load_scenes`` once, pickles every
``chunk_size`` of them into a staging folder beside the runs, and hands each chunk's *path* to a
task (a thread, a process or a Dask worker: on a cluster the data home must be on storage the
workers share). A chunk task loads the prior once per worker process, scores its scenes and writes
their results next to the input; the flow then assembles them in scene order and writes the run,
so the run is the same whatever the runner.
"""
from __future__ import annotations

import functools
import pickle
from itertools import islice
from pathlib import Path
from typing import Iterable, Iterator

PICKLE = pickle.HIGHEST_PROTOCOL


def stage_chunks(scenes: Iterable, staging: Path, chunk_size: int) -> Iterator[Path]:
    """Write ``chunk-00000.in.pkl``… holding up to ``chunk_size`` scenes each; yield each path once written."""
    if chunk_size < 1:
        raise ValueError("chunk_size must be at least 1")
    staging.mkdir(parents=True, exist_ok=True)
    iterator = iter(scenes)
    for index in range(10**9):
        chunk = list(islice(iterator, chunk_size))
        if not chunk:
            return
        path = staging / f"chunk-{index:05d}.in.pkl"
        with open(path, "wb") as handle:
            pickle.dump(chunk, handle, protocol=PICKLE)
        yield path


@functools.lru_cache(maxsize=4)
def _scorer(priors_dir: str, version: str, options: tuple):
    from estimator.scoring import Scorer
    from priors.store import PriorStore

    return Scorer(PriorStore(priors_dir).load(version), **dict(options))


def freeze(options: dict) -> tuple:
    """Scorer options as a hashable key (lists become tuples)."""
    return tuple(sorted((k, tuple(v) if isinstance(v, list) else v) for k, v in options.items()))


def scorer_for(priors_dir, version: str, options: dict):
    """The :class:`estimator.scoring.Scorer` of a prior version, built once per process."""
    return _scorer(str(priors_dir), version, freeze(options))


def score_scenes(scorer, scenes: Iterable, batch: dict | None) -> list:
    """``batch=None``: ``scorer.score`` scene by scene; else ``scorer.iter_score_many(scenes, **batch)``."""
    if batch is None:
        return [scorer.score(scene) for scene in scenes]
    return list(scorer.iter_score_many(scenes, **batch))


def score_chunk(chunk_path: str | Path, priors_dir: str, version: str, options: dict, batch: dict | None = None) -> str:
    """Score one staged chunk; write ``….out.pkl`` (the list of results), drop the input, return its path."""
    chunk_path = Path(chunk_path)
    with open(chunk_path, "rb") as handle:
        scenes = pickle.load(handle)
    results = score_scenes(scorer_for(priors_dir, version, options), scenes, batch)
    out = chunk_path.with_name(chunk_path.name.replace(".in.pkl", ".out.pkl"))
    tmp = out.with_suffix(".tmp")
    with open(tmp, "wb") as handle:
        pickle.dump(results, handle, protocol=PICKLE)
    tmp.replace(out)
    chunk_path.unlink()
    return str(out)


def collect(result_paths: Iterable[str | Path]) -> list:
    """The results of all chunks, in chunk order."""
    results = []
    for path in sorted(result_paths, key=lambda p: Path(p).name):
        with open(path, "rb") as handle:
            results.extend(pickle.load(handle))
    return results
