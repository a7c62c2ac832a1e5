"""Stress: many CLI commands at once on one data home, with signals and ``kill -9`` thrown in.

``python -m bench.tools.stress --processes 8 --rounds 3 [--home DIR] [--seed 0]`` prints one JSON object.

Set-up: ``homerisk demo`` (plain calls) gives the home a warehouse, a version, a run, the demo's
labeled ``.mat`` and its annotation. Round 0 runs without a server (each command runs the core in
its own process); then ``homerisk serve`` starts its own Prefect server and the other rounds run
beside it. Each round starts ``--processes`` commands at once, drawn in turn from ``ingest`` (a new
synthetic export each time), ``priors build``, ``score`` (two frames), ``report`` and
``evaluate``; one of them gets SIGINT or SIGTERM after a random delay and, every other round,
another gets ``kill -9``. At the end ``serve`` gets SIGTERM, and the checks run:

- no output of any command holds a traceback; every exit is 0, a signal's code (130, 143, -9),
  or 1 with a single ``homerisk:`` sentence (a refusal, e.g. the warehouse is busy);
- accounting: every batch has ``rows_read = loaded + rejected + duplicate`` and as many reports as
  it says it loaded; every ingest that exited 0 has its batch with the rows it printed (else: data lost);
- every version passes ``homerisk priors verify``; every run folder is complete (``run.json``,
  its tables readable, as many scenes as it says);
- after one more command on the quiet home, no staging folder is left, ``serve``'s server has
  stopped, and no process that names the home is left.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench.tools.processes import processes_naming

KINDS = ("ingest", "priors build", "score", "report", "evaluate")
SIGNAL_CODES = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGKILL: -9}


def _cli() -> str:
    return str(Path(sys.executable).with_name("homerisk"))


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_") and k != "HOMERISK_HOME"}
    env.update(PREFECT_SERVER_ANALYTICS_ENABLED="false", DO_NOT_TRACK="1")
    return env


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


class Stress:
    def __init__(self, home: Path, processes: int, rounds: int, seed: int):
        self.home, self.processes, self.rounds = home, processes, rounds
        self.rng = random.Random(seed)
        self.env = _env()
        self.commands: list[dict] = []
        self.exports = 0
        self.faults = {"SIGINT": 0, "SIGTERM": 0, "SIGKILL": 0}

    def setup(self) -> None:
        out = subprocess.run([_cli(), "demo", "--home", str(self.home), "--json"], env=self.env, text=True,
                             capture_output=True, timeout=900)
        if out.returncode != 0:
            raise RuntimeError(f"homerisk demo failed: {out.stderr[-2000:]}")
        demo = json.loads(out.stdout)
        self.demo_run = demo["run"]
        self.annotations = demo["annotations"]
        self.mat = next(self.home.joinpath("inbox").glob("*.mat"))

    def argv(self, kind: str) -> tuple[list[str], dict]:
        h = ["--home", str(self.home), "--json"]
        if kind == "ingest":
            from demo_data.neiss import write_neiss_export

            self.exports += 1
            path = self.home / "stress-inputs" / f"stress_{self.exports:04d}.csv"
            path.parent.mkdir(exist_ok=True)
            write_neiss_export(path, 300, 1000 + self.exports, style="yearly")
            return ["ingest", str(path), "--profile", "neiss", *h], {"file": path.name}
        if kind == "priors build":
            return ["priors", "build", *h], {}
        if kind == "score":
            return ["score", str(self.mat), "--frames", "1-2", *h], {}
        if kind == "report":
            return ["report", *h], {}
        return ["evaluate", "--run", str(self.demo_run), "--annotations", str(self.annotations), *h], {}

    def round(self, number: int) -> None:
        kinds = [KINDS[(number * self.processes + i) % len(KINDS)] for i in range(self.processes)]
        procs = []
        for kind in kinds:
            argv, meta = self.argv(kind)
            p = subprocess.Popen([_cli(), *argv], env=self.env, text=True, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, start_new_session=True)
            procs.append((p, {"kind": kind, "round": number, **meta}))
        victims = self.rng.sample(range(len(procs)), 2 if number % 2 else 1)
        plan = {victims[0]: self.rng.choice([signal.SIGINT, signal.SIGTERM])}
        if len(victims) > 1:
            plan[victims[1]] = signal.SIGKILL
        delays = {i: self.rng.uniform(2.0, 12.0) for i in plan}
        started = time.monotonic()
        sent: dict[int, float] = {}
        exited: dict[int, float] = {}
        while len(exited) < len(procs):
            for i, (p, _) in enumerate(procs):
                if i not in exited and p.poll() is not None:
                    exited[i] = time.monotonic()
            for i, signum in plan.items():
                p = procs[i][0]
                if i not in sent and p.poll() is None and time.monotonic() - started >= delays[i]:
                    os.kill(p.pid, signum)  # to the command itself, not its group
                    sent[i] = time.monotonic()
                    self.faults[signal.Signals(signum).name] += 1
            time.sleep(0.05)
        for i, (p, meta) in enumerate(procs):
            out, err = p.communicate()
            entry = {**meta, "rc": p.returncode, "stdout": out, "stderr": err}
            if i in sent:
                entry["signal"] = signal.Signals(plan[i]).name
                entry["exit_after_s"] = round(exited[i] - sent[i], 2)
            self.commands.append(entry)

    def run(self) -> dict:
        started = time.monotonic()
        self.setup()
        self.round(0)
        serve = subprocess.Popen([_cli(), "serve", "--home", str(self.home), "--port", str(_free_port())],
                                 env=self.env, text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                 start_new_session=True)
        try:
            deadline = time.monotonic() + 180
            while not self._serve_recorded() and time.monotonic() < deadline and serve.poll() is None:
                time.sleep(0.5)
            for number in range(1, self.rounds):
                self.round(number)
        finally:
            serve.send_signal(signal.SIGTERM)
            try:
                serve_out, serve_err = serve.communicate(timeout=60)
            except subprocess.TimeoutExpired:
                serve.kill()
                serve_out, serve_err = serve.communicate()
        self.commands.append({"kind": "serve", "round": None, "rc": serve.returncode, "stdout": serve_out,
                              "stderr": serve_err, "signal": "SIGTERM", "expect_zero": True})
        result = self.check()
        result["elapsed_s"] = round(time.monotonic() - started, 1)
        return result

    def _serve_recorded(self) -> bool:
        try:
            return "api_url" in json.loads((self.home / "prefect" / "server.json").read_text())
        except (OSError, ValueError):
            return False

    # --- checks ----------------------------------------------------------------------------------

    def check(self) -> dict:
        problems: list[str] = []
        tracebacks = refused = 0
        refusals: list[str] = []
        for c in self.commands:
            text = c["stdout"] + c["stderr"]
            if "Traceback" in text:
                tracebacks += 1
                problems.append(f"traceback in {c['kind']} (round {c['round']}): {c['stderr'][-800:]}")
            allowed = {0} if c.get("expect_zero") else {0, SIGNAL_CODES.get(getattr(signal, c.get("signal") or "", None))}
            if c["rc"] in allowed:
                continue
            lines = [x for x in c["stderr"].splitlines() if x.strip() and not x.startswith("homerisk: warning")]
            if c["rc"] == 1 and len(lines) == 1 and lines[0].startswith("homerisk: "):
                refused += 1
                refusals.append(f"{c['kind']}: {lines[0]}")
                continue
            problems.append(f"{c['kind']} (round {c['round']}) exited {c['rc']}: {c['stderr'][-800:]}")
        lost, batches = self.check_accounting(problems)
        versions = self.check_versions(problems)
        runs = self.check_runs(problems)
        leftovers = self.check_quiet(problems)
        return {"processes": self.processes, "rounds": self.rounds, "commands": len(self.commands),
                "by_kind": {k: sum(c["kind"] == k for c in self.commands) for k in (*KINDS, "serve")},
                "faults_injected": sum(self.faults.values()), "faults": dict(self.faults),
                "signal_exit_max_s": max((c["exit_after_s"] for c in self.commands if "exit_after_s" in c
                                          and c["signal"] != "SIGKILL"), default=None), "tracebacks": tracebacks, "refused_one_sentence": refused, "refusals": refusals,
                "batches": batches, "data_lost": lost, "versions_verified": versions, "runs_complete": runs,
                "leftovers": leftovers,
                "signalled": [{k: c.get(k) for k in ("kind", "round", "signal", "rc", "exit_after_s")}
                              for c in self.commands if c.get("signal")],
                "problems": problems, "ok": not problems}

    def check_accounting(self, problems: list[str]) -> tuple[int, int]:
        import duckdb

        con = duckdb.connect(str(self.home / "warehouse.duckdb"), read_only=True,
                             config={"autoinstall_known_extensions": False})
        try:
            rows = con.sql("SELECT b.batch_id, b.file, b.rows_read, b.rows_loaded, b.rows_rejected, b.rows_duplicate, "
                           "(SELECT count(*) FROM reports r WHERE r.batch_id = b.batch_id) FROM batches b").fetchall()
        finally:
            con.close()
        by_file = {}
        for batch_id, file, read, loaded, rejected, duplicate, reports in rows:
            by_file[Path(file).name] = loaded
            if read != loaded + rejected + duplicate or reports != loaded:
                problems.append(f"batch {batch_id} ({file}): read {read} != loaded {loaded} + rejected {rejected} "
                                f"+ duplicate {duplicate}, or {reports} reports")
        lost = 0
        for c in self.commands:
            if c["kind"] != "ingest" or c["rc"] != 0:
                continue
            printed = json.loads(c["stdout"])["batches"][0]["rows_loaded"]
            if by_file.get(c["file"]) != printed:
                lost += 1
                problems.append(f"ingest of {c['file']} exited 0 with {printed} rows but the warehouse has "
                                f"{by_file.get(c['file'])}")
        return lost, len(rows)

    def check_versions(self, problems: list[str]) -> int:
        manifests = sorted((self.home / "priors" / "manifests").glob("*.json"))
        for m in manifests:
            out = subprocess.run([_cli(), "priors", "verify", m.stem, "--home", str(self.home), "--json"],
                                 env=self.env, text=True, capture_output=True, timeout=300)
            if out.returncode != 0:
                problems.append(f"priors verify {m.stem} exited {out.returncode}: {out.stderr[-500:]}")
        return len(manifests)

    def check_runs(self, problems: list[str]) -> int:
        import pyarrow.parquet as pq

        runs = [p for p in (self.home / "scores").iterdir() if p.is_dir() and not p.name.startswith(".")]
        for run in runs:
            try:
                meta = json.loads((run / "run.json").read_text())
                tables = sorted(run.rglob("*.parquet"))
                if not (run / "scenes.parquet").exists():
                    raise ValueError("no scenes.parquet")
                for table in tables:
                    pq.read_table(table)
                scenes = set(pq.read_table(run / "scenes.parquet", columns=["scene_id"]).column(0).to_pylist())
                if len(scenes) != meta["scenes"]:
                    raise ValueError(f"{len(scenes)} scenes, run.json says {meta['scenes']}")
                maps = run / "heatmaps"
                if maps.is_dir() and len(list(maps.glob("*.npz"))) != meta["scenes"]:
                    raise ValueError(f"{len(list(maps.glob('*.npz')))} heatmaps for {meta['scenes']} scenes")
            except Exception as err:  # noqa: BLE001
                problems.append(f"run {run.name} incomplete: {type(err).__name__}: {err}")
        return len(runs)

    def check_quiet(self, problems: list[str]) -> dict:
        """One more command on the quiet home cleans stale staging; serve's server has stopped; no process is left."""
        from flows.hygiene import stale_staging
        from flows.prefect_server import read_record
        from warehouse.home import Home

        h = Home.resolve(self.home)
        before = [p.name for p in stale_staging(h)]
        out = subprocess.run([_cli(), "priors", "list", "--home", str(self.home), "--json"], env=self.env,
                             text=True, capture_output=True, timeout=120)
        if out.returncode != 0:
            problems.append(f"priors list exited {out.returncode}: {out.stderr[-500:]}")
        after = [p.name for p in stale_staging(h)]
        if after:
            problems.append(f"staging left after a command on the quiet home: {after}")
        deadline = time.monotonic() + 20
        while (read_record(h.prefect) or processes_naming(self.home)) and time.monotonic() < deadline:
            time.sleep(0.5)
        record, left = read_record(h.prefect), processes_naming(self.home)
        if record:
            problems.append(f"serve's Prefect server (pid {record['pid']}) still runs 20 s after serve stopped")
        if left:
            problems.append(f"{len(left)} process(es) of the commands still run: {left[0][:200]}")
        return {"stale_staging_cleaned": len(before), "staging_left": len(after), "server_left": bool(record),
                "processes_left": len(left)}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m bench.tools.stress")
    parser.add_argument("--processes", type=int, default=8)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--home", type=Path, default=None)
    args = parser.parse_args(argv)
    home = args.home or Path(tempfile.mkdtemp(prefix="homerisk-stress-")) / "home"
    result = Stress(home.resolve(), args.processes, args.rounds, args.seed).run()
    result["home"] = str(home)
    print(json.dumps(result, indent=None))
    sys.exit(0 if result["ok"] else 1)


if __name__ == "__main__":
    main()
