"""Scoring in chunks, without Prefect: stage scenes to files, score a chunk file, collect results.

The score flow streams scenes from ``estimator.sources.load_scenes`` once, pickles every
``chunk_size`` of them into a staging folder beside the runs, and hands each chunk's *path* to a
task (a thread, a process or a Dask worker: on a cluster the data home must be on storage the
workers share). A chunk task loads the prior once per worker process, scores its scenes and writes
them as a partial run with ``estimator.runs.write_run`` (compressing the heatmaps, the costliest
step, in parallel); :func:`merge_runs` then moves the maps and concatenates the tables in scene
order, so the run is the one the default runner writes.
"""
from __future__ import annotations

import functools
import json
import os
import pickle
import shutil
import uuid
from itertools import islice
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import pyarrow as pa
import pyarrow.parquet as pq

from estimator.household import HouseholdPrior, as_household, with_baselines
from estimator.runs import check_unique, staged_run, write_run, write_run_json
from estimator.scoring import Scorer
from estimator.sources import load_scenes
from priors.store import PriorStore
from warehouse.errors import UserError

PICKLE = pickle.HIGHEST_PROTOCOL
DEFAULT_CHUNK = 64                  # scenes per chunk with --runner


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
def _scorer(priors_dir: str, version: str, options: str):
    """``options``: Scorer keywords, and ``household`` (a household's dict) to score for its residents."""
    options = json.loads(options)
    prior = PriorStore(priors_dir).load(version)
    household = options.pop("household", None)
    if household is not None:
        prior = HouseholdPrior(prior, as_household(household))
    return Scorer(prior, **options)


def freeze(options: dict) -> str:
    """Scorer options (plain JSON values, e.g. a household's dict) as a hashable key."""
    return json.dumps(options, sort_keys=True)


def scorer_for(priors_dir, version: str, options: dict):
    """The :class:`estimator.scoring.Scorer` of a prior version, built once per process."""
    return _scorer(str(priors_dir), version, freeze(options))


def iter_scores(scorer, scenes: Iterable, batch: dict | None) -> Iterator:
    """``batch=None``: ``scorer.score`` scene by scene; else ``scorer.iter_score_many(scenes, **batch)``.
    A household scorer's results also carry the scene scored for population ``all`` (``baseline``)."""
    def score(items):
        if batch is None:
            return (scorer.score(scene) for scene in items)
        return scorer.iter_score_many(items, **batch)

    if getattr(scorer, "household", None) is not None:
        return with_baselines(scorer, scenes, score)
    return score(scenes)


def score_scenes(scorer, scenes: Iterable, batch: dict | None) -> list:
    return list(iter_scores(scorer, scenes, batch))


def score_chunk(chunk_path: str | Path, priors_dir: str, version: str, options: dict, batch: dict | None,
                params: dict | None, source: str) -> str:
    """Score one staged chunk and write it as a partial run (maps compressed in the worker, in
    parallel); drop the input; return the partial run's folder. ``params``: None for the scorer's."""
    chunk_path = Path(chunk_path)
    with open(chunk_path, "rb") as handle:
        scenes = pickle.load(handle)
    results = score_scenes(scorer_for(priors_dir, version, options), scenes, batch)
    part = write_run(chunk_path.parent / "parts", results, prior_version=version, source=source,
                     params=run_params(priors_dir, version, options, params),
                     run_id=chunk_path.name.replace(".in.pkl", ""))
    chunk_path.unlink()
    return str(part)


def no_scene(source: str, frames) -> Exception:
    return UserError(f"No scene was found in {source}" + (f" for --frames {frames}" if frames else "") + ".")


def run_params(priors_dir, version: str, options: dict, params: dict | None) -> dict:
    """The run's parameters: ``params`` as given, else the scorer's."""
    return params if params is not None else scorer_for(priors_dir, version, options).params


def score_all(source: str, frames, source_options: dict, priors_dir: str, version: str, options: dict,
              batch: dict | None, scores_dir: str, params: dict | None, run_source: str,
              advance: Callable[[int], Any] | None = None) -> Path:
    """The default runner: load, score and write the run in order (streamed); the run folder."""
    scenes = load_scenes(source, frames, **source_options)   # the source is checked before the prior is loaded
    scorer = scorer_for(priors_dir, version, options)
    advance = advance or (lambda n=1: None)

    def results():
        count = 0
        for count, result in enumerate(iter_scores(scorer, scenes, batch), start=1):
            advance(1)
            yield result
        if count == 0:  # refused before anything is published
            raise no_scene(source, frames)

    return write_run(scores_dir, results(), prior_version=version, source=run_source,
                     params=run_params(priors_dir, version, options, params))


