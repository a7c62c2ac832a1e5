"""8 commands at once on one home (ingest, priors build, score, report, evaluate, beside a running
``serve``), with SIGINT/SIGTERM and ``kill -9`` injected: no traceback, nothing lost, nothing left.

Two rounds here (a few minutes on 2 busy cores); ``make stress`` runs twelve. See ``bench.tools.stress``.
"""
import json
import subprocess
import sys
from pathlib import Path

import pytest


@pytest.mark.stress
@pytest.mark.prefect
def test_eight_commands_at_once_on_one_home(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "bench.tools.stress", "--processes", "8", "--rounds", "2",
                           "--home", str(tmp_path / "home")], cwd=Path(__file__).resolve().parent.parent, capture_output=True,
                          text=True, timeout=1200)
    result = json.loads(proc.stdout)
    assert result["problems"] == [], result["problems"]
    assert proc.returncode == 0
    assert result["tracebacks"] == 0 and result["data_lost"] == 0
    # up to 3 signals are planned over two rounds; a victim that finishes before its delay gets none
    assert result["faults_injected"] >= 1
    assert result["versions_verified"] >= 1 and result["runs_complete"] >= 1
    assert result["leftovers"] == {**result["leftovers"], "staging_left": 0, "server_left": False}
    assert result["signal_exit_max_s"] is None or result["signal_exit_max_s"] < 2.0
