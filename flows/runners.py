"""``--runner threads|processes|dask[=ADDRESS]`` → a Prefect task runner (Prefect's or prefect-dask's)."""
from __future__ import annotations

import os
from dataclasses import dataclass

from warehouse.errors import UserError

RUNNERS = ("threads", "processes", "dask")


@dataclass(frozen=True)
class RunnerSpec:
    kind: str                 # "default" (serial, one task), "threads", "processes", "dask"
    address: str | None = None
    workers: int | None = None

    @property
    def chunked(self) -> bool:
        return self.kind != "default"

    def label(self) -> str:
        return self.kind + (f"={self.address}" if self.address else "")


def parse_runner(text: str | None, workers: int | None = None) -> RunnerSpec:
    """Parse a ``--runner`` value; ``None`` or ``default`` is the serial default."""
    if text is None or text == "default":
        return RunnerSpec("default")
    kind, _, address = text.partition("=")
    if kind not in RUNNERS:
        raise UserError(f"The runner {text!r} is not one of threads, processes, dask or dask=ADDRESS.")
    if address and kind != "dask":
        raise UserError(f"The runner {text!r} takes no address; only dask=ADDRESS does.")
    if workers is not None and workers < 1:
        raise UserError(f"--workers {workers} must be at least 1.")
    return RunnerSpec(kind, address or None, workers)


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def task_runner(spec: RunnerSpec):
    """The Prefect task runner for ``spec`` (``None`` for the default)."""
    if spec.kind == "default":
        return None
    workers = spec.workers or default_workers()
    if spec.kind == "threads":
        from prefect.task_runners import ThreadPoolTaskRunner

        return ThreadPoolTaskRunner(max_workers=workers)
    if spec.kind == "processes":
        from prefect.task_runners import ProcessPoolTaskRunner

        from flows.hygiene import die_with_parent

        return ProcessPoolTaskRunner(max_workers=workers, initializer=die_with_parent)  # no orphans after kill -9
    from prefect_dask import DaskTaskRunner

    if spec.address:
        return DaskTaskRunner(address=spec.address)
    return DaskTaskRunner(cluster_kwargs={"n_workers": workers, "threads_per_worker": 1, "processes": True,
                                          "dashboard_address": None})