def score_in_chunks(submit: Callable[..., Any], merge: Callable[[list[str], str], Any], source: str, frames,
                    source_options: dict, priors_dir: str, version: str, options: dict, batch: dict | None,
                    scores_dir: str, params: dict | None, run_source: str, chunk_size: int) -> tuple[Any, int]:
    """Stream the scenes into chunk files and score each as it appears: ``submit(score_chunk, *args)``
    returns a future (``.result()``: a thread or process pool's, a Dask client's, a Prefect task's);
    ``merge(parts, scores_dir)`` writes the run. Returns what ``merge`` returned and the number of chunks.
    A failed chunk fails the call only after the others have stopped; the staging folder goes either way."""
    staging = Path(scores_dir) / f".chunks-{uuid.uuid4().hex[:12]}"
    futures = []
    try:
        scenes = load_scenes(source, frames, **source_options)
        for path in stage_chunks(scenes, staging, chunk_size):  # scoring starts as chunks appear
            futures.append(submit(score_chunk, str(path), priors_dir, version, options, batch, params, run_source))
        if not futures:
            raise no_scene(source, frames)
        return merge([f.result() for f in futures], scores_dir), len(futures)
    finally:
        for future in futures:
            try:
                future.result()
            except BaseException:  # noqa: BLE001 — the first failure was raised above
                pass
        shutil.rmtree(staging, ignore_errors=True)


def _concat(tables: list[pa.Table]) -> pa.Table:
    """Concatenate one table's parts; id columns that are integers in some parts and strings in
    others become strings everywhere (as ``write_run`` does for a run with any string id)."""
    names = tables[0].schema.names
    for name in names:
        kinds = {t.schema.field(name).type for t in tables}
        if len(kinds) > 1:
            tables = [t.set_column(t.schema.get_field_index(name), name, t[name].cast(pa.string())) for t in tables]
    return pa.concat_tables(tables)


def merge_runs(parts: list[str | Path], scores_dir: str | Path, run_id: str | None = None) -> Path:
    """Merge partial runs (in order) into one run under ``scores_dir``, atomically; the parts are consumed.

    Maps are moved (renamed), the Parquet tables concatenated, ``run.json`` recomputed: the result
    is the run ``write_run`` would have written from all the scenes at once.
    """
    parts = [Path(p) for p in parts]
    metas = [json.loads((p / "run.json").read_text(encoding="utf-8")) for p in parts]
    first = metas[0]
    for meta in metas[1:]:
        if any(meta[k] != first[k] for k in ("prior_version", "modes", "params")):
            raise UserError(f"The chunk {meta['run']} was scored differently from {first['run']}.")
    scene_ids = [sid for meta in metas for sid in meta["scene_ids"]]
    seen: set[str] = set()
    for sid in scene_ids:
        check_unique(sid, seen)
    with staged_run(scores_dir, run_id) as (run_id, staging):
        tables: dict[Path, list[pa.Table]] = {}
        for part in parts:
            for path in sorted(part.rglob("*")):
                rel = path.relative_to(part)
                if path.is_dir() or rel == Path("run.json"):
                    continue
                if path.suffix == ".parquet":
                    tables.setdefault(rel, []).append(pq.read_table(path))
                else:
                    (staging / rel).parent.mkdir(parents=True, exist_ok=True)
                    os.replace(path, staging / rel)
        for rel, pieces in tables.items():
            (staging / rel).parent.mkdir(parents=True, exist_ok=True)
            pq.write_table(_concat(pieces), staging / rel)
        objects = tables.get(Path("objects.parquet"))
        n_objects = len({(s, o) for t in objects for s, o in zip(t["scene_id"].to_pylist(), t["object_id"].to_pylist())}) \
            if objects else 0
        write_run_json(staging, {**first, "run": run_id, "scenes": len(scene_ids), "objects": n_objects,
                                 "scene_ids": scene_ids})
    return Path(scores_dir) / run_id
