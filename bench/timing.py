"""Interleaved timing of two implementations: A B A B …, medians, and their ratio."""
from __future__ import annotations

import gc
import statistics
import time
from dataclasses import dataclass, field
from typing import Callable


@dataclass
class Comparison:
    """Wall times (seconds) of each side per repetition, in the order they ran."""

    names: tuple[str, str]
    samples: dict[str, list[float]] = field(default_factory=dict)
    cpu_samples: dict[str, list[float]] = field(default_factory=dict)   # the process's CPU seconds per call

    def median(self, name: str) -> float:
        return statistics.median(self.samples[name])

    @property
    def ratio(self) -> float:
        """median(reference) / median(candidate): how many times faster the candidate is."""
        reference, candidate = self.names
        return self.median(reference) / self.median(candidate)

    def summary(self) -> dict:
        reference, candidate = self.names
        return {
            "reference": reference,
            "candidate": candidate,
            "repetitions": len(self.samples[candidate]),
            "median_s": {name: self.median(name) for name in self.names},
            "samples_s": {name: list(self.samples[name]) for name in self.names},
            "ratio": self.ratio,
            # CPU time of the whole process (all its threads): steadier than wall time on a shared
            # machine, where waiting for a core stretches the wall clock of both sides
            "median_cpu_s": {name: statistics.median(self.cpu_samples[name]) for name in self.names
                             if self.cpu_samples.get(name)},
            "cpu_samples_s": {name: list(self.cpu_samples.get(name, [])) for name in self.names},
        }


def time_once(func: Callable[[], object], after: Callable[[], object] | None = None,
              cpu: list[float] | None = None) -> float:
    """One call's wall time; garbage is collected before, and the collector kept off during it.
    ``after`` (untimed) runs once the clock has stopped: clearing what the call left behind;
    ``cpu`` receives the process's CPU seconds of the call."""
    gc.collect()
    enabled = gc.isenabled()
    gc.disable()
    try:
        start, start_cpu = time.perf_counter(), time.process_time()
        func()
        wall = time.perf_counter() - start
        if cpu is not None:
            cpu.append(time.process_time() - start_cpu)
        return wall
    finally:
        if enabled:
            gc.enable()
        if after is not None:
            after()


def interleave(reference: tuple[str, Callable[[], object]], candidate: tuple[str, Callable[[], object]],
               repetitions: int, warmup: int = 1, after: dict[str, Callable[[], object]] | None = None) -> Comparison:
    """Time ``reference`` and ``candidate`` alternately, ``repetitions`` times each.

    The order alternates (A B, B A, A B …) so that a drift of the machine's speed (another
    job starting, a CPU frequency change) falls on both sides alike. ``warmup`` untimed calls of
    each side come first (lazy imports, caches, JIT-compiled kernels). ``after[name]``, untimed,
    follows each call of that side (e.g. removing the data folder a build wrote).
    """
    if repetitions < 1:
        raise ValueError("repetitions must be at least 1")
    (ref_name, ref_func), (cand_name, cand_func) = reference, candidate
    for _ in range(warmup):
        ref_func()
        cand_func()
    comparison = Comparison(names=(ref_name, cand_name), samples={ref_name: [], cand_name: []},
                            cpu_samples={ref_name: [], cand_name: []})
    for rep in range(repetitions):
        order = [(ref_name, ref_func), (cand_name, cand_func)]
        if rep % 2:
            order.reverse()
        for name, func in order:
            comparison.samples[name].append(time_once(func, (after or {}).get(name), comparison.cpu_samples[name]))
    return comparison
