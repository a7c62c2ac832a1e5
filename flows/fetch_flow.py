"""The fetch step as a Prefect task (retried only when the transfer failed transiently) and flow."""
from __future__ import annotations

from dataclasses import asdict

from prefect import flow, get_run_logger, task

from flows.settings import load_settings
from warehouse.fetch import FetchPolicy, TransferIncomplete, fetch_one
from warehouse.home import Home


def transient_failure(task, task_run, state) -> bool:
    """Retry a fetch only when every attempt broke off (it resumes); never a 404 or a bad source."""
    error = state.data if isinstance(state.data, BaseException) else state.result(raise_on_failure=False)
    return isinstance(error, TransferIncomplete)


@task(name="fetch-source", retries=2, retry_delay_seconds=[30, 300], retry_condition_fn=transient_failure)
def fetch_task(source: str, into: str, neiss_url: str, policy: dict) -> dict:
    """Download one source into ``into`` (resumable, checksummed); its ``path, sha256, bytes, skipped``."""
    result = fetch_one(source, into, policy=FetchPolicy(**policy), neiss_template=neiss_url)
    get_run_logger().info("%s %s (%s bytes, sha256 %s)", "unchanged" if result["skipped"] else "fetched",
                          result["path"], result["bytes"], result["sha256"][:12])
    return result


@flow(name="fetch")
def fetch_flow(home: str, sources: list[str], into: str | None = None) -> list[dict]:
    """Fetch ``sources`` into ``into`` (default ``$HOME/inbox``)."""
    h = Home.resolve(home)
    settings = load_settings(h)
    return [fetch_task(s, into or str(h.inbox), settings.neiss_url, asdict(settings.fetch_policy)) for s in sources]

