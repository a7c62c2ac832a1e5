"""Issue 27 item 3 for ``homerisk serve``'s server record (``$HOME/prefect/server.json``): a record
naming a dead pid, a pid reused by another process, or garbage is not ours and is replaced; a server
whose ``serve`` was killed is stopped and replaced; no work command reads the record, so none waits
on it; and ``serve`` starts cleanly right after a ``kill -9`` of the previous one."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flows import prefect_server
from flows.runtime import healthy
from warehouse.errors import UserError

CLI = str(Path(sys.executable).with_name("homerisk"))


@pytest.fixture
def taken_port():
    """A port held by a listener that never answers: ``start`` stops at it with its own sentence,
    after the record was judged and before any server starts."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen(1)
        yield sock.getsockname()[1]


def _process(*argv: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", "import time; time.sleep(120)", *argv],
                            start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def _dead_pid() -> int:
    done = subprocess.Popen(["true"])
    done.wait()
    return done.pid


def _write_record(prefect_home: Path, text: str) -> None:
    prefect_home.mkdir(parents=True, exist_ok=True)
    (prefect_home / "server.json").write_text(text)


@pytest.mark.parametrize("kind", ["dead pid", "foreign pid", "other home's server", "garbage", "wrong shape"])
def test_a_record_that_is_not_this_homes_server_is_ignored_and_nothing_is_killed(tmp_path, taken_port, kind):
    prefect_home = tmp_path / "home" / "prefect"
    foreign = _process("-m", "flows.prefect_server", "--parent", str(os.getpid()),
                       "--prefect-home", str(tmp_path / "other" / "prefect")) if kind == "other home's server" \
        else _process("sleep-like")
    try:
        pid = _dead_pid() if kind == "dead pid" else foreign.pid
        text = {"garbage": "\x00{not json", "wrong shape": json.dumps([pid])}.get(
            kind, json.dumps({"api_url": f"http://127.0.0.1:{taken_port}/api", "pid": pid}))
        _write_record(prefect_home, text)
        assert prefect_server.read_record(prefect_home) is None
        with pytest.raises(UserError, match=f"^Port {taken_port} on 127.0.0.1 is not available"):
            prefect_server.start(prefect_home, taken_port)
        assert foreign.poll() is None                     # judged not ours: left alone
    finally:
        foreign.kill()
        foreign.wait()


def test_a_server_whose_serve_was_killed_is_stopped_and_one_whose_serve_runs_refuses(tmp_path, taken_port):
    prefect_home = tmp_path / "home" / "prefect"
    for serve_pid, refused in ((os.getpid(), True), (_dead_pid(), False)):
        server = _process("-m", "flows.prefect_server", "--fd", "3", "--parent", str(serve_pid),
                          "--prefect-home", str(prefect_home))
        try:
            _write_record(prefect_home, json.dumps({"api_url": "http://127.0.0.1:1/api", "pid": server.pid}))
            assert prefect_server.read_record(prefect_home)["serve_pid"] == serve_pid
            expected = (f"`homerisk serve` already runs for {prefect_home.parent} (pid {serve_pid}," if refused
                        else f"Port {taken_port} on 127.0.0.1 is not available")
            started = time.monotonic()
            with pytest.raises(UserError) as err:
                prefect_server.start(prefect_home, taken_port)
            assert str(err.value).startswith(expected)
            assert (server.poll() is None) == refused        # the orphan was stopped (SIGTERM), at once
            assert time.monotonic() - started < 5
        finally:
            server.kill()
            server.wait()


def test_a_folder_in_the_records_place_is_one_sentence(tmp_path, taken_port):
    prefect_home = tmp_path / "home" / "prefect"
    (prefect_home / "server.json").mkdir(parents=True)
    with pytest.raises(UserError, match="server.json is a folder, where `homerisk serve` keeps"):
        prefect_server.start(prefect_home, _free_port())


def test_no_work_command_reads_the_record_so_none_waits_on_it(tmp_path, taken_port):
    """The attack's record: a reused pid and a server that accepts but never answers. A real
    ``homerisk ingest`` neither waits on it nor touches it."""
    from tests.warehouse_helpers import neiss_row, write_rows

    home = tmp_path / "home"
    foreign = _process("sleep-like")
    try:
        record = json.dumps({"api_url": f"http://127.0.0.1:{taken_port}/api", "pid": foreign.pid})
        _write_record(home / "prefect", record)
        path = write_rows(tmp_path / "a.csv", [neiss_row(str(i)) for i in range(1, 4)])
        env = {k: v for k, v in os.environ.items() if k not in ("PREFECT_API_URL", "PREFECT_HOME")}
        started = time.monotonic()
        done = subprocess.run([CLI, "ingest", str(path), "--profile", "neiss", "--home", str(home)],
                              capture_output=True, text=True, timeout=120, env=env)
        took = time.monotonic() - started
        assert done.returncode == 0, done.stderr
        print(f"ingest beside a stale server record: {took:.1f} s")
        assert took < 30, f"ingest took {took:.1f} s beside a stale server record"
        assert (home / "prefect" / "server.json").read_text() == record and foreign.poll() is None
    finally:
        foreign.kill()
        foreign.wait()


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _serve(home: Path, port: int) -> subprocess.Popen:
    env = dict(os.environ, PREFECT_SERVER_ANALYTICS_ENABLED="false", DO_NOT_TRACK="1")
    for key in ("PREFECT_API_URL", "PREFECT_HOME"):
        env.pop(key, None)
    return subprocess.Popen([CLI, "serve", "--home", str(home), "--port", str(port)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _serving(serve: subprocess.Popen, home: Path, not_pid: int | None, deadline: float) -> dict:
    """The record of ``serve``'s server once it answers (and is not the one of ``not_pid``)."""
    while True:
        assert serve.poll() is None, serve.stderr.read()
        assert time.monotonic() < deadline, "serve's server did not come up in time"
        record = prefect_server.read_record(home / "prefect")
        if record and record["pid"] != not_pid and healthy(record["api_url"]):
            return record
        time.sleep(0.2)


@pytest.mark.slow
@pytest.mark.prefect
def test_serve_starts_cleanly_right_after_a_kill_9_of_the_previous_one(tmp_path):
    home = tmp_path / "home"
    port = _free_port()
    first = _serve(home, port)
    try:
        launched = time.monotonic()
        old = _serving(first, home, None, launched + 150)
        print(f"serve answered {time.monotonic() - launched:.1f} s after its start")
        os.kill(first.pid, signal.SIGKILL)
        first.wait()
        killed = time.monotonic()
        second = _serve(home, port)                         # at once: the old server is still up
        try:
            new = _serving(second, home, old["pid"], killed + 150)
            print(f"serve answered again {time.monotonic() - killed:.1f} s after the kill -9")
            assert new["api_url"] == old["api_url"] and not prefect_server.pid_alive(old["pid"])
        finally:
            os.killpg(second.pid, signal.SIGTERM)
            second.wait(timeout=40)
        assert second.returncode == 0, second.stderr.read()
        assert not (home / "prefect" / "server.json").exists() and not healthy(new["api_url"])
    finally:
        if first.poll() is None:
            first.kill()
