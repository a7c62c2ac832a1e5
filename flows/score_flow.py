"""The ``score`` flow: score a scene source against a prior version and write a run (DESIGN §7).

Default runner: one task loads, scores and writes in order. ``--runner threads|processes|dask[=ADDRESS]``:
the flow streams the scenes once into chunk files, one task scores each chunk (see
:mod:`flows.chunks`), and the run is written from the results in scene order — the same run.
"""
from __future__ import annotations

from prefect import flow, get_run_logger, task

from flows import chunks, runtime
from flows.artifacts import best_effort, publish_run
from priors.store import PriorStore
from warehouse.home import Home

DEFAULT_CHUNK = chunks.DEFAULT_CHUNK


@task(name="resolve-version")
def resolve_task(priors_dir: str, version: str) -> str:
    return PriorStore(priors_dir).resolve(version)


@task(name="score-scenes")
def score_all_task(source: str, frames, source_options: dict, priors_dir: str, version: str, options: dict,
                   batch: dict | None, scores_dir: str, params: dict | None, run_source: str) -> str:
    """The default runner: load, score and write the run in one task (streamed); the run folder."""
    return str(chunks.score_all(source, frames, source_options, priors_dir, version, options, batch, scores_dir,
                                params, run_source, runtime.progress_hook))


@task(name="score-chunk")
def score_chunk_task(chunk_path: str, priors_dir: str, version: str, options: dict, batch: dict | None,
                     params: dict | None, run_source: str) -> str:
    """Score one staged chunk of scenes into a partial run; its folder."""
    return chunks.score_chunk(chunk_path, priors_dir, version, options, batch, params, run_source)


@task(name="merge-run")
def merge_run_task(parts: list[str], scores_dir: str) -> str:
    """Merge the chunks' partial runs, in scene order, into the run folder."""
    return str(chunks.merge_runs(parts, scores_dir))


@task(name="publish-run-artifacts")
def run_artifacts_task(run_dir: str) -> None:
    """A Markdown summary of the run and a table of risky scenes per type."""
    best_effort(publish_run, run_dir)


@flow(name="score")
def score_flow(home: str, source: str, prior: str = "latest", frames=None, source_options: dict | None = None,
               options: dict | None = None, batch: dict | None = None, params: dict | None = None,
               runner: str = "default", chunk_size: int = DEFAULT_CHUNK, run_source: str | None = None) -> str:
    """Score ``source`` with prior ``prior``; returns the run folder. The caller picks the task runner.

    ``options``: ``Scorer`` keywords; ``source_options``: ``load_scenes`` keywords; ``batch``: None to
    score scene by scene, else ``iter_score_many`` keywords; ``params``: the run's (default: the scorer's);
    ``run_source``: the source as recorded in ``run.json`` (default: ``source``).
    """
    h = Home.resolve(home)
    options, source_options = options or {}, source_options or {}
    version = resolve_task(str(h.priors), prior)
    if runner == "default":  # RunnerSpec.label() of the serial default
        run_dir = score_all_task(source, frames, source_options, str(h.priors), version, options, batch,
                                 str(h.scores), params, run_source or source)
    else:
        run_dir, count = chunks.score_in_chunks(
            lambda _, *args: score_chunk_task.submit(*args), lambda parts, scores: merge_run_task(parts, scores),
            source, frames, source_options, str(h.priors), version, options, batch, str(h.scores), params,
            run_source or source, chunk_size)
        get_run_logger().info("scored %d chunk(s) of up to %d scenes with the %s runner", count, chunk_size, runner)
    run_artifacts_task(run_dir)
    return run_dir
