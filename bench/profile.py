"""Where the time goes, for a missed target: ``python -m bench.profile score|ingest|pandas|polars``.

``score``   cProfile of the project's scoring path on NYU-size frames (one core), per frame;
            ``--real``: on the real NYU frames of the score suite (``../shared/data/nyu/frames``).
``ingest``  the project's ingest + build on resampled NEISS reports, timed statement by statement
            (wall and CPU) after one untimed warm-up ingest, with the Python stages in brackets
            (``--populations`` for the nightly rebuild's four; ``--no-stage``: without the staged copy).
``stage``   what the staged copy of issue 27 costs: ingest with it and hashing in place, interleaved.
``pandas``, ``polars``  cProfile of that peer on the same reports.
"""
from __future__ import annotations

import argparse
import cProfile
import contextlib
import dataclasses
import io
import pstats
import sys
import time

from bench import single_core

single_core.pin_environment()

from bench.sizes import SIZES  # noqa: E402


def _top(profile: cProfile.Profile, per: int, lines: int) -> str:
    """The functions with the most own time, in ms per unit (frame / build)."""
    stats = pstats.Stats(profile)
    rows = sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:lines]
    out = io.StringIO()
    for (file, line, name), (_, calls, own, cumulative, _) in rows:
        where = f"{file.rsplit('/', 2)[-2:][-1]}:{line}({name})" if line else name
        out.write(f"  {1000 * own / per:9.2f} ms own {1000 * cumulative / per:9.2f} ms cum  {calls // per:5d}x  {where}\n")
    return out.getvalue()


def profile_score(frames: int, lines: int, real: bool = False) -> str:
    from bench.suites import score

    single_core.pin_libraries()
    workload = score.prepare(dataclasses.replace(SIZES["quick"], frames=frames))
    if real and workload.real is None:
        workload.close()
        return f"no real frames: {workload.facts['real_frames']}\n"
    if real:
        frames = workload.facts["real_frames_per_repetition"]
    sides = workload.real.sides if real else workload.sides
    try:
        sides["project"]()                      # compile, warm caches
        walls, cpus = [], []
        for _ in range(5):
            start, start_cpu = time.perf_counter(), time.thread_time()
            sides["project"]()
            walls.append((time.perf_counter() - start) / frames)
            cpus.append((time.thread_time() - start_cpu) / frames)
        per_frame, cpu_per_frame = sorted(walls)[2], sorted(cpus)[2]
        profile = cProfile.Profile(time.thread_time)
        profile.enable()
        sides["project"]()
        profile.disable()
    finally:
        workload.close()
    return (f"scoring{' the real NYU frames' if real else ''}: {1000 * per_frame:.2f} ms per frame, CPU {1000 * cpu_per_frame:.2f} ms (medians of 5 runs of "
            f"{frames} frames, one core); cProfile, CPU time:\n" + _top(profile, frames, lines))


class _TimedConnection:
    """A DuckDB connection whose ``execute`` calls and ``close`` (the checkpoint) are timed
    by their SQL's first line: wall and the process's CPU seconds (DuckDB's threads included)."""

    def __init__(self, con, timings: dict):
        self._con, self._timings = con, timings

    def _timed(self, key: str, call, *args, **kwargs):
        start, cpu = time.perf_counter(), time.process_time()
        result = call(*args, **kwargs)
        wall_sum, cpu_sum = self._timings.get(key, (0.0, 0.0))
        self._timings[key] = (wall_sum + time.perf_counter() - start, cpu_sum + time.process_time() - cpu)
        return result

    def execute(self, query, *args, **kwargs):
        return self._timed(str(query).strip().splitlines()[0][:90], self._con.execute, query, *args, **kwargs)

    def close(self):
        return self._timed("(close: checkpoint)", self._con.close)

    def __getattr__(self, name):
        return getattr(self._con, name)


# The Python stages beside the statements: (module, function, clock). The staged copy, the record
# scan and the second hash run in threads of their own beside a statement, so they are timed by
# their own thread's CPU; that CPU is also inside the process CPU of the statement they ran beside.
_STAGES = (("warehouse.ingest", "stage_copy", "thread"), ("warehouse.ingest", "_scan", "thread"),
           ("warehouse.ingest", "_unchanged", "thread"), ("priors.build", "compute_tables", "process"),
           ("priors.build", "national_summary", "process"), ("priors.build", "publish", "process"))


