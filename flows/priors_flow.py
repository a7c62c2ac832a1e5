"""The ``build-priors`` flow: compute and publish a prior version, then its artifacts."""
from __future__ import annotations

from prefect import flow, get_run_logger, task

from warehouse.home import Home


@task(name="build-priors")
def build_task(db_path: str, priors_dir: str, params: dict) -> dict:
    """``priors.build.build_priors`` (atomic: a failure leaves no version folder behind)."""
    from priors.build import build_priors  # lazy: 'serve' starts without the core (~1 s); tests' fakes stand in

    result = build_priors(db_path, priors_dir, **params)
    get_run_logger().info("prior version %s: %s (%s objects, %s pairs)", result["version"],
                          "published" if result["published"] else "already existed", result["objects"], result["pairs"])
    return result


@task(name="publish-build-artifacts")
def build_artifacts_task(priors_dir: str, version: str, report_path: str | None) -> None:
    """A Markdown artifact (version, lineage, top risks, report link) and a table of the top rows."""
    from flows.artifacts import best_effort, publish_build  # lazy: 'serve' starts without the core (~1 s); tests' fakes stand in
    from priors.store import PriorStore

    store = PriorStore(priors_dir)
    best_effort(lambda: publish_build(store.manifest(version), store.load(version).object_risk, report_path))


@flow(name="build-priors")
def build_priors_flow(home: str, params: dict | None = None) -> dict:
    """Build from ``$HOME/warehouse.duckdb`` into ``$HOME/priors``; artifacts when a version is new."""
    h = Home.resolve(home)
    result = build_task(str(h.warehouse), str(h.priors), params or {})
    if result["published"]:
        report = h.reports / result["version"] / "index.html"
        build_artifacts_task(str(h.priors), result["version"], str(report) if report.exists() else None)
    return result

