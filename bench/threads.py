"""Which threads of this process did work during a call: per-thread CPU clock ticks from
``/proc/self/task``, sampled by a watcher thread while the call runs.

A thread counts as used when its user + system ticks grew while it was seen (one tick is
``1 / SC_CLK_TCK`` s, 10 ms on Linux); threads that a call starts and ends (DuckDB's pool lives
as long as its connection) are seen by the watcher, which looks every :data:`PERIOD` seconds,
so a thread that lived and worked less than that may be missed. The watcher itself is not
counted, and its own CPU (a directory listing per period, about 0.04 s per second of wall with
DuckDB's threads alive) is :attr:`Watcher.own_cpu_s`, which ``bench.timing.time_once`` takes
out of a call's CPU time: otherwise the side with the longest wall would pay the most for being
watched. Where ``/proc`` is absent every count is 0.
"""
from __future__ import annotations

import os
import threading
import time
from pathlib import Path

TASKS = Path("/proc/self/task")
PERIOD = 0.02


def snapshot(skip: int | None = None) -> dict[int, int]:
    """``{thread id: user + system ticks}`` of every live thread of this process (but ``skip``)."""
    out: dict[int, int] = {}
    try:
        tids = os.listdir(TASKS)
    except OSError:
        return out
    for tid in tids:
        if int(tid) == skip:
            continue
        try:
            stat = (TASKS / tid / "stat").read_text()
        except OSError:           # the thread ended meanwhile
            continue
        fields = stat.rsplit(")", 1)[1].split()   # after "(comm)": state is field 3, utime 14, stime 15
        out[int(tid)] = int(fields[11]) + int(fields[12])
    return out


class Watcher:
    """``with Watcher() as w: call()`` then ``w.busy``: the threads that gained ticks meanwhile."""

    def __init__(self, period: float = PERIOD):
        self.period = period
        self._first: dict[int, int] = {}
        self._last: dict[int, int] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)
        self._own: int | None = None
        self.own_cpu_s = 0.0           # the watcher thread's CPU seconds while it watched

    def _look(self) -> None:
        now = snapshot(self._own)
        for tid, ticks in now.items():
            self._first.setdefault(tid, 0 if self._started else ticks)   # born during the call: from 0
            self._last[tid] = ticks

    def _watch(self) -> None:
        self._own = threading.get_native_id()
        start = time.thread_time()
        while not self._stop.wait(self.period):
            self._look()
        self.own_cpu_s = time.thread_time() - start

    def __enter__(self) -> "Watcher":
        self._started = False
        self._own = None
        self._look()                   # the threads alive before the call, at their ticks then
        self._started = True
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self._look()

    @property
    def busy(self) -> int:
        return sum(1 for tid, ticks in self._last.items() if tid != self._own and ticks > self._first.get(tid, 0))
