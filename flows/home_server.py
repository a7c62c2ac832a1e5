"""One Prefect API server per data home, shared by every command on it and stopped when idle.

Why: each command used to start its own server over the same ``$HOME/prefect`` SQLite database.
Two starting at once ran Prefect's migrations concurrently; one died (``duplicate column name``),
was relaunched on a new port after Prefect had already been imported with the old one, and the
flow failed with ``RuntimeError: Failed to reach API``. Now:

- ``$HOME/prefect/server.json`` records the home's server (``api_url``, ``pid``, ``owner``):
  ``"command"`` for the shared one started here, ``"serve"`` for ``homerisk serve``'s.
- ``$HOME/prefect/server.start.lock`` serialises starts: the first command that finds no live
  server binds a socket, launches the server on it (so the URL is valid before the server has
  started, and no port can be lost to a race) and writes the record; the others find the record
  and wait for the same server to answer.
- ``$HOME/prefect/server.lease``: every command holds a shared ``flock`` on it while it runs
  (the kernel drops it when the process dies, ``kill -9`` included). The shared server's
  watchdog (in the server process, ``python -m flows.home_server``) takes it exclusively when no
  command holds it; after ``HOMERISK_PREFECT_IDLE_S`` seconds (default 60) without a holder it
  removes its record and exits. It also exits when the data home is deleted.
"""
from __future__ import annotations

import argparse
import fcntl
import json
import os
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

RECORD = "server.json"
START_LOCK = "server.start.lock"
LEASE = "server.lease"
LOG = "server.log"
DEFAULT_IDLE_S = 60.0

_lease_fd: int | None = None


def healthy(api_url: str, timeout: float = 1.0) -> bool:
    """Whether a Prefect API answers its health check."""
    try:
        with urllib.request.urlopen(f"{api_url}/health", timeout=timeout) as response:
            return response.status == 200
    except (OSError, ValueError):
        return False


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
    """The home's server record when its process is alive, else None."""
    try:
        record = json.loads((prefect_home / RECORD).read_text())
        if isinstance(record, dict) and isinstance(record.get("pid"), int) and isinstance(record.get("api_url"), str):
            return record if pid_alive(record["pid"]) else None
    except (OSError, ValueError):
        pass
    return None


def write_record(prefect_home: Path, api_url: str, pid: int, owner: str) -> Path:
    """Write ``server.json`` atomically."""
    prefect_home.mkdir(parents=True, exist_ok=True)
    path = prefect_home / RECORD
    tmp = path.with_name(f".{RECORD}.{os.getpid()}")
    tmp.write_text(json.dumps({"api_url": api_url, "pid": pid, "owner": owner}))
    os.replace(tmp, path)
    return path


def remove_record(prefect_home: Path, pid: int) -> None:
    """Remove ``server.json`` if it still names ``pid``."""
    path = prefect_home / RECORD
    try:
        if json.loads(path.read_text()).get("pid") == pid:
            path.unlink()
    except (OSError, ValueError, AttributeError):
        pass


def hold_lease(prefect_home: Path) -> None:
    """Hold this process's share of the lease (until it exits) so the shared server stays up."""
    global _lease_fd
    if _lease_fd is not None:
        return
    prefect_home.mkdir(parents=True, exist_ok=True)
    fd = os.open(prefect_home / LEASE, os.O_RDWR | os.O_CREAT, 0o644)
    fcntl.flock(fd, fcntl.LOCK_SH)  # waits only while an idle server is shutting down
    _lease_fd = fd


def start_lock(prefect_home: Path, timeout: float):
    from filelock import FileLock

    prefect_home.mkdir(parents=True, exist_ok=True)
    return FileLock(str(prefect_home / START_LOCK), timeout=timeout)


def server_env(prefect_home: Path, **extra: str) -> dict[str, str]:
    env = dict(os.environ, PREFECT_HOME=str(prefect_home), PREFECT_SERVER_ANALYTICS_ENABLED="false", DO_NOT_TRACK="1",
               **extra)
    env.pop("PREFECT_API_URL", None)
    return env


def find_or_start(prefect_home: Path, timeout: float) -> dict:
    """The live record of the home's server, starting the shared one if there is none (not waiting for it)."""
    from filelock import Timeout

    hold_lease(prefect_home)
    record = read_record(prefect_home)
    if record:
        return record
    try:
        with start_lock(prefect_home, timeout):
            return read_record(prefect_home) or launch(prefect_home)
    except Timeout:
        from warehouse.errors import UserError

        raise UserError(f"Another command has held {prefect_home / START_LOCK} for {timeout:.0f} s while "
                        f"starting Prefect's server; try again, or run `homerisk serve`.") from None


