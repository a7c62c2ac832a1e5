"""What the CLI's work commands call: the core, in this process, or its flow on the user's Prefect server.

Without a Prefect server (:func:`flows.runtime.api_url` is None, the default) each function calls
the core directly and Prefect is never imported. With ``PREFECT_API_URL`` set, it runs the
command's flow there, so the run is recorded with its artifacts (docs/orchestration.md). Either
way it returns the plain result of the core call and re-raises its exception (a ``UserError``
stays a ``UserError``). The flow modules and the core are imported inside the functions: a
command pays only for the packages it uses (``homerisk priors list`` loads no torch or Prefect).
"""
from __future__ import annotations

from pathlib import Path

from flows import runtime
from flows.runners import RunnerSpec, executor, parse_runner, task_runner
from warehouse.errors import UserError
from warehouse.home import Home


def ingest(home: Home, files, profile: str, *, progress=None, **options) -> list[dict]:
    """``warehouse.ingest.ingest_files``, or the ``ingest`` flow; the batches.

    ``profile`` is a profile name or a ``.toml`` path (a parameter of the recorded run, so not an object).
    """
    if not runtime.api_url():
        from warehouse.ingest import ingest_files  # lazy: only this command's core; Prefect only with PREFECT_API_URL

        return ingest_files(home.warehouse, [str(f) for f in files], str(profile), progress=progress, **options)
    runtime.prepare(home)  # before Prefect is imported
    from flows.ingest_flow import ingest_flow

    runtime.progress_hook = progress
    try:
        return runtime.run_flow(home, ingest_flow, home=str(home.root), files=[str(f) for f in files],
                                profile=str(profile), options=options)
    finally:
        runtime.progress_hook = None


def build_priors(home: Home, **params) -> dict:
    """``priors.build.build_priors``, or the ``build-priors`` flow; ``version, published, objects, pairs``."""
    if not runtime.api_url():
        from priors.build import build_priors as build

        return build(home.warehouse, home.priors, **params)
    runtime.prepare(home)  # before Prefect is imported
    from flows.priors_flow import build_priors_flow  # lazy: only this command's core; Prefect only with PREFECT_API_URL

    return runtime.run_flow(home, build_priors_flow, home=str(home.root), params=params)


def report(home: Home, version: str = "latest", run_dir=None, **options) -> Path:
    """``reports.build.write_report`` (``options``: its other keywords), or the ``report`` flow; ``index.html``."""
    if not runtime.api_url():
        from reports.build import write_report  # lazy: only this command's core; Prefect only with PREFECT_API_URL

        return Path(write_report(home.priors, version, home.reports, run_dir=str(run_dir) if run_dir else None,
                                 **options))
    runtime.prepare(home)  # before Prefect is imported
    from flows.report_flow import report_flow

    return Path(runtime.run_flow(home, report_flow, home=str(home.root), version=version,
                                 run_dir=str(run_dir) if run_dir else None, options=options))


def score(home: Home, source, prior: str = "latest", frames=None, *, options: dict | None = None,
          source_options: dict | None = None, batch: dict | None = None, params: dict | None = None,
          runner: str | RunnerSpec | None = None, workers: int | None = None, chunk_size: int | None = None,
          run_source: str | None = None, progress=None) -> Path:
    """Score ``source`` (on the chosen runner, see :mod:`flows.runners`), or run the ``score`` flow; the run folder.

    ``options``: ``Scorer`` keywords; ``source_options``: ``load_scenes`` keywords; ``batch``: None to
    score scene by scene, else ``Scorer.iter_score_many`` keywords; ``params``: the run's parameters
    (default: ``Scorer.params``); ``run_source``: the source as ``run.json`` records it;
    ``progress(n)``: called per scored scene on the default runner.
    """
    from flows import chunks  # lazy: only this command's core; Prefect only with PREFECT_API_URL

    spec = runner if isinstance(runner, RunnerSpec) else parse_runner(runner, workers)
    if chunk_size is not None and chunk_size < 1:
        raise UserError(f"--chunk-size {chunk_size} must be at least 1.")
    options, source_options = options or {}, source_options or {}
    if not runtime.api_url():
        from priors.store import PriorStore

        version = PriorStore(home.priors).resolve(prior)
        args = (str(source), frames, source_options, str(home.priors), version, options, batch)
        if not spec.chunked:
            return chunks.score_all(*args, str(home.scores), params, run_source or str(source), progress)

        with executor(spec) as pool:
            run_dir, _ = chunks.score_in_chunks(pool.submit, chunks.merge_runs, *args, str(home.scores), params,
                                                run_source or str(source), chunk_size or chunks.DEFAULT_CHUNK)
        return Path(run_dir)
    runtime.prepare(home)  # before Prefect is imported
    from flows.score_flow import score_flow

    chosen = score_flow.with_options(task_runner=task_runner(spec)) if spec.chunked else score_flow
    runtime.progress_hook = progress
    try:
        return Path(runtime.run_flow(home, chosen, home=str(home.root), source=str(source), prior=prior,
                                     frames=frames, source_options=source_options, options=options,
                                     batch=batch, params=params, runner=spec.label(),
                                     chunk_size=chunk_size or chunks.DEFAULT_CHUNK, run_source=run_source))
    finally:
        runtime.progress_hook = None


def fetch(home: Home, sources, into=None) -> list[dict]:
    """The ``fetch`` flow (Prefect retries a broken-off transfer after 30 s and 5 min); the files."""
    runtime.prepare(home)  # before Prefect is imported
    from flows.fetch_flow import fetch_flow  # lazy: Prefect (~1.3 s) only here

    return runtime.run_flow(home, fetch_flow, home=str(home.root), sources=list(sources),
                            into=str(into) if into else None)


def rebuild(home: Home, *, fetch: bool = True, **params) -> dict:
    """The ``rebuild`` flow once, now (what the served deployment runs on its schedule)."""
    runtime.prepare(home)  # before Prefect is imported
    from flows.rebuild_flow import rebuild_flow  # lazy: Prefect (~1.3 s) only here

    return runtime.run_flow(home, rebuild_flow, home=str(home.root), fetch=fetch, params=params)
