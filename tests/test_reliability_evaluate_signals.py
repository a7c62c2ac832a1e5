"""Issue 27 item 14: SIGINT and SIGTERM to ``priors evaluate`` were reported ignored until it finished
(3–6 s later, exit 0). The signal is sent at fixed points of the computation (the process signals itself
from inside the DuckDB read and inside the cross-validation, which is then made to run for a minute):
the command ends within 2 s with the one line and exit 130 / 143."""
from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

import pytest

MESSAGE = "homerisk: interrupted; nothing half-written was left behind."
SCRIPT = textwrap.dedent("""
    import os, signal, sys, time
    import priors.evaluate as ev
    where, signum = sys.argv[1], int(sys.argv[2])
    real = getattr(ev, where)

    def patched(*args, **kwargs):
        sys.stderr.write(f"at {time.monotonic()}\\n")      # the moment, for the test's clock
        sys.stderr.flush()
        os.kill(os.getpid(), signum)
        deadline = time.monotonic() + 60                     # a long evaluation: the work goes on and on
        while time.monotonic() < deadline:
            out = real(*args, **kwargs)
        return out

    setattr(ev, where, patched)
    sys.argv = ["homerisk", "priors", "evaluate", "--home", sys.argv[3], "--json"]
    from flows.cli import main
    main()
""")


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    from demo_data.neiss import write_neiss_export
    from warehouse.ingest import ingest_files

    root = tmp_path_factory.mktemp("evaluate") / "home"
    ingest_files(root / "warehouse.duckdb", [write_neiss_export(root.parent / "s.csv", 3000, 0, style="yearly")], "neiss")
    return root


@pytest.mark.parametrize("where", ["load_cases", "cross_validate"])
@pytest.mark.parametrize("signum, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_priors_evaluate_ends_within_two_seconds_of_a_signal(home, where, signum, code):
    proc = subprocess.run([sys.executable, "-c", SCRIPT, where, str(int(signum)), str(home)], capture_output=True,
                          text=True, timeout=90)
    ended = time.monotonic()
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == code, proc.stderr[-2000:]
    assert lines[0].startswith("at ") and lines[1:] == [MESSAGE] and proc.stdout == ""
    assert ended - float(lines[0][3:]) < 2.0 + 0.5           # + the interpreter's exit and the pipe
