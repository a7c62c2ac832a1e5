"""Run the app with uvicorn: in the foreground until Ctrl-C (the CLI), or in a thread (tests, scripts)."""
from __future__ import annotations

import ipaddress
import secrets
import signal
import socket
import threading
import time
from contextlib import contextmanager
from typing import Callable, Iterator

import uvicorn

from warehouse.errors import UserError

LOOPBACK_NAMES = ("127.0.0.1", "localhost", "::1", "[::1]")


def is_loopback(host: str) -> bool:
    """True for ``127.0.0.0/8``, ``::1`` and ``localhost``."""
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def access(host: str, token: str | None) -> tuple[str | None, tuple[str, ...] | None]:
    """The token to require (one is generated for a non-loopback ``host`` without ``--token``) and the
    Host headers to accept (loopback names only, for a loopback server)."""
    if token is not None and (len(token) < 8 or not token.isprintable() or " " in token):
        raise UserError("--token must be at least 8 printable characters without spaces.")
    if is_loopback(host):
        return token, ("127.0.0.1", "localhost", "[::1]", host)
    return token or secrets.token_urlsafe(18), None


def bind(host: str, port: int) -> socket.socket:
    """A listening socket on ``host:port`` (port 0: a free one), or a :class:`UserError`."""
    family = socket.AF_INET6 if ":" in host.strip("[]") else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    # accepted sockets inherit it: without, each keep-alive answer (headers and body written apart by
    # uvicorn's h11 protocol) waits ~40 ms for the client's delayed ACK (Nagle), measured
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    try:
        sock.bind((host.strip("[]"), port))
    except OSError as err:
        sock.close()
        raise UserError(f"Cannot listen on {host}:{port} ({err.strerror or err}).") from None
    sock.listen(128)
    sock.set_inheritable(True)
    return sock


def url_of(sock: socket.socket, host: str, token: str | None) -> str:
    port = sock.getsockname()[1]
    shown = f"[{host.strip('[]')}]" if ":" in host.strip("[]") else host
    return f"http://{shown}:{port}/" + (f"?token={token}" if token else "")


def _config(app, log_level: str) -> uvicorn.Config:
    return uvicorn.Config(app, log_level=log_level, access_log=False, lifespan="off", timeout_graceful_shutdown=5)


def serve(app, sock: socket.socket, *, on_started: Callable[[], None] | None = None, log_level: str = "warning") -> None:
    """Serve ``app`` on ``sock`` until Ctrl-C or SIGTERM; returns normally after a clean shutdown."""
    server = uvicorn.Server(_config(app, log_level))
    if on_started:
        original = server.startup

        async def startup(sockets=None):
            await original(sockets=sockets)
            if server.started:
                on_started()
        server.startup = startup
    def interrupted(signum, frame):
        raise KeyboardInterrupt

    # uvicorn shuts down cleanly on SIGINT/SIGTERM, then re-raises the signal to the handler it found:
    # make SIGTERM's one an interrupt too, so that both end here and the caller can say where the data are
    previous = signal.signal(signal.SIGTERM, interrupted)
    try:
        server.run(sockets=[sock])
    except KeyboardInterrupt:
        pass
    finally:
        signal.signal(signal.SIGTERM, previous)
        sock.close()


@contextmanager
def running_server(app, host: str = "127.0.0.1", *, token: str | None = None) -> Iterator[str]:
    """``app`` served in a background thread on a free port; yields its URL (tests, scripts)."""
    sock = bind(host, 0)
    server = uvicorn.Server(_config(app, "warning"))
    thread = threading.Thread(target=server.run, kwargs={"sockets": [sock]}, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        if time.monotonic() > deadline or not thread.is_alive():
            raise RuntimeError("the annotation server did not start")
        time.sleep(0.02)
    try:
        yield url_of(sock, host, token)
    finally:
        server.should_exit = True
        thread.join(10)
        sock.close()
