"""``homerisk serve``'s own Prefect server (API and UI), for as long as ``serve`` runs.

:func:`start` binds 127.0.0.1:PORT here (a taken port is one sentence), runs Prefect's server app
on that socket in a child process of its own session (``python -m flows.prefect_server``), which
stops by itself when ``serve`` is gone (``kill -9`` included) or the data home is deleted, waits
until it answers, and records it in ``$HOME/prefect/server.json`` (``api_url``, ``pid``) until
:func:`stop`. A record counts only while its pid is this home's server (its command line says so):
a second ``serve`` beside a live one refuses; a record naming a dead pid, a pid reused by another
process, or no valid record at all is replaced, and a server whose ``serve`` was killed is stopped
first. Work commands never read the record.
"""
from __future__ import annotations

import argparse
import json
import math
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
    """This Prefect home's server record while the server it names runs, with ``serve_pid`` (the
    ``serve`` that started it, None where it cannot be told); None for a missing, garbled or stale
    record (a dead pid, or a pid that is now another process)."""
    try:
        record = json.loads((Path(prefect_home) / RECORD).read_text())
    except (OSError, ValueError):
        return None
    if not (isinstance(record, dict) and isinstance(record.get("pid"), int) and isinstance(record.get("api_url"), str)):
        return None
    if not pid_alive(record["pid"]):
        return None
    argv = _command_line(record["pid"])
    if argv is None:                       # no /proc: a live pid is taken to be the server
        return {**record, "serve_pid": None}
    options = dict(zip(argv, argv[1:]))
    if "flows.prefect_server" not in argv or options.get("--prefect-home") != str(prefect_home):
        return None
    parent = options.get("--parent", "")
    return {**record, "serve_pid": int(parent) if parent.isdigit() else None}


def _command_line(pid: int) -> list[str] | None:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace").split("\0")
    except FileNotFoundError:
        return [] if Path("/proc/self/cmdline").exists() else None   # gone since: no server
    except OSError:
        return None


def _retire(pid: int, grace_s: float = 10.0) -> None:
    """Stop a server whose ``serve`` is gone (it stops by itself within a second or two): SIGTERM
    to its process group, SIGKILL after ``grace_s``."""
    try:
        os.killpg(pid, signal.SIGTERM)
    except (ProcessLookupError, PermissionError):
        return
    deadline = time.monotonic() + grace_s
    while pid_alive(pid):
        if time.monotonic() > deadline:
            try:
                os.killpg(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            deadline = math.inf
        time.sleep(0.05)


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
    if existing and (existing["serve_pid"] is None or pid_alive(existing["serve_pid"])):
        raise UserError(f"`homerisk serve` already runs for {prefect_home.parent} (pid "
                        f"{existing['serve_pid'] or existing['pid']}, {existing['api_url'][:-4]}).")
    if existing:                           # its serve was killed (kill -9): it is ours, and on its way out
        _retire(existing["pid"])
    if (prefect_home / RECORD).is_dir():
        raise UserError(f"{prefect_home / RECORD} is a folder, where `homerisk serve` keeps its server's record; "
                        f"move it aside.")
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)   # the last server's closed connections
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
