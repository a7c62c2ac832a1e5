"""What the CLI's work commands call: each runs its flow, so every run is recorded in Prefect.

Prefect-free at import: :func:`flows.runtime.configure` must set Prefect's environment (data
home, API server, console) before the first ``import prefect``, so the flow modules are imported
inside each function. Every function re-raises the flow's own exception (a ``UserError`` stays a
``UserError``) and returns the plain result of the core call it wraps.
"""
from __future__ import annotations

from pathlib import Path

from flows import runtime
from flows.runners import RunnerSpec, parse_runner
from warehouse.errors import UserError
from warehouse.home import Home


def _prepare(home: Home) -> None:
    runtime.warm_up(home)  # configure + start Prefect's temporary server in the background


def ingest(home: Home, files, profile: str, *, progress=None, **options) -> list[dict]:
    """``warehouse.ingest.ingest_files`` through the ``ingest`` flow; the batches.

    ``profile`` is a profile name or a ``.toml`` path (a parameter of the recorded run, so not an object).
    """
    _prepare(home)
    import warehouse.ingest  # noqa: F401  (imported while Prefect's server starts)
    from flows.ingest_flow import ingest_flow

    runtime.progress_hook = progress
    try:
        return runtime.run_flow(home, ingest_flow, home=str(home.root), files=[str(f) for f in files],
                                profile=str(profile), options=options)
    finally:
        runtime.progress_hook = None


def build_priors(home: Home, **params) -> dict:
    """``priors.build.build_priors`` through ``build-priors``; ``version, published, objects, pairs``."""
    _prepare(home)
    import priors.build  # noqa: F401
    from flows.priors_flow import build_priors_flow

    return runtime.run_flow(home, build_priors_flow, home=str(home.root), params=params)


def report(home: Home, version: str = "latest", run_dir=None, **options) -> Path:
    """``reports.build.write_report`` through ``report`` (``options``: its other keywords); ``index.html``."""
    _prepare(home)
    import reports.build  # noqa: F401
    from flows.report_flow import report_flow

    return Path(runtime.run_flow(home, report_flow, home=str(home.root), version=version,
                                 run_dir=str(run_dir) if run_dir else None, options=options))


def score(home: Home, source, prior: str = "latest", frames=None, *, options: dict | None = None,
          source_options: dict | None = None, batch: dict | None = None, params: dict | None = None,
          runner: str | RunnerSpec | None = None, workers: int | None = None, chunk_size: int | None = None,
          run_source: str | None = None, progress=None) -> Path:
    """Score ``source`` through ``score`` on the chosen runner (see :mod:`flows.runners`); the run folder.

    ``options``: ``Scorer`` keywords; ``source_options``: ``load_scenes`` keywords; ``batch``: None to
    score scene by scene, else ``Scorer.iter_score_many`` keywords; ``params``: the run's parameters
    (default: ``Scorer.params``); ``run_source``: the source as ``run.json`` records it;
    ``progress(n)``: called per scored scene on the default runner.
    """
    spec = runner if isinstance(runner, RunnerSpec) else parse_runner(runner, workers)
    if chunk_size is not None and chunk_size < 1:
        raise UserError(f"--chunk-size {chunk_size} must be at least 1.")
    _prepare(home)
    import estimator.runs  # noqa: F401
    import estimator.scoring  # noqa: F401
    from flows.runners import task_runner
    from flows.score_flow import DEFAULT_CHUNK, score_flow

    chosen = score_flow.with_options(task_runner=task_runner(spec)) if spec.chunked else score_flow
    runtime.progress_hook = progress
    try:
        return Path(runtime.run_flow(home, chosen, home=str(home.root), source=str(source), prior=prior,
                                     frames=frames, source_options=source_options or {}, options=options or {},
                                     batch=batch, params=params, runner=spec.label(),
                                     chunk_size=chunk_size or DEFAULT_CHUNK, run_source=run_source))
    finally:
        runtime.progress_hook = None


def fetch(home: Home, sources, into=None) -> list[dict]:
    """``warehouse.fetch`` through the ``fetch`` flow (with Prefect retries); the files."""
    _prepare(home)
    from flows.fetch_flow import fetch_flow

    return runtime.run_flow(home, fetch_flow, home=str(home.root), sources=list(sources),
                            into=str(into) if into else None)


def rebuild(home: Home, *, fetch: bool = True, **params) -> dict:
    """The ``rebuild`` flow once, now (what the served deployment runs on its schedule)."""
    _prepare(home)
    from flows.rebuild_flow import rebuild_flow

    return runtime.run_flow(home, rebuild_flow, home=str(home.root), fetch=fetch, params=params)
