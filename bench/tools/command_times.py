"""Wall and CPU time of one-off commands on a fresh data home, and the processes they leave
(issue 24's targets): ``python -m bench.tools.command_times [--code DIR] [--sample CSV]``.

In order, each a new ``homerisk`` process (``python -c 'from flows.cli import main; main()'`` with
``PYTHONPATH=DIR``: this checkout, or ``--code`` another one): ``score /nonexistent`` (≤ 1 s),
the first ``ingest`` of the sample (≤ 2 s), ``priors build`` on it (≤ 2 s), ``priors list``
(≤ 0.7 s). CPU is user + system of the process and its children (``resource.RUSAGE_CHILDREN``).
One second after the last, it counts the live processes whose command line names the home.
Prints one JSON object.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.tools.processes import processes_naming

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT.parent / "shared" / "data" / "neiss" / "neiss_2014_2023_sample_1000.csv"
TARGETS_S = {"score /nonexistent": 1.0, "ingest (first, 1,000 reports)": 2.0, "priors build": 2.0, "priors list": 0.7}


def _timed(code: Path, args: list[str], env: dict) -> dict:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", "from flows.cli import main; main()", *args], env=env,
                          capture_output=True, text=True, cwd=code)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": round(wall, 2), "cpu_s": round(cpu, 2), "exit": done.returncode,
            "stderr": done.stderr.strip().splitlines()[-1][:200] if done.stderr.strip() else ""}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.tools.command_times")
    parser.add_argument("--code", type=Path, default=ROOT, help="the checkout to run (default: this one)")
    parser.add_argument("--sample", type=Path, default=SAMPLE)
    args = parser.parse_args(argv)
    home = Path(tempfile.mkdtemp(prefix="homerisk-times-")) / "home"
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_") and k != "HOMERISK_HOME"}
    env.update(PYTHONPATH=str(args.code.resolve()), PREFECT_SERVER_ANALYTICS_ENABLED="false", DO_NOT_TRACK="1")
    steps = {"score /nonexistent": ["score", "/nonexistent", "--prior", "latest"],
             "ingest (first, 1,000 reports)": ["ingest", str(args.sample), "--profile", "neiss-decoded", "--json"],
             "priors build": ["priors", "build", "--json"], "priors list": ["priors", "list", "--json"]}
    out = {"code": str(args.code.resolve()), "home": str(home), "load_average_start": os.getloadavg()[0], "commands": {}}
    for name, command in steps.items():
        out["commands"][name] = {**_timed(args.code, [*command, "--home", str(home)], env), "target_s": TARGETS_S[name]}
    time.sleep(1.0)
    left = [c[:200] for c in processes_naming(home)]
    out.update(load_average_end=os.getloadavg()[0], processes_left=len(left), left=left)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
