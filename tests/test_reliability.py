"""Reliability at the CLI boundary: signals, process hygiene, bad settings, errors as one sentence.

The tests here start no Prefect server: a work command without PREFECT_API_URL runs the core in its
own process. The concurrent stress test is ``tests/test_reliability_stress.py``.
"""
from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from bench.tools.processes import processes_naming
from flows import hygiene
from flows.cli import cli
from flows.cli.common import describe_error
from warehouse.home import Home

CLI = str(Path(sys.executable).with_name("homerisk"))
MESSAGE = "homerisk: interrupted; nothing half-written was left behind."


def one_sentence(stderr: str) -> str:
    lines = [x for x in stderr.strip().splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("homerisk: "), stderr
    assert "Traceback" not in stderr
    return lines[0]


# --- signals -------------------------------------------------------------------------------------

SLOW_QUERY = textwrap.dedent("""
    import sys, click
    from flows import interrupts
    from flows.cli.common import command_options

    @click.command()
    @command_options()
    def slow(home, as_json):
        from warehouse.db import connect
        con = connect(home.warehouse)
        print("ready", flush=True)
        con.sql("SELECT sum(a.range * b.range) FROM range(200000) a, range(2000000) b").fetchall()
        print("finished", flush=True)

    interrupts.install()
    slow(["--home", sys.argv[1]])
""")


@pytest.mark.parametrize("signum,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_during_a_duckdb_query_ends_the_command_in_one_sentence(tmp_path, signum, code):
    proc = subprocess.Popen([sys.executable, "-c", SLOW_QUERY, str(tmp_path / "home")], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout.readline().strip() == "ready"
    time.sleep(0.5)  # inside the query
    sent = time.monotonic()
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=30)
    elapsed = time.monotonic() - sent
    assert proc.returncode == code
    assert elapsed < 2.0, elapsed
    assert "finished" not in out
    assert err.strip() == MESSAGE


def _write_home_with_data(root: Path) -> Home:
    from demo_data.neiss import write_neiss_export
    from warehouse.ingest import ingest_files

    h = Home.resolve(root)
    h.inbox.mkdir(parents=True)
    ingest_files(h.warehouse, [write_neiss_export(h.inbox / "s.csv", 2000, 0, style="yearly")], "neiss")
    return h


def test_signals_end_work_commands_within_two_seconds_and_kill_9_leaves_no_process(tmp_path):
    """SIGINT and SIGTERM to ``priors build`` while it works; ``kill -9`` of a command: no process of it
    is left, and it started no server."""
    h = _write_home_with_data(tmp_path / "home")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    timings = {}
    for k, (signum, code) in enumerate(((signal.SIGINT, 130), (signal.SIGTERM, 143), (signal.SIGKILL, -9)), start=2):
        proc = subprocess.Popen([CLI, "priors", "build", "--k", str(k), "--home", str(h.root), "--json"], env=env,
                                text=True, stdout=subprocess.PIPE, stderr=subprocess.PIPE)   # a new version each time
        deadline = time.monotonic() + 120
        while not _holds(proc.pid, h.root / hygiene.IN_USE) and time.monotonic() < deadline:
            time.sleep(0.05)  # until it holds the home (then it works on it)
        time.sleep(0.5)
        sent = time.monotonic()
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=30)
        timings[signum] = time.monotonic() - sent
        if proc.returncode in (0, -signum) and out.strip():
            # it finished first (a one-off command takes about a second), the signal at most reaching the
            # interpreter's exit after the result was printed: fine, and the result is whole
            assert json.loads(out)["version"]
            continue
        assert proc.returncode == code, err
        if signum != signal.SIGKILL:
            assert err.strip() == MESSAGE
            assert timings[signum] < 2.0, timings
    assert processes_naming(h.root) == [], "a process of a command outlived it"
    assert not (h.prefect / "prefect.db").exists()             # no Prefect server ran for the home


def _holds(pid: int, path: Path) -> bool:
    try:
        return any(os.readlink(f"/proc/{pid}/fd/{fd}") == str(path) for fd in os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return False


# --- process hygiene -----------------------------------------------------------------------------

def _stale(h: Home) -> list[Path]:
    made = [h.scores / ".staging-run1", h.scores / ".chunks-abc", h.reports / ".v123.x8k2",
            h.root / ".warehouse.duckdb.scratch-k3j9"]      # a killed ingest's scratch catalog
    for p in made:
        p.mkdir(parents=True)
        (p / "part").write_text("x")
    (h.reports / ".v123.old").mkdir()
    return made


def test_stale_staging_is_removed_only_when_no_process_works_on_the_home(tmp_path):
    h = Home.resolve(tmp_path / "home")
    h.root.mkdir(parents=True)
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import sys, time
        from flows.hygiene import hold_home
        from warehouse.home import Home
        hold_home(Home.resolve({str(h.root)!r}))
        print("held", flush=True)
        time.sleep(60)
    """)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        made = _stale(h)
        assert hygiene.hold_home(h) == []  # another process works on the home: nothing touched
        assert all(p.exists() for p in made)
        hygiene.release_home(h)
    finally:
        holder.kill()
        holder.wait()
    assert sorted(hygiene.hold_home(h)) == sorted(made)  # the holder died (as with kill -9): stale
    hygiene.release_home(h)
    assert (h.reports / ".v123.old").exists()  # a report backup is not staging


def test_process_pool_workers_die_with_their_parent(tmp_path):
    script = textwrap.dedent("""
        import os, time, multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        from flows.hygiene import die_with_parent
        pool = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"), initializer=die_with_parent)
        print(pool.submit(os.getpid).result(), flush=True)
        time.sleep(60)
    """)
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    worker = int(parent.stdout.readline())
    os.kill(parent.pid, signal.SIGKILL)
    parent.wait()
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        try:
            os.kill(worker, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        os.kill(worker, signal.SIGKILL)
        pytest.fail("the worker outlived its killed parent")


# --- bad settings and errors at the boundary -----------------------------------------------------

@pytest.mark.parametrize("env,needle", [
    ({"HOMERISK_LOCK_TIMEOUT": "abc"}, "HOMERISK_LOCK_TIMEOUT='abc'"),
    ({"HOMERISK_LOCK_TIMEOUT": "-5"}, "HOMERISK_LOCK_TIMEOUT='-5'"),
    ({"HOMERISK_DUCKDB_MEMORY": "1KB"}, "HOMERISK_DUCKDB_MEMORY='1KB'"),
    ({"HOMERISK_DUCKDB_MEMORY": "lots"}, "HOMERISK_DUCKDB_MEMORY='lots'"),
    ({"PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS": "soon"}, "PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS='soon'"),
    ({"PREFECT_API_URL": "localhost:4200"}, "PREFECT_API_URL='localhost:4200'"),
])
def test_bad_environment_is_refused_up_front(home, env, needle):
    proc = subprocess.run([CLI, "priors", "list", "--home", str(home)], env=dict(os.environ, **env),
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    assert needle in one_sentence(proc.stderr)


def test_lock_timeout_no_longer_fails_at_import():
    proc = subprocess.run([sys.executable, "-c", "import warehouse.db, warehouse.ingest"],
                          env=dict(os.environ, HOMERISK_LOCK_TIMEOUT="abc"), capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_home_that_is_a_file_is_one_sentence(tmp_path):
    file = tmp_path / "not-a-folder"
    file.write_text("x")
    for args, env in ((["--home", str(file)], {}), ([], {"HOMERISK_HOME": str(file)})):
        proc = subprocess.run([CLI, "priors", "list", *args], env=dict(os.environ, **env), capture_output=True,
                              text=True, timeout=120)
        assert proc.returncode == 1
        assert "is a file, not a folder" in one_sentence(proc.stderr)


def test_serve_port_out_of_range_is_a_usage_error(home):
    result = CliRunner().invoke(cli, ["serve", "--port", "99999", "--home", str(home)])
    assert result.exit_code == 2 and "99999" in result.output


def test_unreachable_prefect_api_url_is_one_sentence(tmp_path):
    h = _write_home_with_data(tmp_path / "home")
    proc = subprocess.run([CLI, "priors", "build", "--home", str(h.root)], capture_output=True, text=True,
                          env=dict(os.environ, PREFECT_API_URL="http://127.0.0.1:9/api"), timeout=300)
    assert proc.returncode == 1
    assert "PREFECT_API_URL=http://127.0.0.1:9/api does not answer" in one_sentence(proc.stderr)


@pytest.mark.parametrize("error,needle", [
    (OSError(errno.ENOSPC, "No space left on device", "/h/scores/x.parquet"), "No space left on the disk while writing /h/scores/x.parquet"),
    (OSError(errno.EROFS, "Read-only file system", "/h/priors"), "Cannot write /h/priors (Read-only file system)"),
    (OSError(errno.EFBIG, "File too large", "/h/w.duckdb"), "size limit was reached while writing /h/w.duckdb"),
    (PermissionError(errno.EACCES, "Permission denied", "/h/reports"), "Cannot write /h/reports"),
    (MemoryError(), "Out of memory"),
    (ValueError("could not convert string to float: 'x'"), "Invalid value: could not convert"),
])
def test_core_errors_become_one_sentence_naming_the_file(home, monkeypatch, error, needle):
    import priors.manifests

    def broken(self):
        raise error

    monkeypatch.setattr(priors.manifests.Manifests, "list", broken)
    result = CliRunner().invoke(cli, ["priors", "list", "--home", str(home)])
    assert result.exit_code == 1
    assert needle in one_sentence(result.output)
    assert result.exception is None or isinstance(result.exception, SystemExit)


def test_duckdb_and_csv_errors_are_described():
    import csv

    import duckdb

    assert describe_error(duckdb.OutOfMemoryException("Out of Memory Error: failed to allocate")).startswith(
        "DuckDB ran out of memory")
    assert describe_error(csv.Error("field larger than field limit")).startswith("A CSV file could not be read")
