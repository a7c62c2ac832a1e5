"""``homerisk serve``'s own Prefect server (API and UI), for as long as ``serve`` runs.

:func:`start` binds 127.0.0.1:PORT here (a taken port is one sentence), runs Prefect's server app
on that socket in a child process of its own session (``python -m flows.prefect_server``), which
stops by itself when ``serve`` is gone (``kill -9`` included) or the data home is deleted, waits
until it answers, and records it in ``$HOME/prefect/server.json`` (``api_url``, ``pid``) until
:func:`stop`; a second ``serve`` on the same home finds the record and refuses.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import uvicorn

from flows.runtime import healthy
from warehouse.errors import UserError

RECORD = "server.json"
LOG = "server.log"


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a zombie (exited, not yet reaped by its parent) is not alive
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def read_record(prefect_home: Path) -> dict | None:
    """The running ``serve``'s server record for this Prefect home, or None."""
    try:
        record = json.loads((Path(prefect_home) / RECORD).read_text())
        if isinstance(record, dict) and isinstance(record.get("pid"), int) and isinstance(record.get("api_url"), str):
            return record if pid_alive(record["pid"]) else None
    except (OSError, ValueError):
        pass
    return None


def _remove_record(prefect_home: Path, pid: int) -> None:
    path = Path(prefect_home) / RECORD
    try:
        if json.loads(path.read_text()).get("pid") == pid:
            path.unlink()
    except (OSError, ValueError, AttributeError):
        pass


def start(prefect_home: Path, port: int, timeout_s: float = 120.0) -> tuple[subprocess.Popen, str]:
    """The server on 127.0.0.1:``port``, recorded; returns its process and API URL once it answers."""
    prefect_home = Path(prefect_home)
    prefect_home.mkdir(parents=True, exist_ok=True)
    existing = read_record(prefect_home)
    if existing:
        raise UserError(f"`homerisk serve` already runs for {prefect_home.parent} (pid {existing['pid']}, "
                        f"{existing['api_url'][:-4]}).")
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        sock.bind(("127.0.0.1", port))
    except OSError as err:
        sock.close()
        raise UserError(f"Port {port} on 127.0.0.1 is not available ({err.strerror or err}); "
                        f"pass --port with a free one.") from None
    sock.listen(128)
    env = dict(os.environ, PREFECT_HOME=str(prefect_home), PREFECT_SERVER_ANALYTICS_ENABLED="false", DO_NOT_TRACK="1",
               PREFECT_UI_ENABLED="1")
    env.pop("PREFECT_API_URL", None)
    argv = [sys.executable, "-m", "flows.prefect_server", "--fd", str(sock.fileno()), "--parent", str(os.getpid()),
            "--prefect-home", str(prefect_home)]
    try:
        with open(prefect_home / LOG, "ab") as log:
            process = subprocess.Popen(argv, env=env, stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                                       pass_fds=(sock.fileno(),), start_new_session=True)
    finally:
        sock.close()
    api_url = f"http://127.0.0.1:{port}/api"
    try:
        _wait_healthy(api_url, process, prefect_home, timeout_s)
    except BaseException:
        stop(process, prefect_home)
        raise
    tmp = prefect_home / f".{RECORD}.{os.getpid()}"
    tmp.write_text(json.dumps({"api_url": api_url, "pid": process.pid}))
    os.replace(tmp, prefect_home / RECORD)
    return process, api_url


def _wait_healthy(api_url: str, process: subprocess.Popen, prefect_home: Path, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if healthy(api_url):
            return
        if process.poll() is not None:
            raise UserError(f"Prefect's server for {prefect_home} exited at start; see {prefect_home / LOG}.")
        time.sleep(0.1)
    raise UserError(f"Prefect's server at {api_url} did not answer within {timeout:.0f} s; the machine may be "
                    f"overloaded (raise PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS).")


def stop(process: subprocess.Popen, prefect_home: Path) -> None:
    """Remove the record; SIGTERM to the server's process group, then SIGKILL after 15 s."""
    _remove_record(prefect_home, process.pid)
    if process.poll() is not None:
        return
    try:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(timeout=15)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    except ProcessLookupError:
        pass


# --- the server process --------------------------------------------------------------------------

def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m flows.prefect_server")
    parser.add_argument("--fd", type=int, required=True)
    parser.add_argument("--parent", type=int, required=True)
    parser.add_argument("--prefect-home", type=Path, required=True)
    args = parser.parse_args(argv)

    server = uvicorn.Server(uvicorn.Config("prefect.server.api.server:create_app", factory=True, log_level="error",
                                           lifespan="on"))

    def watch() -> None:  # stop when serve is gone or the data home deleted
        while not server.should_exit:
            time.sleep(0.5)
            if not pid_alive(args.parent) or not args.prefect_home.is_dir():
                server.should_exit = True

    threading.Thread(target=watch, daemon=True).start()
    try:
        server.run(sockets=[socket.socket(fileno=args.fd)])
    finally:
        _remove_record(args.prefect_home, os.getpid())


if __name__ == "__main__":
    main()
