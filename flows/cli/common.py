"""What every command shares: ``--home``, ``--json``, one-sentence errors, progress bars."""
from __future__ import annotations

import csv
import errno
import functools
import json
import math
import os
import re
import sys
from contextlib import contextmanager
from typing import Any, Callable

import click

from flows import hygiene, interrupts, runtime
from warehouse.errors import UserError
from warehouse.home import Home
from warehouse.text import printable, printable_json


def check_environment() -> None:
    """Refuse bad settings up front, in one sentence (instead of failing later, or at import)."""
    from warehouse.db import lock_timeout_s  # lazy: keeps '--help' from loading duckdb (~0.1 s)

    lock_timeout_s()
    memory = os.environ.get("HOMERISK_DUCKDB_MEMORY")
    if memory is not None and _bytes(memory) < MIN_DUCKDB_MEMORY:
        raise UserError(f"HOMERISK_DUCKDB_MEMORY={memory!r} is not a memory size of at least 64MB (e.g. 512MB, 2GB).")
    for name, minimum in (("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", 1.0),):
        text = os.environ.get(name)
        if text is None:
            continue
        try:
            ok = math.isfinite(float(text)) and float(text) >= minimum
        except ValueError:
            ok = False
        if not ok:
            raise UserError(f"{name}={text!r} is not a number of seconds (at least {minimum:g}).")
    url = os.environ.get("PREFECT_API_URL")
    if url and not re.match(r"^https?://[^/\s]+", url):
        raise UserError(f"PREFECT_API_URL={url!r} is not an http(s) address; unset it to run commands without Prefect.")


