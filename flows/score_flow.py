"""The ``score`` flow: score a scene source against a prior version and write a run (DESIGN §7).

Default runner: one task scores every scene in order. ``--runner threads|processes|dask[=ADDRESS]``:
one task per chunk of scenes (see :mod:`flows.chunks`), results identical to the default.
"""
from __future__ import annotations

import shutil
import uuid

from prefect import flow, get_run_logger, task

from flows import chunks
from warehouse.home import Home

DEFAULT_CHUNK = 64


@task(name="resolve-version")
def resolve_task(priors_dir: str, version: str) -> str:
    from priors.store import PriorStore

    return PriorStore(priors_dir).resolve(version)


@task(name="score-scenes")
def score_all_task(source: str, frames, priors_dir: str, version: str, options: dict, scores_dir: str,
                   params: dict) -> str:
    """The default runner: load, score and write the run in one task; the run folder."""
    from estimator.runs import write_run

    results = chunks.score_serial(source, frames, priors_dir, version, options)
    return str(write_run(scores_dir, results, prior_version=version, params=params, source=source))


@task(name="score-chunk")
def score_chunk_task(chunk_path: str, priors_dir: str, version: str, options: dict) -> str:
    """Score one staged chunk of scenes; the path of its results."""
    return chunks.score_chunk(chunk_path, priors_dir, version, options)


@task(name="write-run")
def write_run_task(result_paths: list[str], scores_dir: str, version: str, params: dict, source: str) -> str:
    """Assemble the chunks' results in scene order and write the run folder."""
    from estimator.runs import write_run

    return str(write_run(scores_dir, chunks.collect(result_paths), prior_version=version, params=params, source=source))


@task(name="publish-run-artifacts")
def run_artifacts_task(run_dir: str) -> None:
    from flows.artifacts import publish_run

    publish_run(run_dir)


@flow(name="score")
def score_flow(home: str, source: str, prior: str = "latest", frames=None,
               options: dict | None = None, params: dict | None = None, runner: str = "default",
               chunk_size: int = DEFAULT_CHUNK) -> str:
    """Score ``source`` with prior ``prior``; returns the run folder. The task runner is the caller's."""
    from estimator.sources import load_scenes

    logger = get_run_logger()
    h = Home.resolve(home)
    options, params = options or {}, params or {}
    version = resolve_task(str(h.priors), prior)
    if runner == "default":  # RunnerSpec.label() of the serial default
        run_dir = score_all_task(source, frames, str(h.priors), version, options, str(h.scores), params)
    else:
        staging = h.scores / f".staging-{uuid.uuid4().hex[:12]}"
        try:
            futures = [score_chunk_task.submit(str(path), str(h.priors), version, options)
                       for path in chunks.stage_chunks(load_scenes(source, frames), staging, chunk_size)]
            logger.info("scoring %d chunk(s) of up to %d scenes with the %s runner", len(futures), chunk_size, runner)
            run_dir = write_run_task([f.result() for f in futures], str(h.scores), version, params, source)
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    run_artifacts_task(run_dir)
    return run_dir

