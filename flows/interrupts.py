"""Ctrl-C and SIGTERM for CLI commands: one sentence, exit 130 / 143, within two seconds.

:func:`install` (called by ``homerisk``'s ``main``) sets Python handlers for SIGINT and SIGTERM that
raise :class:`Interrupted` in the main thread (except during an import), and a wake-up socket (``signal.set_wakeup_fd``)
read by a watcher thread, which learns of the signal at once even while the main thread is inside
C code. The watcher interrupts the open DuckDB queries (``con.interrupt()``), sends SIGTERM to the
command's worker processes (its children in its own session; ``serve``'s Prefect server has a
session of its own and is stopped by ``serve``), and gives the main
thread :data:`GRACE_S` to unwind (writers remove their staging folders on the way); then it prints
the sentence and ends the process with :func:`finish`, whatever is still running (a thread pool,
Prefect's API calls). Everything published is published by rename, so nothing is half-written;
staging left by a hard end is removed by :mod:`flows.hygiene` on a later command.
"""
from __future__ import annotations

import os
import signal
import socket
import sys
import threading
import time
from contextlib import contextmanager

MESSAGE = "interrupted; nothing half-written was left behind"
CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}
GRACE_S = 0.5
#: Seconds the main thread gets to unwind after a signal (``serve`` takes longer to stop its server).
grace_s = GRACE_S
_received: list[int] = []
_finish_lock = threading.Lock()
_installed = False
_starting = False        # between the CLI's first line and its command: a signal ends the process at once


class Interrupted(KeyboardInterrupt):
    """Raised in the main thread by SIGINT or SIGTERM."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def received() -> int | None:
    """The first signal received, or None."""
    return _received[0] if _received else None


@contextmanager
def serving(grace: float = 20.0):
    """For a command that runs until stopped (``serve``, ``annotate``): SIGINT / SIGTERM is its normal stop.

    Inside the block the main thread gets ``grace`` seconds to shut down cleanly; after it, the
    signal is forgotten, so the command ends with its own output and exit 0.
    """
    global grace_s
    previous, grace_s = grace_s, grace
    try:
        yield
    finally:
        clear()
        grace_s = previous


def clear() -> None:
    """The signal was the expected way to stop (``serve``): exit normally."""
    _received.clear()


def exit_code(signum: int | None = None) -> int:
    signum = signum or received() or signal.SIGINT
    return CODES.get(signum, 128 + signum)


def _handler(signum, frame):
    if not _received:
        _received.append(signum)
    if _starting:          # start-up: nothing is written yet, so end now, whatever is being imported
        finish(exit_code(signum))
    if _importing(frame):  # an exception raised into a module's import (a C extension's init) can abort
        return             # the interpreter; the watcher ends the process after the grace time instead
    raise Interrupted(signum)


def _importing(frame) -> bool:
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def starting() -> None:
    """The CLI's first line (``flows.entry``, ``flows.cli.main``): :func:`install`, and until :func:`started`
    a signal ends the process at once with the sentence (Ctrl-C during start-up: one line, exit 130)."""
    global _starting
    install()
    _starting = _installed


def started() -> None:
    """The command is about to run: from now on signals unwind it as :func:`install` describes."""
    global _starting
    _starting = False


def done() -> None:
    """The command has ended (its output written, its exit code chosen): SIGINT and SIGTERM are
    ignored from now on. The interpreter's shutdown puts back their default action before the
    libraries' own teardown, so a signal there (tens of ms after the output) killed a finished
    command with -15 / -2 instead of its exit code."""
    if _installed and threading.current_thread() is threading.main_thread():
        for signum in CODES:
            signal.signal(signum, signal.SIG_IGN)


def install() -> None:
    """Handle SIGINT and SIGTERM as described above (main thread only; once)."""
    global _installed
    if _installed or threading.current_thread() is not threading.main_thread():
        return
    reader, writer = socket.socketpair()
    writer.setblocking(False)
    signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
    for signum in CODES:
        signal.signal(signum, _handler)
    threading.Thread(target=_watch, args=(reader, writer), name="homerisk-signals", daemon=True).start()
    _installed = True


def _watch(reader: socket.socket, writer: socket.socket) -> None:
    while True:
        data = reader.recv(16)
        signums = [s for s in data if s in CODES]
        if signums:
            break
    if not _received:
        _received.append(signums[0])
    stop_work()
    time.sleep(grace_s)
    finish()


def stop_work() -> None:
    """Interrupt DuckDB queries and stop this command's worker processes."""
    db = sys.modules.get("warehouse.db")
    if db is not None and hasattr(db, "interrupt_all"):
        db.interrupt_all()
    for pid in _worker_children():
        try:
            os.kill(pid, signal.SIGTERM)
        except OSError:
            pass


def _worker_children() -> list[int]:
    """Children of this process in its own session (not ``serve``'s server, which has its own)."""
    me, session = os.getpid(), os.getsid(0)
    found = []
    try:
        entries = os.listdir("/proc")
    except OSError:
        return found
    for entry in entries:
        if not entry.isdigit():
            continue
        try:
            fields = open(f"/proc/{entry}/stat").read().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[1]) == me and int(fields[3]) == session:  # ppid, session
            found.append(int(entry))
    return found


def finish(code: int | None = None) -> None:
    """Print the sentence and end the process now (no interpreter shutdown: it would wait for threads).

    Without :func:`install` (a command run in-process, e.g. by click's ``CliRunner``) it raises
    ``SystemExit`` instead, after the same sentence."""
    if not _installed:
        sys.stderr.write(f"homerisk: {MESSAGE}.\n")
        raise SystemExit(code if code is not None else exit_code())
    with _finish_lock:
        try:
            sys.stdout.flush()
        except Exception:
            pass
        try:
            sys.stderr.write(f"homerisk: {MESSAGE}.\n")
            sys.stderr.flush()
        except Exception:
            pass
        os._exit(code if code is not None else exit_code())
