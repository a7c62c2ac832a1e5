"""Process hygiene on a data home: stale staging is removed, worker processes die with their parent.

- Every command (and every served ``rebuild`` run) holds a shared ``flock`` on ``$HOME/.in-use.lock``
  for its lifetime (the kernel drops it when the process dies, ``kill -9`` included). A process that
  can take it *exclusively* knows that no other process is working on the home, so every
  ``scores/.staging-*``, ``scores/.chunks-*``, ``reports/.<V>.*`` and ``.warehouse.duckdb.scratch-*``
  staging folder is stale (left by a killed writer) and is removed; then it keeps its shared hold like the others. Report
  backups ``reports/.<V>.old`` are left alone (restoring them is the report writer's business).
- :func:`die_with_parent` is the initializer of ``--runner processes`` workers: a thread that ends
  the worker as soon as its parent is gone, so a killed command leaves no orphans.
"""
from __future__ import annotations

import fcntl
import os
import shutil
import threading
import time
from pathlib import Path

from warehouse.home import SCRATCH_SUFFIX, Home

IN_USE = ".in-use.lock"
_held: dict[Path, int] = {}


def stale_staging(home: Home) -> list[Path]:
    """Staging folders of writers on ``home`` (only safe to remove while no process works on it)."""
    found: list[Path] = []
    scratch = f".{home.warehouse.name}{SCRATCH_SUFFIX}*"     # an ingest's scratch catalog (warehouse.db.scratch)
    for pattern, folder in ((".staging-*", home.scores), (".chunks-*", home.scores), (".*.*", home.reports),
                            (scratch, home.root)):
        try:
            found += [p for p in folder.glob(pattern) if p.is_dir() and not p.name.endswith(".old")]
        except OSError:
            continue
    return sorted(found)


def hold_home(home: Home) -> list[Path]:
    """Hold a share of ``$HOME/.in-use.lock`` until exit; first, if no one else holds it, remove stale
    staging. Returns the folders removed. Does nothing on a home that does not exist or is read-only."""
    root = home.root
    if root in _held:
        return []
    try:
        fd = os.open(root / IN_USE, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError:
        return []
    removed: list[Path] = []
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        pass
    else:
        for path in stale_staging(home):
            shutil.rmtree(path, ignore_errors=True)
            if not path.exists():
                removed.append(path)
    fcntl.flock(fd, fcntl.LOCK_SH)
    _held[root] = fd
    return removed


def release_home(home: Home) -> None:
    fd = _held.pop(home.root, None)
    if fd is not None:
        os.close(fd)


def die_with_parent(poll_s: float = 0.5) -> None:
    """Start a daemon thread that ends this (worker) process as soon as its parent process is gone."""
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(poll_s)
        os._exit(143)

    threading.Thread(target=watch, name="die-with-parent", daemon=True).start()
