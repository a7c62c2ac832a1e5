"""One module per headline figure. Each has ``prepare(size) -> Workload`` (both sides ready to
call, nothing else timed) and ``run(size) -> dict`` (check agreement, time interleaved)."""
from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from bench import memory
from bench.timing import interleave

REFERENCE, PROJECT = "reference", "project"


@dataclass
class Workload:
    """Both sides of one comparison, prepared; ``scratch`` is removed by :meth:`close`."""

    sides: dict[str, Callable[[], object]]
    facts: dict = field(default_factory=dict)       # sizes, data source… (goes into the results)
    scratch: Path | None = None
    after: dict[str, Callable[[], object]] = field(default_factory=dict)   # untimed, after each call of a side

    def close(self) -> None:
        if self.scratch is not None:
            shutil.rmtree(self.scratch, ignore_errors=True)


class Disagreement(AssertionError):
    """The sides of a suite give different results beyond its tolerance: nothing is timed."""


def require(agreement: dict) -> dict:
    """``agreement`` when its ``problems`` list is empty; else :class:`Disagreement` naming them."""
    problems = agreement.get("problems") or []
    if problems:
        raise Disagreement("the sides disagree beyond the tolerance: " + "; ".join(problems[:3]))
    return agreement


def scratch_dir(prefix: str) -> Path:
    return Path(tempfile.mkdtemp(prefix=f"homerisk-bench-{prefix}-"))


def timed(workload: Workload, repetitions: int, warmup: int = 0, sides: tuple[str, ...] = (REFERENCE, PROJECT)) -> dict:
    """Interleaved timing of ``sides`` (the reference first, the project last).

    No warm-up call by default: every suite runs both sides once for its agreement check first,
    which compiles, caches and imports whatever a first call would.
    """
    comparison = interleave(*((name, workload.sides[name]) for name in sides),
                            repetitions=repetitions, warmup=warmup, after=workload.after)
    return comparison.summary()


def memory_of(suite: str, size_name: str, sides: tuple[str, ...] = (REFERENCE, PROJECT)) -> dict:
    """Peak resident memory of each side, each in its own fresh process."""
    return {side: memory.measure(suite, side, size_name) for side in sides}
