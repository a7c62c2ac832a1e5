"""``--runner threads|processes|dask[=ADDRESS]``: a Prefect task runner for the score flow
(:func:`task_runner`), or, for a command that runs without Prefect, a plain executor (:func:`executor`):
a thread or process pool, or a Dask client; each ``submit(fn, *args)`` returns a future with ``.result()``."""
from __future__ import annotations

import os
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Iterator

from flows.hygiene import die_with_parent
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
        from prefect.task_runners import ThreadPoolTaskRunner  # lazy: Prefect (~1.3 s) only when a command runs as a flow

        return ThreadPoolTaskRunner(max_workers=workers)
    if spec.kind == "processes":
        from prefect.task_runners import ProcessPoolTaskRunner

        return ProcessPoolTaskRunner(max_workers=workers, initializer=die_with_parent)  # no orphans after kill -9
    from prefect_dask import DaskTaskRunner

    if spec.address:
        return DaskTaskRunner(address=spec.address)
    return DaskTaskRunner(cluster_kwargs={"n_workers": workers, "threads_per_worker": 1, "processes": True,
                                          "dashboard_address": None})


@contextmanager
def executor(spec: RunnerSpec) -> Iterator:
    """The executor of ``spec`` (not the default), shut down (its workers stopped) when the block ends."""
    workers = spec.workers or default_workers()
    if spec.kind == "dask":
        from distributed import Client, LocalCluster  # lazy: distributed (~0.7 s), the pools (~20 ms) only for --runner

        if spec.address:
            with Client(spec.address) as client:
                yield client
            return
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
                Client(cluster) as client:
            yield client
        return
    import concurrent.futures as cf

    if spec.kind == "threads":
        pool = cf.ThreadPoolExecutor(max_workers=workers)
    else:
        import multiprocessing

        pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                      initializer=die_with_parent)  # no orphans after kill -9
    try:
        yield pool
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
