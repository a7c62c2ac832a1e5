"""Which threads of this process did work: per-thread CPU clock ticks from ``/proc/self/task``.

A thread counts as used by a call when its user + system ticks grew during it (one tick is
``1 / SC_CLK_TCK`` s, 10 ms on Linux), so a thread that ran for less than a tick may be missed;
threads that started and ended inside the call are not seen. Where ``/proc`` is absent every
count is 0.
"""
from __future__ import annotations

import os
from pathlib import Path

TASKS = Path("/proc/self/task")


def snapshot() -> dict[int, int]:
    """``{thread id: user + system ticks}`` of every live thread of this process."""
    out: dict[int, int] = {}
    try:
        tids = os.listdir(TASKS)
    except OSError:
        return out
    for tid in tids:
        try:
            stat = (TASKS / tid / "stat").read_text()
        except OSError:           # the thread ended meanwhile
            continue
        fields = stat.rsplit(")", 1)[1].split()   # after "(comm)": state is field 3, utime 14, stime 15
        out[int(tid)] = int(fields[11]) + int(fields[12])
    return out


def busy(before: dict[int, int], after: dict[int, int]) -> int:
    """How many threads gained CPU ticks between two snapshots (new threads with any ticks count)."""
    return sum(1 for tid, ticks in after.items() if ticks > before.get(tid, 0))
