"""Measurements of the orchestration, printed as JSON (figures in docs/orchestration.md).

``python -m bench.tools.orchestration runners --scenes 192``: scenes per second of ``score`` on each runner
(the demo's six synthetic NYU frames repeated into one labeled .mat; the same prior for all).
``python -m bench.tools.orchestration overhead``: what running through Prefect adds to a work command, in fresh
processes: the plain core call; the flow when the command is the first on its home (it starts the
home's shared server); the flow while that server is up (a later command); the flow on Prefect's own
temporary server; the flow while ``homerisk serve`` runs.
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

    from flows import commands, runtime

    root = Path(tempfile.mkdtemp(prefix="measure-runners-"))
    h = Home.resolve(root / "home")
    runtime.warm_up(h)
    h.inbox.mkdir(parents=True)
    export = write_neiss_export(h.inbox / "synthetic.csv", 3000, 0, style="yearly")
    ingest_files(h.warehouse, [export], "neiss")
    version = build_priors(h.warehouse, h.priors)["version"]
    mat = _big_mat(h.inbox / f"demo{scenes}.mat", scenes)
    runtime.wait_ready()
    out = {"scenes": scenes, "chunk_size": chunk, "workers": workers, "cpus": os.cpu_count(), "runners": {}}
    for runner in which:
        started = time.perf_counter()
        commands.score(h, mat, version, runner=None if runner == "default" else runner, workers=workers,
                       chunk_size=chunk, batch={})  # batched propagation, as `homerisk score` does
        wall = time.perf_counter() - started
        out["runners"][runner] = {"wall_s": round(wall, 2), "scenes_per_s": round(scenes / wall, 1)}
    return out


_SNIPPET = """
import sys
from warehouse.home import Home
h = Home.resolve(sys.argv[1])
mode = sys.argv[2]
if mode == "plain":
    from priors.build import build_priors
    build_priors(h.warehouse, h.priors)
else:
    if mode == "prefect-server":  # Prefect imported first: its own temporary server (SubprocessASGIServer)
        import prefect
    from flows import commands
    commands.build_priors(h)
"""


def overhead(repeats: int) -> dict:
    """Wall time of a process running ``priors build`` with nothing new (the cheapest work command):
    plainly, through the flow on a temporary server, through the flow on a running server."""
    from priors.build import build_priors
    from warehouse.home import Home
    from warehouse.ingest import ingest_files
    from demo_data.neiss import write_neiss_export

    from flows.cli.serve import start_server, stop_server
    from flows.runtime import write_server_record

    root = Path(tempfile.mkdtemp(prefix="measure-overhead-"))
    h = Home.resolve(root / "home")
    h.inbox.mkdir(parents=True)
    ingest_files(h.warehouse, [write_neiss_export(h.inbox / "s.csv", 3000, 0, style="yearly")], "neiss")
    build_priors(h.warehouse, h.priors)
    env = dict(os.environ, PREFECT_HOME=str(h.prefect), PREFECT_SERVER_ANALYTICS_ENABLED="false", DO_NOT_TRACK="1")
    env.pop("PREFECT_API_URL", None)

    def timed(mode: str, extra_env: dict | None = None, warm: bool = False) -> list[float]:
        runs = []
        for i in range(repeats + (1 if warm else 0)):  # the whole process, interpreter start and exit included
            started = time.perf_counter()
            subprocess.run([sys.executable, "-c", _SNIPPET, str(h.root), mode], capture_output=True, text=True,
                           env=dict(env, **(extra_env or {})), check=True)
            if not (warm and i == 0):  # the first of a warm series starts the home's server
                runs.append(time.perf_counter() - started)
            if not warm:
                _wait_no_server(h)
        return runs

    result = {"command": "priors build (nothing new)", "repeats": repeats, "load_average_start": os.getloadavg()[0]}
    result["plain_s"] = timed("plain")
    # the first command on a home starts its server (it stops at once here: idle 0 s)
    result["flow_first_command_s"] = timed("flow", {"HOMERISK_PREFECT_IDLE_S": "0"})
    # later commands while the home's server is up (within HOMERISK_PREFECT_IDLE_S of the last one)
    result["flow_shared_server_s"] = timed("flow", {"HOMERISK_PREFECT_IDLE_S": "30"}, warm=True)
    _wait_no_server(h, 60)
    result["flow_prefects_own_temporary_server_s"] = timed("prefect-server")
    server, api_url = start_server(h.prefect, _free_port())
    try:
        write_server_record(h.prefect, api_url, server.pid)
        result["flow_served_s"] = timed("flow", warm=True)
    finally:
        stop_server(server)
    keys = ("plain_s", "flow_first_command_s", "flow_shared_server_s", "flow_prefects_own_temporary_server_s",
            "flow_served_s")
    for key in keys:
        result[key] = round(statistics.median(result[key]), 2)
    for key in keys[1:]:
        result["added_" + key.removeprefix("flow_")] = round(result[key] - result["plain_s"], 2)
    result["load_average_end"] = os.getloadavg()[0]
    return result


def _wait_no_server(h, timeout: float = 30.0) -> None:
    """Wait until the home's shared server process has exited (idle), so the next command starts its own."""
    marker = str(h.prefect).encode()
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        alive = False
        for entry in os.listdir("/proc"):
            try:
                if entry.isdigit() and b"flows.home_server" in (cmd := Path(f"/proc/{entry}/cmdline").read_bytes()) \
                        and marker in cmd:
                    alive = True
                    break
            except OSError:
                continue
        if not alive:
            return
        time.sleep(0.2)


def race(trials: int, processes: int) -> dict:
    """``processes`` CLI ``priors build`` started at once on a fresh home (no ``prefect/`` yet), ``trials``
    times: how many failed, how many printed a traceback, how many Prefect servers the home had."""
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
        log = h.prefect / "server.log"
        print(json.dumps({"trial": trial, "wall_s": round(time.perf_counter() - started, 1),
                          "server_log_bytes": log.stat().st_size if log.exists() else None}), file=sys.stderr)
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
