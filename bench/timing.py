"""Interleaved timing of two or more implementations: A B, B A, A B …, medians and ratios.

Every call records its wall time, its CPU time (all threads of this process plus any child
process it waited for: ``resource.getrusage`` of ``RUSAGE_SELF`` and ``RUSAGE_CHILDREN``) and
the threads that did work during it (:mod:`bench.threads`, whose watcher thread wakes every
20 ms: its own CPU is in the figure, measured at well under 1 %).
"""
from __future__ import annotations

import gc
import resource
import statistics
import time
from dataclasses import dataclass, field
from typing import Callable

from bench import threads


def cpu_seconds() -> float:
    """User + system seconds of this process's threads and of its waited-for children."""
    own, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


@dataclass
class Comparison:
    """Wall times, CPU times (seconds) and busy threads of each side per repetition, in the order they ran."""

    names: tuple[str, ...]
    samples: dict[str, list[float]] = field(default_factory=dict)
    cpu_samples: dict[str, list[float]] = field(default_factory=dict)
    thread_samples: dict[str, list[int]] = field(default_factory=dict)

    def median(self, name: str) -> float:
        return statistics.median(self.samples[name])

    def median_cpu(self, name: str) -> float:
        return statistics.median(self.cpu_samples[name])

    @property
    def ratio(self) -> float:
        """median(first) / median(last) in wall time: how many times faster the last side is."""
        return self.median(self.names[0]) / self.median(self.names[-1])

    def summary(self) -> dict:
        reference, candidate = self.names[0], self.names[-1]
        return {
            "reference": reference,
            "candidate": candidate,
            "sides": list(self.names),
            "repetitions": len(self.samples[candidate]),
            "median_s": {name: self.median(name) for name in self.names},
            "samples_s": {name: list(self.samples[name]) for name in self.names},
            "ratio": self.ratio,
            # CPU time of the whole process (all its threads, and children it waited for): steadier
            # than wall time on a shared machine, and the cost of a side that uses several cores
            "median_cpu_s": {name: self.median_cpu(name) for name in self.names},
            "cpu_samples_s": {name: list(self.cpu_samples[name]) for name in self.names},
            "ratio_cpu": self.median_cpu(reference) / self.median_cpu(candidate)
            if self.median_cpu(candidate) > 0 else None,
            # the most threads that each used ≥ one clock tick of CPU during one call of the side
            "threads": {name: max(self.thread_samples[name], default=0) for name in self.names},
            # CPU seconds per wall second: about 1 for one core, up to the cores for a parallel side
            "cores_busy": {name: self.median_cpu(name) / self.median(name) if self.median(name) > 0 else None
                           for name in self.names},
        }


def time_once(func: Callable[[], object], after: Callable[[], object] | None = None,
              record: dict | None = None) -> float:
    """One call's wall time; garbage is collected before, and the collector kept off during it.
    ``after`` (untimed) runs once the clock has stopped: clearing what the call left behind;
    ``record`` receives the call's ``cpu_s`` and ``threads`` (those with CPU time during it)."""
    gc.collect()
    enabled = gc.isenabled()
    gc.disable()
    try:
        with threads.Watcher() as watcher:
            start, start_cpu = time.perf_counter(), cpu_seconds()
            func()
            wall = time.perf_counter() - start
            cpu = cpu_seconds() - start_cpu
        cpu = max(cpu - watcher.own_cpu_s, 0.0)   # the measurement's own thread is not the call's (process CPU counts in clock ticks)
        if record is not None:
            # the calling thread ran the call, even where it used less than one clock tick
            record["cpu_s"], record["threads"] = cpu, max(watcher.busy, 1)
        return wall
    finally:
        if enabled:
            gc.enable()
        if after is not None:
            after()


def interleave(*sides: tuple[str, Callable[[], object]], repetitions: int, warmup: int = 1,
               after: dict[str, Callable[[], object]] | None = None) -> Comparison:
    """Time the ``(name, func)`` sides alternately, ``repetitions`` times each (reference first).

    The order alternates (A B, B A, A B …; with three sides A B C, C B A …) so that a drift of
    the machine's speed (another job starting, a CPU frequency change) falls on every side alike.
    ``warmup`` untimed calls of each side come first (lazy imports, caches, JIT-compiled
    kernels). ``after[name]``, untimed, follows each call of that side (e.g. removing the data
    folder a build wrote).
    """
    if repetitions < 1:
        raise ValueError("repetitions must be at least 1")
    if len(sides) < 2:
        raise ValueError("a comparison needs at least two sides")
    for _ in range(warmup):
        for _, func in sides:
            func()
    names = tuple(name for name, _ in sides)
    comparison = Comparison(names=names, samples={n: [] for n in names}, cpu_samples={n: [] for n in names},
                            thread_samples={n: [] for n in names})
    for rep in range(repetitions):
        order = list(sides)
        if rep % 2:
            order.reverse()
        for name, func in order:
            record: dict = {}
            comparison.samples[name].append(time_once(func, (after or {}).get(name), record))
            comparison.cpu_samples[name].append(record["cpu_s"])
            comparison.thread_samples[name].append(record["threads"])
    return comparison
