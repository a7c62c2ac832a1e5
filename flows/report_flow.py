"""The ``report`` flow: write a prior version's report (optionally with a score run)."""
from __future__ import annotations

from prefect import flow, get_run_logger, task

from warehouse.home import Home


@task(name="write-report")
def report_task(priors_dir: str, version: str, reports_dir: str, run_dir: str | None, options: dict | None = None) -> str:
    """``reports.build.write_report`` (``options``: its other keywords); the path of ``index.html``."""
    from reports.build import write_report  # lazy: 'serve' starts without the core (~1 s); tests' fakes stand in

    path = write_report(priors_dir, version, reports_dir, run_dir=run_dir, **(options or {}))
    get_run_logger().info("report for %s at %s", version, path)
    return str(path)


@flow(name="report")
def report_flow(home: str, version: str = "latest", run_dir: str | None = None, options: dict | None = None) -> str:
    """Write ``$HOME/reports/<V>/`` for ``version`` (an id or ``latest``, resolved by the report builder)."""
    h = Home.resolve(home)
    return report_task(str(h.priors), version, str(h.reports), run_dir, options)

