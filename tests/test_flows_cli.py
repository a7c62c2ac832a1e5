"""The CLI's work commands: without PREFECT_API_URL the core runs in the command's own process (no Prefect
import, no server, nothing in $HOME/prefect); with it, each runs as its flow on that server, recorded there."""
from __future__ import annotations

import json
import os
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

CLI = str(Path(sys.executable).with_name("homerisk"))


@pytest.fixture(scope="module")
def prefect_server(tmp_path_factory):
    """A Prefect server of its own (the way a user runs one), on a free port; its Prefect home."""
    from flows import prefect_server

    prefect_home = tmp_path_factory.mktemp("server") / "prefect"
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    process, api_url = prefect_server.start(prefect_home, port)
    yield api_url, prefect_home
    prefect_server.stop(process, prefect_home)


def _hr(home: Path, *args, api_url: str | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, PREFECT_SERVER_ANALYTICS_ENABLED="false", DO_NOT_TRACK="1")
    for key in ("PREFECT_API_URL", "PREFECT_HOME"):
        env.pop(key, None)
    if api_url:
        env["PREFECT_API_URL"] = api_url
    return subprocess.run([CLI, *map(str, args), "--home", str(home)], capture_output=True, text=True, env=env,
                          timeout=300)


def _runs(prefect_home: Path, expected: list) -> list[tuple[str, str]]:
    """Flow runs in the server's database (it may still be finishing after the command)."""
    for _ in range(50):
        with sqlite3.connect(prefect_home / "prefect.db") as db:
            runs = db.execute("select f.name, r.state_type from flow_run r join flow f on f.id = r.flow_id "
                              "order by r.created").fetchall()
        if runs[-len(expected):] == expected:
            return runs[-len(expected):]
        time.sleep(0.2)
    return runs


def _ingest_build_report(tmp_path, home: Path, api_url: str | None = None) -> None:
    from demo_data.neiss import write_neiss_export

    export = write_neiss_export(tmp_path / "export.csv", 400, 5, style="yearly")
    ingest = _hr(home, "ingest", export, "--profile", "neiss", "--json", api_url=api_url)
    assert ingest.returncode == 0, ingest.stderr
    assert json.loads(ingest.stdout)["batches"][0]["rows_read"] == 400 and ingest.stderr == ""
    build = _hr(home, "priors", "build", "--json", api_url=api_url)
    assert build.returncode == 0, build.stderr
    version = json.loads(build.stdout)["version"]
    report = _hr(home, "report", "--prior", "latest", "--json", api_url=api_url)
    assert report.returncode == 0, report.stderr
    assert json.loads(report.stdout)["path"] == str(home / "reports" / version / "index.html")


NO_PREFECT = """
import sys
from flows.cli import main
sys.argv = ["homerisk", *sys.argv[1:]]
try:
    main()
except SystemExit as done:
    assert not done.code, done.code
print(sorted(m for m in sys.modules if m == "prefect" or m.startswith("prefect.")))
"""


def test_without_prefect_api_url_work_commands_run_the_core_and_import_no_prefect(tmp_path):
    home = tmp_path / "home"
    _ingest_build_report(tmp_path, home)
    assert not (home / "prefect").exists()                     # no server, no Prefect database
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    for args in (["priors", "build", "--json"], ["report", "--prior", "latest", "--json"],
                 ["ingest", str(tmp_path / "export.csv"), "--profile", "neiss", "--json"]):
        done = subprocess.run([sys.executable, "-c", NO_PREFECT, *args, "--home", str(home)], env=env,
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        assert done.stdout.strip().splitlines()[-1] == "[]", (args, done.stdout[-500:])


@pytest.mark.prefect
def test_with_prefect_api_url_work_commands_are_recorded_as_flow_runs(tmp_path, prefect_server):
    api_url, prefect_home = prefect_server
    home = tmp_path / "home"
    _ingest_build_report(tmp_path, home, api_url)
    expected = [("ingest", "COMPLETED"), ("build-priors", "COMPLETED"), ("report", "COMPLETED")]
    assert _runs(prefect_home, expected) == expected
    assert not (home / "prefect" / "prefect.db").exists()      # recorded on the user's server, not in the home


@pytest.mark.prefect
def test_a_user_error_inside_a_flow_is_one_sentence_and_a_failed_run(tmp_path, prefect_server):
    api_url, prefect_home = prefect_server
    home = tmp_path / "home"
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    bad = _hr(home, "ingest", empty, "--profile", "neiss-decoded", "--json", api_url=api_url)
    assert bad.returncode == 1 and bad.stdout == ""
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("homerisk: ") and "empty.csv" in lines[0]
    assert "Traceback" not in bad.stderr
    assert _runs(prefect_home, [("ingest", "FAILED")]) == [("ingest", "FAILED")]


def test_a_prefect_api_url_that_does_not_answer_is_one_sentence(tmp_path):
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    bad = _hr(tmp_path / "home", "priors", "build", "--json", api_url=f"http://127.0.0.1:{port}/api")
    assert bad.returncode == 1 and "does not answer" in bad.stderr and "Traceback" not in bad.stderr
