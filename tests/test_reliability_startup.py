"""Issue 27 item 9: Ctrl-C during start-up (the first 50 ms, while modules import) printed a 20–30 line
``KeyboardInterrupt`` traceback. Now the console script's module installs the handler on its first line,
and until the command runs a signal ends the process at once in one line, exit 130 (SIGTERM 143). The
moments are made deterministic: the process signals itself at them."""
from __future__ import annotations

import signal
import subprocess
import sys

import pytest

MESSAGE = "homerisk: interrupted; nothing half-written was left behind."


def run(code: str, tmp_path, *args) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=60,
                          cwd=tmp_path)


@pytest.mark.parametrize("signum, exit_code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_right_after_the_first_line_is_one_line(tmp_path, signum, exit_code):
    code = (f"import flows.entry, os, signal; os.kill(os.getpid(), {int(signum)}); "
            "import pandas, click; from flows.entry import main; main()")
    done = run(code, tmp_path, "priors", "list", "--home", str(tmp_path / "home"))
    assert (done.returncode, done.stderr, done.stdout) == (exit_code, MESSAGE + "\n", "")


def test_a_signal_in_the_middle_of_an_import_is_one_line(tmp_path):
    (tmp_path / "heavy_start.py").write_text("import os, signal\nos.kill(os.getpid(), signal.SIGINT)\nimport duckdb, pandas\n")
    code = "import sys; sys.path.insert(0, '.'); import flows.entry; import heavy_start; flows.entry.main()"
    done = run(code, tmp_path, "priors", "list")
    assert (done.returncode, done.stderr) == (130, MESSAGE + "\n")


def test_a_signal_while_main_imports_its_helpers_is_one_line(tmp_path):
    """``python -c 'from flows.cli import main; main()'`` (the tests' way in): main's own start is covered too."""
    code = ("import os, signal, flows.cli.common as c; real = c.fail\n"
            "def hook(*a, **k): return real(*a, **k)\n"
            "from flows import interrupts; orig = interrupts.starting\n"
            "def starting():\n    orig(); os.kill(os.getpid(), signal.SIGINT); import pandas\n"
            "interrupts.starting = starting\n"
            "from flows.cli import main; main()")
    done = run(code, tmp_path, "priors", "list")
    assert (done.returncode, done.stderr) == (130, MESSAGE + "\n")


def test_the_console_script_module_runs_the_cli(tmp_path):
    done = run("from flows.entry import main; main()", tmp_path, "--help")
    assert done.returncode == 0 and "homerisk" in done.stdout and done.stderr == ""


def test_a_signal_after_the_command_ended_keeps_its_exit_code(tmp_path):
    """``make stress`` (12 rounds): a ``priors build`` sent SIGTERM as it was shutting down exited -15.
    The interpreter's shutdown puts back the default action before the libraries' teardown; a
    finished command now ignores signals, so it exits 0 (or 143 when the signal came before)."""
    import os
    import time
    from pathlib import Path

    cli = str(Path(sys.executable).with_name("homerisk"))
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    codes = []
    for delay in (0.02, 0.05) * 3:
        p = subprocess.Popen([cli, "priors", "list", "--home", str(tmp_path / "home"), "--json"], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        assert p.stdout.read(1)                       # its output is out: it is ending
        time.sleep(delay)
        os.kill(p.pid, signal.SIGTERM)
        p.communicate(timeout=60)
        codes.append(p.returncode)
    assert set(codes) <= {0, 143}, codes