MIN_DUCKDB_MEMORY = 64 * 2**20
_UNITS = {"": 1, "b": 1, "kb": 10**3, "mb": 10**6, "gb": 10**9, "tb": 10**12,
          "kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40}


def _bytes(text: str) -> float:
    match = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([a-zA-Z]*)\s*", text)
    if not match or match.group(2).lower() not in _UNITS:
        return -1.0
    return float(match.group(1)) * _UNITS[match.group(2).lower()]


def resolve_home(home: str | None) -> Home:
    """``--home`` / ``$HOMERISK_HOME`` / ``./var``, refused in one sentence when it is not a folder."""
    resolved = Home.resolve(home)
    if resolved.root.exists() and not resolved.root.is_dir():
        origin = "--home" if home else ("HOMERISK_HOME" if os.environ.get("HOMERISK_HOME") else "the data home")
        raise UserError(f"{origin} {resolved.root} is a file, not a folder; point it at a folder (it is created if absent).")
    return resolved


def describe_error(err: BaseException, home: Home | None = None) -> str:
    """One sentence for an error the core did not turn into a ``UserError``, naming the file or value
    (``home``: a query that met a damaged block of its warehouse says so, and how to recover)."""
    if isinstance(err, MemoryError):
        return "Out of memory; the input is too large for this machine (try a smaller input or more memory)"
    if isinstance(err, RecursionError):
        return (f"An input nests arrays or tables deeper than Python's limit of {sys.getrecursionlimit():,} levels "
                "and cannot be read")
    if isinstance(err, OSError):
        where = f" {err.filename}" if err.filename else ""
        reason = err.strerror or str(err) or type(err).__name__
        if err.errno == errno.ENOSPC:
            return f"No space left on the disk while writing{where}; free some space and run the command again"
        if err.errno in (errno.EROFS, errno.EACCES, errno.EPERM):
            return f"Cannot write{where} ({reason}); is the data home writable?"
        if err.errno == errno.EDQUOT or err.errno == errno.EFBIG:
            return f"A size limit was reached while writing{where} ({reason})"
        return f"{reason}:{where}" if where else reason

    if isinstance(err, csv.Error):
        return f"A CSV file could not be read ({err})"
    duckdb = sys.modules.get("duckdb")
    if duckdb is not None and isinstance(err, duckdb.Error):
        first = (str(err).strip().splitlines() or [type(err).__name__])[0]
        if "out of memory" in first.lower():
            return f"DuckDB ran out of memory ({first}); raise HOMERISK_DUCKDB_MEMORY"
        if "no space left" in first.lower() or "disk is full" in first.lower():
            return f"No space left on the disk ({first}); free some space and run the command again"
        if home is not None and any(word in first.lower() for word in ("corrupt", "checksum")):
            from warehouse.db import open_error  # lazy: only after a DuckDB error ('--help' loads no duckdb)

            return str(open_error(home.warehouse, err))
        return f"The database query failed ({first})"
    if isinstance(err, ValueError):
        return f"Invalid value: {(str(err).strip().splitlines() or [type(err).__name__])[0]}"
    first = (str(err).strip().splitlines() or [""])[0]
    return f"Unexpected error {type(err).__name__}{': ' + first if first else ''} (HOMERISK_DEBUG=1 shows the traceback)"


def command_options(reports: bool = True, own_home: str | None = None) -> Callable:
    """Add ``--home`` (and ``--json``) to a command; pass ``home: Home`` and ``as_json: bool``.

    ``own_home``: a command with a data home of its own (the demo's ``var/demo``): ``--home``, else
    that folder, never ``$HOMERISK_HOME`` (a home of real work).

    The CLI boundary: a :class:`UserError` (or a click usage error) becomes one sentence on stderr
    and exit 1; so does any ``OSError``, ``duckdb.Error``, ``csv.Error``, ``ValueError`` or
    ``MemoryError`` (:func:`describe_error`), and SIGINT / SIGTERM end it with
    ``interrupted; nothing half-written`` and exit 130 / 143 (:mod:`flows.interrupts`).
    """

    def decorate(func: Callable) -> Callable:
        @functools.wraps(func)
        def wrapper(*args, home: str | None, as_json: bool = False, **kwargs):
            resolved = None
            try:
                check_environment()
                resolved = resolve_home(home or own_home)
                runtime.configure(resolved)
                hygiene.hold_home(resolved)
                result = func(*args, home=resolved, as_json=as_json, **kwargs)
            except UserError as err:
                _interrupted_exit()
                fail(str(err))
            except KeyboardInterrupt:
                interrupts.finish(interrupts.exit_code())
            except (click.exceptions.Exit, click.ClickException):
                raise
            except Exception as err:  # noqa: BLE001 — the boundary: one sentence, never a traceback
                _interrupted_exit()
                if os.environ.get("HOMERISK_DEBUG"):
                    raise
                fail(describe_error(err, resolved))
            _interrupted_exit()
            return result

        wrapper = click.option(
            "--home", type=click.Path(), default=None, envvar=None,
            help=(f"Data home (default: ./{own_home}, whatever $HOMERISK_HOME says)." if own_home
                  else "Data home (default: $HOMERISK_HOME, else ./var)."),
        )(wrapper)
        if reports:
            wrapper = click.option("--json", "as_json", is_flag=True, help="Print exactly one JSON object on stdout.")(wrapper)
        return wrapper

    return decorate


def _interrupted_exit() -> None:
    """After a signal, whatever unwound the command ends it as an interrupt."""
    if interrupts.received():
        interrupts.finish(interrupts.exit_code())


def fail(message: str, code: int = 1) -> None:
    """Print one sentence to stderr and exit non-zero."""
    message = message.strip()
    if message and message[-1] not in ".!?":
        message += "."
    click.echo(f"homerisk: {printable(message)}", err=True)
    sys.exit(code)


def emit(payload: dict[str, Any], as_json: bool, human: Callable[[dict[str, Any]], str] | None = None) -> None:
    """Print the result: one JSON object with ``--json``, else the human rendering; names from data
    never control the terminal (:mod:`warehouse.text`)."""
    if as_json:
        click.echo(printable_json(json.dumps(payload, default=str, ensure_ascii=False)))
    else:
        click.echo(printable(human(payload)) if human else printable_json(json.dumps(payload, indent=2, default=str, ensure_ascii=False)))


def show_progress(as_json: bool) -> bool:
    """Progress bars only on a terminal and never with ``--json``."""
    return not as_json and sys.stderr.isatty()


@contextmanager
def progress(as_json: bool, description: str, total: float | None = None):
    """A rich progress bar on stderr, or a no-op; yields ``advance(n=1)``."""
    if not show_progress(as_json):
        yield lambda n=1: None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.console import Console  # lazy: rich (~0.1 s) only on a terminal

    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task(description, total=total)
        yield lambda n=1: bar.advance(task, n)
