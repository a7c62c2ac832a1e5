"""Where the time goes, for a missed target: ``python -m bench.profile score|ingest|pandas|polars``.

``score``   cProfile of the project's scoring path on NYU-size frames (one core), per frame;
            ``--real``: on the real NYU frames of the score suite (``../shared/data/nyu/frames``).
``ingest``  the project's ingest + build on resampled NEISS reports, timed statement by statement
            (wall and CPU; ``--populations`` for the nightly rebuild's four).
``pandas``, ``polars``  cProfile of that peer on the same reports.
"""
from __future__ import annotations

import argparse
import cProfile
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


def profile_ingest(reports: int, lines: int, populations: str | None = None) -> str:
    """Ingest + build as the priors suite runs them, every DuckDB statement of both timed (wall),
    with the process's CPU time beside the wall time (a shared machine stretches the wall)."""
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

    ingest.connect = timed_connect(originals[0], "ingest")
    build.connect_warehouse = timed_connect(originals[1], "build")
    try:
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
    text = [f"ingest {ingested - start:.2f} s (CPU {ingest_cpu - cpu:.2f} s) + build {built - ingested:.2f} s "
            f"(CPU {build_cpu - ingest_cpu:.2f} s) on {reports:,} reports; statements of both by CPU time "
            f"(wall {sum(w for w, _ in timings.values()):.2f} s, CPU {sum(c for _, c in timings.values()):.2f} s "
            "in all; the rest: Python (hashing, the record scan, Parquet, the manifest) and the build's few "
            "lazy `sql()` reads):",
            "     wall      CPU"]
    text += [f"  {wall:6.3f} s {cpu_s:6.3f} s  {sql}" for sql, (wall, cpu_s) in rows]
    return "\n".join(text) + "\n"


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
    parser.add_argument("what", choices=("score", "ingest", "pandas", "polars"))
    parser.add_argument("--real", action="store_true", help="score: the real NYU frames")
    parser.add_argument("--frames", type=int, default=20)
    parser.add_argument("--reports", type=int, default=100_000)
    parser.add_argument("--lines", type=int, default=12)
    parser.add_argument("--populations", default=None, help="ingest: the build's populations (e.g. all,home,under-5,65-plus)")
    args = parser.parse_args(argv)
    if args.what == "score":
        print(profile_score(args.frames, args.lines, args.real), end="")
    elif args.what == "ingest":
        print(profile_ingest(args.reports, args.lines, args.populations), end="")
    else:
        print(profile_peer(args.reports, args.lines, "reference" if args.what == "pandas" else "polars"), end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
