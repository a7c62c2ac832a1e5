"""Prefect's settings, and running a flow for a CLI command when the user asked for Prefect.

:func:`configure` (called for every CLI command by ``flows.cli.common``; no I/O, nothing imported)
sets the environment a later ``import prefect`` reads: ``PREFECT_HOME`` inside the data home,
analytics off, ``DO_NOT_TRACK=1`` (DESIGN §8), and Prefect's console logging off for CLI commands
(runs are still logged to the Prefect server), so that a failure reaches the user as the CLI's one
sentence, never as a logged traceback. ``HOMERISK_PREFECT_LOGS=1`` shows them.

A work command runs as a flow only where :func:`api_url` names a Prefect server (the user's
``PREFECT_API_URL``, docs/orchestration.md); :func:`run_flow` checks that it answers first.
"""
from __future__ import annotations

import functools
import os
import sys
import urllib.request
from pathlib import Path
from typing import Any, Callable

from warehouse.errors import UserError
from warehouse.home import Home

#: The running CLI command's progress callback (``advance(n)``), for tasks that run in-process.
progress_hook: Callable[[int], None] | None = None


def configure(home: Home, *, quiet: bool = True) -> None:
    """Set Prefect's environment for this data home (before ``import prefect``; no I/O)."""
    os.environ.setdefault("PREFECT_HOME", str(home.prefect))
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("DO_NOT_TRACK", "1")
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "90")  # Prefect's 20 s is short on 2 busy cores
    os.environ.setdefault("PREFECT_API_BLOCKS_REGISTER_ON_START", "false")  # ~2 s per start; no flow here uses blocks
    if quiet and not os.environ.get("HOMERISK_PREFECT_LOGS"):
        os.environ["PREFECT_LOGGING_HANDLERS_CONSOLE_LEVEL"] = "CRITICAL"


def api_url() -> str | None:
    """The Prefect server work commands run their flows on: ``PREFECT_API_URL`` in the environment, or,
    once Prefect is imported (a test harness, a notebook), Prefect's own setting; None: call the core."""
    if os.environ.get("PREFECT_API_URL"):
        return os.environ["PREFECT_API_URL"]
    if "prefect.settings" in sys.modules:
        from prefect.settings import PREFECT_API_URL  # lazy: only if Prefect is already imported; never loads it

        return PREFECT_API_URL.value() or None
    return None


def healthy(url: str, timeout: float = 1.0) -> bool:
    """Whether a Prefect API answers its health check."""
    try:
        with urllib.request.urlopen(f"{url}/health", timeout=timeout) as response:
            return response.status == 200
    except (OSError, ValueError):
        return False


def prefect_home(home: Home) -> Path:
    """Prefect's home for this data home, created (Prefect makes no parents)."""
    path = Path(os.environ.get("PREFECT_HOME", home.prefect))
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"Cannot create Prefect's folder {path} ({err.strerror or err}); "
                        f"is the data home writable?") from None
    return path


_prepared: set[Path] = set()


def prepare(home: Home) -> None:
    """Before a flow module is imported: Prefect's environment and folder, and the user's server checked."""
    if home.root in _prepared:
        return
    configure(home)
    prefect_home(home)
    url = os.environ.get("PREFECT_API_URL")
    if url and not healthy(url, timeout=5):
        raise UserError(f"PREFECT_API_URL={url} does not answer (no Prefect API there); "
                        f"unset it to run commands without Prefect.")
    _prepared.add(home.root)


def _share_api_url() -> None:
    """Export the server's address when only Prefect's setting holds it (a test harness), so that worker
    processes (process pool, local Dask cluster) report to it instead of each starting a server of their own."""
    url = api_url()
    if url and not os.environ.get("PREFECT_API_URL"):
        os.environ["PREFECT_API_URL"] = url


def run_flow(home: Home, flow: Callable[..., Any], /, **parameters: Any) -> Any:
    """Run a flow on the server :func:`api_url` names: configured, checked, the flow's own exception re-raised.

    When the flow's body completed but Prefect failed to record the end of the run (its database
    could not grow, its server went away), the work is done and published: the result is returned
    with a warning on stderr instead of failing the command.
    """
    prepare(home)
    _share_api_url()
    outcome: dict[str, Any] = {}
    body = flow.fn

    @functools.wraps(body)
    def recorded(*args: Any, **kwargs: Any) -> Any:
        outcome["result"] = result = body(*args, **kwargs)
        return result

    wrapped = flow.with_options()
    wrapped.fn = recorded
    try:
        return wrapped(**parameters)
    except Exception as err:
        if "result" not in outcome or isinstance(err, UserError):
            raise
        first = (str(err).strip().splitlines() or [type(err).__name__])[0]
        print(f"homerisk: warning: the work is done, but Prefect could not record the end of the run ({first}).",
              file=sys.stderr)
        return outcome["result"]
