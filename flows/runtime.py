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

import atexit
import json
import os
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any, Callable

from warehouse.errors import UserError
from warehouse.home import Home

SERVER_RECORD = "server.json"
_warm: threading.Thread | None = None
_warm_error: list[BaseException] = []
_process: subprocess.Popen | None = None
_process_url: str | None = None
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
    """Start a temporary API server for this process in the background (no-op when one is configured).

    Before Prefect is imported (a CLI command) it launches Prefect's own server app under uvicorn,
    as Prefect's temporary server does, and points ``PREFECT_API_URL`` at it, so the command never
    imports Prefect's server stack (~4 s of CPU on this machine); once Prefect is imported (tests,
    notebooks) it starts Prefect's ``SubprocessASGIServer`` in a thread instead.
    """
    global _warm
    configure(home)
    if os.environ.get("PREFECT_API_URL") or _warm is not None or _process is not None:
        return
    if "prefect" not in sys.modules:
        _launch()
        return

    def start() -> None:
        try:
            from prefect.server.api.server import SubprocessASGIServer

            SubprocessASGIServer().start()
        except BaseException as err:  # reported by wait_ready, in the main thread
            _warm_error.append(err)

    _warm = threading.Thread(target=start, name="prefect-warm-up", daemon=True)
    _warm.start()


def _launch() -> None:
    """Prefect's server app on a free 127.0.0.1 port, in a child process stopped at exit."""
    global _process, _process_url
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    env = dict(os.environ, PREFECT_UI_ENABLED="0", PREFECT__SERVER_EPHEMERAL="1", PREFECT__SERVER_FINAL="1")
    env.pop("PREFECT_API_URL", None)
    _process = subprocess.Popen(
        [sys.executable, "-m", "uvicorn", "--factory", "prefect.server.api.server:create_app", "--host", "127.0.0.1",
         "--port", str(port), "--log-level", "error", "--lifespan", "on"],
        env=env, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _process_url = f"http://127.0.0.1:{port}/api"
    os.environ["PREFECT_API_URL"] = _process_url
    atexit.register(_stop_process)


def _stop_process() -> None:
    """SIGTERM: the server finishes recording what it received and exits on its own; the command
    does not wait for that (it would add about a second to every command)."""
    global _process
    if _process is not None and _process.poll() is None:
        _process.terminate()
    _process = None


def _wait_launched(timeout_s: float, retries: int = 1) -> None:
    """Wait until the launched server answers; relaunch once on a fresh port if it exited (a port race)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if _process.poll() is not None:
            detail = (_process.stderr.read() or b"").decode(errors="replace").strip().splitlines()
            if retries > 0:
                _launch()
                return _wait_launched(max(1.0, deadline - time.monotonic()), retries - 1)
            raise UserError(f"Prefect's local API server exited at start (code {_process.returncode}"
                            f"{': ' + detail[-1] if detail else ''}); see docs/orchestration.md.")
        try:
            with urllib.request.urlopen(f"{_process_url}/health", timeout=1) as response:
                if response.status == 200:
                    return
        except OSError:
            pass
        time.sleep(0.1)
    _stop_process()
    raise UserError(f"Prefect's local API server did not answer within {timeout_s:.0f} s; the machine may be "
                    f"overloaded (raise PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS) or run `homerisk serve`.")


def wait_ready() -> None:
    """Wait for :func:`warm_up`'s server (Prefect's client would otherwise race its start)."""
    if _process is not None:
        _wait_launched(float(os.environ.get("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "90")))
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
