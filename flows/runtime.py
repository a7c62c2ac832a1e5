"""Running flows offline and cheaply: Prefect's settings, its API server, its console.

This is the one place that configures Prefect. :func:`configure` (called for every CLI command by
``flows.cli.common``) sets the environment before Prefect is imported:

- ``PREFECT_HOME`` inside the data home, analytics off, ``DO_NOT_TRACK=1`` (DESIGN §8);
- Prefect's console logging off for CLI commands (runs are still logged to the Prefect database),
  so that a failure reaches the user as the CLI's one sentence, never as a logged traceback.
  ``HOMERISK_PREFECT_LOGS=1`` shows them.

:func:`warm_up` (work commands) finds the data home's API server or starts it
(:mod:`flows.home_server`: one server per home, shared by all commands on it, stopped when idle;
``homerisk serve``'s when it runs), before Prefect is imported, so the command's own imports
overlap the server's start; :func:`wait_ready` waits for it to answer. A ``PREFECT_API_URL`` you
set is used as is, and checked up front.
"""
from __future__ import annotations

import functools
import os
import sys
import threading
from pathlib import Path
from typing import Any, Callable

from flows import home_server
from warehouse.errors import UserError
from warehouse.home import Home

SERVER_RECORD = home_server.RECORD
_warm: threading.Thread | None = None
_warm_error: list[BaseException] = []
_record: dict | None = None
_prefect_home: Path | None = None
_user_url: str | None = None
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


def startup_timeout() -> float:
    return float(os.environ.get("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "90"))


def prefect_home(home: Home) -> Path:
    """Prefect's home for this data home, created (Prefect makes no parents)."""
    path = Path(os.environ.get("PREFECT_HOME", home.prefect))
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise UserError(f"Cannot create Prefect's folder {path} ({err.strerror or err}); "
                        f"is the data home writable?") from None
    return path


def served_api_url(home: Home) -> str | None:
    """The API URL of the live server recorded for this home (``homerisk serve``'s or the shared one), or None."""
    record = home_server.read_record(Path(os.environ.get("PREFECT_HOME", home.prefect)))
    return record["api_url"] if record else None


def write_server_record(prefect_home: Path, api_url: str, pid: int, owner: str = "serve") -> Path:
    return home_server.write_record(prefect_home, api_url, pid, owner)


def warm_up(home: Home) -> None:
    """Find or start this home's API server (no-op when one is configured); do not wait for it.

    Before Prefect is imported (a CLI command) it uses the home's shared server (:mod:`flows.home_server`)
    and points ``PREFECT_API_URL`` at it; once Prefect is imported (tests, notebooks) it starts
    Prefect's ``SubprocessASGIServer`` in a thread instead.
    """
    global _warm, _record, _prefect_home, _user_url
    configure(home)
    if _warm is not None or _record is not None or _user_url is not None:
        return
    _prefect_home = prefect_home(home)
    if os.environ.get("PREFECT_API_URL"):
        _user_url = os.environ["PREFECT_API_URL"]
        return
    if "prefect" not in sys.modules:
        _record = home_server.find_or_start(_prefect_home, startup_timeout())
        os.environ["PREFECT_API_URL"] = _record["api_url"]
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
    if _record is not None:
        home_server.wait_healthy(_record, _prefect_home, startup_timeout())
    if _user_url is not None:
        if not home_server.healthy(_user_url, timeout=5):
            raise UserError(f"PREFECT_API_URL={_user_url} does not answer (no Prefect API there); "
                            f"unset it to use the data home's own server.")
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
    """Run a flow for a CLI command: configured, server ready, the flow's own exception re-raised.

    When the flow's body completed but Prefect failed to record the end of the run (its database
    could not grow, its server went away), the work is done and published: the result is returned
    with a warning on stderr instead of failing the command.
    """
    warm_up(home)
    wait_ready()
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
