"""Running flows offline and cheaply: Prefect's settings, its API server, its console.

Call :func:`configure` before Prefect is imported (the CLI does, through :func:`run_flow`):

- ``PREFECT_HOME`` inside the data home, analytics off, ``DO_NOT_TRACK=1`` (DESIGN §8);
- an API server: the one ``homerisk serve`` runs for this data home when it is up (recorded in
  ``$HOME/prefect/server.json``; a command then pays nothing to start one), else Prefect's temporary
  local server, started in the background by :func:`warm_up` while the command imports and reads
  its inputs (it costs a few seconds of CPU, see docs/orchestration.md);
- Prefect's console logging off for CLI commands (runs are still logged to the Prefect database),
  so that a failure reaches the user as the CLI's one sentence, never as a logged traceback.
  ``HOMERISK_PREFECT_LOGS=1`` shows them.
"""
from __future__ import annotations

import json
import os
import threading
import urllib.request
from pathlib import Path
from typing import Any, Callable

from warehouse.home import Home

SERVER_RECORD = "server.json"
_warm: threading.Thread | None = None
_warm_error: list[BaseException] = []
#: The running CLI command's progress callback (``advance(n)``), for tasks that run in-process.
progress_hook: Callable[[int], None] | None = None


def configure(home: Home, *, quiet: bool = True) -> None:
    """Set Prefect's environment for this data home (before ``import prefect``)."""
    os.environ.setdefault("PREFECT_HOME", str(home.prefect))
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("DO_NOT_TRACK", "1")
    os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "90")  # Prefect's 20 s is short on 2 busy cores
    os.environ.setdefault("PREFECT_API_BLOCKS_REGISTER_ON_START", "false")  # ~2 s per start; no flow here uses blocks
    Path(os.environ["PREFECT_HOME"]).mkdir(parents=True, exist_ok=True)  # Prefect makes no parents
    if quiet and not os.environ.get("HOMERISK_PREFECT_LOGS"):
        os.environ["PREFECT_LOGGING_HANDLERS_CONSOLE_LEVEL"] = "CRITICAL"
    if not os.environ.get("PREFECT_API_URL"):
        url = served_api_url(home)
        if url:
            os.environ["PREFECT_API_URL"] = url


def served_api_url(home: Home) -> str | None:
    """The API URL of a live server that ``homerisk serve`` started for this home, or None."""
    record = Path(os.environ.get("PREFECT_HOME", home.prefect)) / SERVER_RECORD
    try:
        url = json.loads(record.read_text())["api_url"]
        with urllib.request.urlopen(f"{url}/health", timeout=0.5) as response:
            return url if response.status == 200 else None
    except (OSError, ValueError, KeyError):
        return None


def write_server_record(prefect_home: Path, api_url: str, pid: int) -> Path:
    prefect_home.mkdir(parents=True, exist_ok=True)
    path = prefect_home / SERVER_RECORD
    path.write_text(json.dumps({"api_url": api_url, "pid": pid}))
    return path


def warm_up(home: Home) -> None:
    """Start Prefect's temporary API server in the background (no-op when one is configured)."""
    global _warm
    configure(home)
    if os.environ.get("PREFECT_API_URL") or _warm is not None:
        return

    def start() -> None:
        try:
            from prefect.server.api.server import SubprocessASGIServer

            SubprocessASGIServer().start()
        except BaseException as err:  # reported by wait_ready, in the main thread
            _warm_error.append(err)

    _warm = threading.Thread(target=start, name="prefect-warm-up", daemon=True)
    _warm.start()


def wait_ready() -> None:
    """Wait for :func:`warm_up`'s server (Prefect's client would otherwise race its start)."""
    if _warm is not None:
        _warm.join()
    if _warm_error:
        raise _warm_error[0]
    _share_api_url()


def _share_api_url() -> None:
    """Export the API URL in use, so that worker processes (process pool, local Dask cluster) report
    to the same server instead of each starting a temporary one of their own."""
    if os.environ.get("PREFECT_API_URL"):
        return
    from prefect.settings import PREFECT_API_URL

    url = PREFECT_API_URL.value()
    if not url:
        from prefect.server.api.server import SubprocessASGIServer

        server = SubprocessASGIServer()
        url = server.api_url if server.running and server.port else None
    if url:
        os.environ["PREFECT_API_URL"] = url


def run_flow(home: Home, flow: Callable[..., Any], /, **parameters: Any) -> Any:
    """Run a flow for a CLI command: configured, server ready, the flow's own exception re-raised."""
    warm_up(home)
    wait_ready()
    return flow(**parameters)