def _hash_only(path, copy, stop=None):
    """``stage_copy`` without the copy (``--no-stage``): hash ``path`` and link ``copy`` to it."""
    from warehouse.files import sha256_file

    copy.parent.mkdir(parents=True, exist_ok=True)
    copy.symlink_to(path.resolve())
    return sha256_file(path, stop)


@contextlib.contextmanager
def _timed_stages(timings: dict, no_stage: bool):
    """Time the :data:`_STAGES` functions into ``timings`` (``"[function]"``) while the block runs."""
    import importlib

    saved = []
    for module_name, name, clock in _STAGES:
        module = importlib.import_module(module_name)
        original = getattr(module, name)
        func = _hash_only if no_stage and name == "stage_copy" else original
        cpu_clock = time.thread_time if clock == "thread" else time.process_time

        def timed(*args, _func=func, _clock=cpu_clock, _key=f"[{name}{' (hash only)' if func is _hash_only else ''}]",
                  **kwargs):
            start, cpu = time.perf_counter(), _clock()
            try:
                return _func(*args, **kwargs)
            finally:
                wall_sum, cpu_sum = timings.get(_key, (0.0, 0.0))
                timings[_key] = (wall_sum + time.perf_counter() - start, cpu_sum + _clock() - cpu)
        saved.append((module, name, original))
        setattr(module, name, timed)
    try:
        yield
    finally:
        for module, name, original in saved:
            setattr(module, name, original)


def profile_ingest(reports: int, lines: int, populations: str | None = None, no_stage: bool = False) -> str:
    """Ingest + build as the priors suite runs them, every DuckDB statement of both timed (wall),
    with the process's CPU time beside the wall time (a shared machine stretches the wall), and
    the Python stages (:data:`_STAGES`, in brackets); ``no_stage``: the file is hashed and read in
    place instead of staged (what issue 27's copy costs)."""
    from bench.suites import scratch_dir
    from bench.suites.priors import K, MIN_SHARE
    from bench.workloads import neiss
    from priors import build
    from warehouse import ingest

    scratch = scratch_dir("profile")
    source = neiss.seed(scratch)
    csv = neiss.resample(source, reports, scratch / "reports.csv")
    timings: dict[str, tuple[float, float]] = {}
    originals = ingest.connect, build.connect_warehouse

    def timed_connect(connect, what):
        def opened(*args, **kwargs):
            start, cpu = time.perf_counter(), time.process_time()
            con = connect(*args, **kwargs)
            timings[f"({what}: connect)"] = (time.perf_counter() - start, time.process_time() - cpu)
            return _TimedConnection(con, timings)
        return opened

    ingest.ingest_files(scratch / "warm.duckdb", [csv], source.profile, codes=source.codes)  # imports, caches:
    ingest.connect = timed_connect(originals[0], "ingest")                                   # the suite is warm too
    build.connect_warehouse = timed_connect(originals[1], "build")
    try:
        with _timed_stages(timings, no_stage):
            start, cpu = time.perf_counter(), time.process_time()
            ingest.ingest_files(scratch / "w.duckdb", [csv], source.profile, codes=source.codes)
            ingested, ingest_cpu = time.perf_counter(), time.process_time()
            build.build_priors(scratch / "w.duckdb", scratch / "priors", k=K, min_share=MIN_SHARE,
                               **({"populations": populations} if populations else {}))
            built, build_cpu = time.perf_counter(), time.process_time()
    finally:
        ingest.connect, build.connect_warehouse = originals
        import shutil

        shutil.rmtree(scratch, ignore_errors=True)
    rows = sorted(timings.items(), key=lambda kv: -kv[1][1])[:lines]
    text = [f"{'hash only, not staged: ' if no_stage else ''}ingest {ingested - start:.2f} s (CPU {ingest_cpu - cpu:.2f} s) + build {built - ingested:.2f} s "
            f"(CPU {build_cpu - ingest_cpu:.2f} s) on {reports:,} reports; statements of both by CPU time "
            f"(wall {sum(w for w, _ in timings.values()):.2f} s, CPU {sum(c for _, c in timings.values()):.2f} s "
            "in all, bracketed Python stages included; a [threaded] stage's CPU is also in the statement it ran "
            "beside; the rest: Python glue and the build's few lazy `sql()` reads):",
            "     wall      CPU"]
    text += [f"  {wall:6.3f} s {cpu_s:6.3f} s  {sql}" for sql, (wall, cpu_s) in rows]
    return "\n".join(text) + "\n"


