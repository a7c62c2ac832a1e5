"""The CLI's work commands run through the flows: each run is recorded in $HOME/prefect, errors stay one sentence."""
from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

CLI = str(Path(sys.executable).with_name("homerisk"))


def _hr(home: Path, *args) -> subprocess.CompletedProcess:
    env = dict(os.environ, PREFECT_SERVER_ANALYTICS_ENABLED="false", DO_NOT_TRACK="1")
    for key in ("PREFECT_API_URL", "PREFECT_HOME"):
        env.pop(key, None)
    return subprocess.run([CLI, *map(str, args), "--home", str(home)], capture_output=True, text=True, env=env,
                          timeout=300)


def _runs(home: Path, expected: list) -> list[tuple[str, str]]:
    """Flow runs in the home's Prefect database (the server may still be finishing after the command)."""
    for _ in range(50):
        with sqlite3.connect(home / "prefect" / "prefect.db") as db:
            runs = db.execute("select f.name, r.state_type from flow_run r join flow f on f.id = r.flow_id "
                              "order by r.created").fetchall()
        if runs == expected:
            break
        time.sleep(0.2)
    return runs


def test_work_commands_are_recorded_as_flow_runs(tmp_path):
    from demo_data.neiss import write_neiss_export

    home = tmp_path / "home"
    export = write_neiss_export(tmp_path / "export.csv", 400, 5, style="yearly")
    ingest = _hr(home, "ingest", export, "--profile", "neiss", "--json")
    assert ingest.returncode == 0, ingest.stderr
    assert json.loads(ingest.stdout)["batches"][0]["rows_read"] == 400 and ingest.stderr == ""
    build = _hr(home, "priors", "build", "--json")
    assert build.returncode == 0, build.stderr
    version = json.loads(build.stdout)["version"]
    report = _hr(home, "report", "--prior", "latest", "--json")
    assert report.returncode == 0, report.stderr
    assert json.loads(report.stdout)["path"] == str(home / "reports" / version / "index.html")
    expected = [("ingest", "COMPLETED"), ("build-priors", "COMPLETED"), ("report", "COMPLETED")]
    assert _runs(home, expected) == expected


def test_a_user_error_inside_a_flow_is_one_sentence_and_a_failed_run(tmp_path):
    home = tmp_path / "home"
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    bad = _hr(home, "ingest", empty, "--profile", "neiss-decoded", "--json")
    assert bad.returncode == 1 and bad.stdout == ""
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("homerisk: ") and "empty.csv" in lines[0]
    assert "Traceback" not in bad.stderr
    assert _runs(home, [("ingest", "FAILED")]) == [("ingest", "FAILED")]