def bind(port: int = 0) -> socket.socket:
    """A listening socket on 127.0.0.1:``port`` (0: a free one); one sentence when the port is taken."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        sock.bind(("127.0.0.1", port))
    except OSError as err:
        sock.close()
        from warehouse.errors import UserError

        raise UserError(f"Port {port} on 127.0.0.1 is not available ({err.strerror or err}); "
                        f"pass --port with a free one.") from None
    sock.listen(128)
    return sock


def spawn(prefect_home: Path, sock: socket.socket, *, idle_s: float | None = None, parent: int | None = None,
          ui: bool = False) -> subprocess.Popen:
    """Run Prefect's server app on ``sock`` in its own session (a terminal's Ctrl-C to the command's group
    spares it); it stops itself after ``idle_s`` idle seconds, or when process ``parent`` is gone."""
    extra = {"PREFECT_UI_ENABLED": "1"} if ui else {"PREFECT_UI_ENABLED": "0", "PREFECT__SERVER_EPHEMERAL": "1",
                                                      "PREFECT__SERVER_FINAL": "1"}
    argv = [sys.executable, "-m", "flows.home_server", "--fd", str(sock.fileno()), "--prefect-home", str(prefect_home)]
    if idle_s is not None:
        argv += ["--idle", str(idle_s)]
    if parent is not None:
        argv += ["--parent", str(parent)]
    with open(prefect_home / LOG, "ab") as log:
        return subprocess.Popen(argv, env=server_env(prefect_home, **extra), stdin=subprocess.DEVNULL, stdout=log,
                                stderr=log, pass_fds=(sock.fileno(),), start_new_session=True)


def idle_seconds() -> float:
    return float(os.environ.get("HOMERISK_PREFECT_IDLE_S", DEFAULT_IDLE_S))


def launch(prefect_home: Path) -> dict:
    """Start the shared server on a socket bound here; returns its record (written)."""
    sock = bind()
    try:
        process = spawn(prefect_home, sock, idle_s=idle_seconds())
        api_url = f"http://127.0.0.1:{sock.getsockname()[1]}/api"
    finally:
        sock.close()
    write_record(prefect_home, api_url, process.pid, "command")
    return {"api_url": api_url, "pid": process.pid, "owner": "command"}


def wait_healthy(record: dict, prefect_home: Path, timeout: float) -> None:
    """Wait until the recorded server answers; one sentence if it died or stayed silent."""
    from warehouse.errors import UserError

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if healthy(record["api_url"]):
            return
        if not pid_alive(record["pid"]):
            tail = _log_tail(prefect_home)
            raise UserError(f"Prefect's API server for {prefect_home} exited at start{': ' + tail if tail else ''}; "
                            f"see {prefect_home / LOG}.")
        time.sleep(0.1)
    raise UserError(f"Prefect's API server at {record['api_url']} did not answer within {timeout:.0f} s; the machine "
                    f"may be overloaded (raise PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS) or run `homerisk serve`.")


def _log_tail(prefect_home: Path) -> str:
    try:
        lines = [x for x in (prefect_home / LOG).read_text(errors="replace").splitlines() if x.strip()]
        return lines[-1].strip()[-300:] if lines else ""
    except OSError:
        return ""


# --- the server process --------------------------------------------------------------------------

def _watch(server, prefect_home: Path, idle_s: float | None, parent: int | None) -> None:
    """Stop ``server`` once no command has held the lease for ``idle_s`` seconds, when process
    ``parent`` is gone, or when the data home is deleted."""
    fd = os.open(prefect_home / LEASE, os.O_RDWR | os.O_CREAT, 0o644)
    last_busy = time.monotonic()
    while not server.should_exit:
        time.sleep(0.5)
        if not prefect_home.is_dir() or (parent is not None and not pid_alive(parent)):
            server.should_exit = True
            return
        if idle_s is None:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            last_busy = time.monotonic()
            continue
        if time.monotonic() - last_busy >= idle_s:
            remove_record(prefect_home, os.getpid())  # kept exclusive until exit: no command can pick us now
            server.should_exit = True
            return
        fcntl.flock(fd, fcntl.LOCK_UN)


def serve_main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m flows.home_server")
    parser.add_argument("--fd", type=int, required=True)
    parser.add_argument("--prefect-home", type=Path, required=True)
    parser.add_argument("--idle", type=float, default=None)
    parser.add_argument("--parent", type=int, default=None)
    args = parser.parse_args(argv)
    import uvicorn

    sock = socket.socket(fileno=args.fd)
    config = uvicorn.Config("prefect.server.api.server:create_app", factory=True, log_level="error", lifespan="on")
    server = uvicorn.Server(config)
    threading.Thread(target=_watch, args=(server, args.prefect_home, args.idle, args.parent), daemon=True).start()
    try:
        server.run(sockets=[sock])
    finally:
        remove_record(args.prefect_home, os.getpid())


if __name__ == "__main__":
    serve_main()