def profile_stage(reports: int, repetitions: int) -> str:
    """What issue 27's staged copy costs: ingest with it and with :func:`_hash_only` (hash, read
    in place), interleaved in one process, each into a fresh warehouse; medians of CPU and wall."""
    import shutil
    import statistics

    from bench.suites import scratch_dir
    from bench.workloads import neiss
    from warehouse import ingest

    scratch = scratch_dir("profile-stage")
    source = neiss.seed(scratch)
    csv = neiss.resample(source, reports, scratch / "reports.csv")
    copy = ingest.stage_copy
    samples: dict[str, list[tuple[float, float]]] = {"staged copy": [], "hash only": []}
    try:
        ingest.ingest_files(scratch / "warm.duckdb", [csv], source.profile, codes=source.codes)
        for rep in range(repetitions):
            order = [("staged copy", copy), ("hash only", _hash_only)]
            for name, stage in (order if rep % 2 == 0 else order[::-1]):
                folder = scratch / f"{rep}-{len(samples[name])}-{name.replace(' ', '-')}"
                ingest.stage_copy = stage
                start, cpu = time.perf_counter(), time.process_time()
                ingest.ingest_files(folder / "w.duckdb", [csv], source.profile, codes=source.codes)
                samples[name].append((time.process_time() - cpu, time.perf_counter() - start))
                ingest.stage_copy = copy
                shutil.rmtree(folder, ignore_errors=True)
    finally:
        ingest.stage_copy = copy
        size = csv.stat().st_size if csv.exists() else 0
        shutil.rmtree(scratch, ignore_errors=True)
    med = {name: (statistics.median(c for c, _ in got), statistics.median(w for _, w in got))
           for name, got in samples.items()}
    (copy_cpu, copy_wall), (hash_cpu, hash_wall) = med["staged copy"], med["hash only"]
    return (f"ingest of {reports:,} reports ({size / 2**20:.1f} MiB), medians of {repetitions} interleaved runs each:\n"
            f"  staged copy: CPU {copy_cpu:.3f} s, wall {copy_wall:.3f} s\n"
            f"  hash only:   CPU {hash_cpu:.3f} s, wall {hash_wall:.3f} s\n"
            f"  the copy costs CPU {copy_cpu - hash_cpu:+.3f} s ({100 * (copy_cpu - hash_cpu) / hash_cpu:+.1f} %), "
            f"wall {copy_wall - hash_wall:+.3f} s\n")


def profile_peer(reports: int, lines: int, side: str = "reference") -> str:
    from bench.suites import priors

    workload = priors.prepare(dataclasses.replace(SIZES["quick"], reports=reports))
    try:
        profile = cProfile.Profile()
        start = time.perf_counter()
        profile.enable()
        workload.sides[side]()
        profile.disable()
        seconds = time.perf_counter() - start
    finally:
        workload.close()
    name = "pandas" if side == "reference" else side
    return f"{name} reference: {seconds:.2f} s on {reports:,} reports\n" + _top(profile, 1, lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench.profile", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("what", choices=("score", "ingest", "stage", "pandas", "polars"))
    parser.add_argument("--real", action="store_true", help="score: the real NYU frames")
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--reports", type=int, default=100_000)
    parser.add_argument("--lines", type=int, default=12)
    parser.add_argument("--repetitions", type=int, default=5, help="stage: runs of each side")
    parser.add_argument("--populations", default=None, help="ingest: the build's populations (e.g. all,home,under-5,65-plus)")
    parser.add_argument("--no-stage", action="store_true",
                        help="ingest: hash the file and read it in place, without the staged copy (its cost)")
    args = parser.parse_args(argv)
    if args.what == "score":
        print(profile_score(args.frames, args.lines, args.real), end="")
    elif args.what == "stage":
        print(profile_stage(args.reports, args.repetitions), end="")
    elif args.what == "ingest":
        print(profile_ingest(args.reports, args.lines, args.populations, args.no_stage), end="")
    else:
        print(profile_peer(args.reports, args.lines, "reference" if args.what == "pandas" else "polars"), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
