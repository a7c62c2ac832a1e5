"""Run a block with the whole process on one CPU: every existing thread and every thread started
inside (threads inherit the affinity of the thread that starts them) shares one core."""
from __future__ import annotations

import os
from contextlib import contextmanager

HOW = ("the whole process pinned to one CPU (os.sched_setaffinity on every thread): thread pools "
       "keep their size but share one core")


def _threads() -> list[int]:
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        return [0]


@contextmanager
def pinned(cpu: int | None = None):
    """Every thread of this process on ``cpu`` (default: the first this process may use); the
    affinity each had is given back afterwards. A no-op where the OS has no affinity call."""
    if not hasattr(os, "sched_setaffinity"):
        yield
        return
    allowed = os.sched_getaffinity(0)
    target = {min(allowed) if cpu is None else cpu}
    before = {}
    for tid in _threads():
        try:
            before[tid] = os.sched_getaffinity(tid)
            os.sched_setaffinity(tid, target)
        except OSError:          # the thread ended meanwhile
            pass
    try:
        yield
    finally:
        for tid in _threads():   # threads started inside inherited the pin: give them the old set too
            try:
                os.sched_setaffinity(tid, before.get(tid, allowed))
            except OSError:
                pass
