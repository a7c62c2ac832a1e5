"""Measurements of the orchestration, printed as JSON (figures in docs/orchestration.md).

``python -m bench.tools.orchestration runners --scenes 192``: scenes per second of ``score`` on each runner
(the demo's six synthetic NYU frames repeated into one labeled .mat; the same prior for all).
``python -m bench.tools.orchestration overhead``: what running as a flow on a Prefect server
(``PREFECT_API_URL`` set) adds to a work command, in fresh processes: the command without Prefect
(the default: the core in its own process) against the same command recorded on a running server.
``python -m bench.tools.orchestration race``: commands started at once on a fresh home.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _big_mat(path: Path, scenes: int) -> Path:
    """The demo's frames repeated to ``scenes`` frames, in the NYU labeled layout."""
    import numpy as np
    from demo_data import scenes as synthetic
    from estimator.nyu_mat import LabeledFrame, write_labeled_mat

    names = synthetic.demo_names()
    remap = np.zeros(max(synthetic.DEMO_CLASSES.values()) + 1, dtype=np.uint16)
    for k, name in enumerate(names, start=1):
        remap[synthetic.DEMO_CLASSES[name]] = k
    base = synthetic.demo_frames()
    frames = []
    for i in range(scenes):
        f = base[i % len(base)]
        frames.append(LabeledFrame(rgb=f.rgb, depth_m=f.depth_m, labels=remap[f.labels], instances=f.instances,
                                   raw_depth_m=f.raw_depth_m, scene=f"{f.scene}_{i}", scene_type=f.scene_type,
                                   accel=f.accel, raw_depth_filename=f.raw_depth_filename,
                                   raw_rgb_filename=f.raw_rgb_filename))
    return write_labeled_mat(path, frames, names)


def runners(scenes: int, chunk: int, workers: int, which: list[str]) -> dict:
    from priors.build import build_priors
    from warehouse.home import Home
    from warehouse.ingest import ingest_files
    from demo_data.neiss import write_neiss_export

    from flows import commands

    root = Path(tempfile.mkdtemp(prefix="measure-runners-"))
    h = Home.resolve(root / "home")
    h.inbox.mkdir(parents=True)
    export = write_neiss_export(h.inbox / "synthetic.csv", 3000, 0, style="yearly")
    ingest_files(h.warehouse, [export], "neiss")
    version = build_priors(h.warehouse, h.priors)["version"]
    mat = _big_mat(h.inbox / f"demo{scenes}.mat", scenes)
    out = {"scenes": scenes, "chunk_size": chunk, "workers": workers, "cpus": os.cpu_count(), "runners": {}}
    for runner in which:
        started = time.perf_counter()
        commands.score(h, mat, version, runner=None if runner == "default" else runner, workers=workers,
                       chunk_size=chunk, batch={})  # batched propagation, as `homerisk score` does
        wall = time.perf_counter() - started
        out["runners"][runner] = {"wall_s": round(wall, 2), "scenes_per_s": round(scenes / wall, 1)}
    return out


def overhead(repeats: int) -> dict:
    """Wall time of a whole ``homerisk priors build`` process with nothing new (the cheapest work command):
    without Prefect, and as a flow on a running Prefect server (``PREFECT_API_URL``)."""
    from priors.build import build_priors
    from warehouse.home import Home
    from warehouse.ingest import ingest_files
    from demo_data.neiss import write_neiss_export

    from flows import prefect_server

    cli = str(Path(sys.executable).with_name("homerisk"))
    root = Path(tempfile.mkdtemp(prefix="measure-overhead-"))
    h = Home.resolve(root / "home")
    h.inbox.mkdir(parents=True)
    ingest_files(h.warehouse, [write_neiss_export(h.inbox / "s.csv", 3000, 0, style="yearly")], "neiss")
    build_priors(h.warehouse, h.priors)
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}

    def timed(extra_env: dict | None = None) -> float:
        runs = []
        for _ in range(repeats):  # the whole process, interpreter start and exit included
            started = time.perf_counter()
            subprocess.run([cli, "priors", "build", "--home", str(h.root), "--json"], capture_output=True, text=True,
                           env=dict(env, **(extra_env or {})), check=True)
            runs.append(time.perf_counter() - started)
        return round(statistics.median(runs), 2)

    result = {"command": "priors build (nothing new)", "repeats": repeats, "load_average_start": os.getloadavg()[0]}
    result["without_prefect_s"] = timed()
    server, api_url = prefect_server.start(h.prefect, _free_port())
    try:
        timed({"PREFECT_API_URL": api_url})  # the server's first flow run registers the flow
        result["flow_on_a_running_server_s"] = timed({"PREFECT_API_URL": api_url})
    finally:
        prefect_server.stop(server, h.prefect)
    result["added_by_the_flow_s"] = round(result["flow_on_a_running_server_s"] - result["without_prefect_s"], 2)
    result["load_average_end"] = os.getloadavg()[0]
    return result


def race(trials: int, processes: int) -> dict:
    """``processes`` CLI ``priors build`` started at once on a fresh home (no ``prefect/`` yet), ``trials``
    times: how many failed and how many printed a traceback."""
    from warehouse.home import Home
    from warehouse.ingest import ingest_files
    from demo_data.neiss import write_neiss_export

    cli = str(Path(sys.executable).with_name("homerisk"))
    root = Path(tempfile.mkdtemp(prefix="measure-race-"))
    export = write_neiss_export(root / "s.csv", 3000, 0, style="yearly")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    failed = tracebacks = 0
    for trial in range(trials):
        h = Home.resolve(root / f"home{trial}")
        ingest_files(h.warehouse, [export], "neiss")
        started = time.perf_counter()
        procs = [subprocess.Popen([cli, "priors", "build", "--home", str(h.root), "--json"], env=env, text=True,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE) for _ in range(processes)]
        for p in procs:
            out, err = p.communicate()
            failed += p.returncode != 0
            tracebacks += "Traceback" in err or "Traceback" in out
        print(json.dumps({"trial": trial, "wall_s": round(time.perf_counter() - started, 1)}), file=sys.stderr)
    return {"trials": trials, "processes_per_trial": processes, "commands": trials * processes,
            "failed": failed, "tracebacks": tracebacks}


def _free_port() -> int:
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.tools.orchestration")
    sub = parser.add_subparsers(dest="what", required=True)
    r = sub.add_parser("runners")
    r.add_argument("--scenes", type=int, default=192)
    r.add_argument("--chunk-size", type=int, default=32)
    r.add_argument("--workers", type=int, default=2)
    r.add_argument("--runners", default="default,threads,processes,dask")
    o = sub.add_parser("overhead")
    o.add_argument("--repeats", type=int, default=3)
    c = sub.add_parser("race")
    c.add_argument("--trials", type=int, default=4)
    c.add_argument("--processes", type=int, default=2)
    args = parser.parse_args(argv)
    os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
    os.environ.setdefault("DO_NOT_TRACK", "1")
    if args.what == "runners":
        out = runners(args.scenes, args.chunk_size, args.workers, args.runners.split(","))
    elif args.what == "race":
        out = race(args.trials, args.processes)
    else:
        out = overhead(args.repeats)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
