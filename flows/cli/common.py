"""What every command shares: ``--home``, ``--json``, one-sentence errors, progress bars."""
from __future__ import annotations

import functools
import json
import os
import sys
from contextlib import contextmanager
from typing import Any, Callable

import click

from warehouse.errors import UserError
from warehouse.home import Home


def _offline_prefect(home: Home) -> None:
    """Prefect runs offline with its database inside the data home (DESIGN §8)."""
    os.environ.setdefault("PREFECT_HOME", str(home.prefect))
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("DO_NOT_TRACK", "1")


def command_options(reports: bool = True) -> Callable:
    """Add ``--home`` (and ``--json``) to a command; pass ``home: Home`` and ``as_json: bool``.

    A :class:`UserError` (or a click usage error) becomes one sentence on stderr and exit 1.
    """

    def decorate(func: Callable) -> Callable:
        @functools.wraps(func)
        def wrapper(*args, home: str | None, as_json: bool = False, **kwargs):
            resolved = Home.resolve(home)
            _offline_prefect(resolved)
            try:
                return func(*args, home=resolved, as_json=as_json, **kwargs)
            except UserError as err:
                fail(str(err))
            except KeyboardInterrupt:
                fail("Interrupted; nothing half-written was left behind.", code=130)

        wrapper = click.option(
            "--home", type=click.Path(file_okay=False), default=None, envvar=None,
            help="Data home (default: $HOMERISK_HOME, else ./var).",
        )(wrapper)
        if reports:
            wrapper = click.option("--json", "as_json", is_flag=True, help="Print exactly one JSON object on stdout.")(wrapper)
        return wrapper

    return decorate


def fail(message: str, code: int = 1) -> None:
    """Print one sentence to stderr and exit non-zero."""
    message = message.strip()
    if message and message[-1] not in ".!?":
        message += "."
    click.echo(f"homerisk: {message}", err=True)
    sys.exit(code)


def emit(payload: dict[str, Any], as_json: bool, human: Callable[[dict[str, Any]], str] | None = None) -> None:
    """Print the result: one JSON object with ``--json``, else the human rendering."""
    if as_json:
        click.echo(json.dumps(payload, default=str, ensure_ascii=False))
    else:
        click.echo(human(payload) if human else json.dumps(payload, indent=2, default=str, ensure_ascii=False))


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
    from rich.console import Console

    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task(description, total=total)
        yield lambda n=1: bar.advance(task, n)
