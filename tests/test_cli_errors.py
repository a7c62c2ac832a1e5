"""Usage mistakes come out as one sentence on stderr with a non-zero exit, never a usage dump."""
import subprocess
import sys

import pytest

CASES = [
    (["score", "scenes.json", "--threshold", "x"], "'--threshold'"),
    (["priors", "build", "--smoothing", "bogus"], "'--smoothing'"),
    (["nosuch"], "No such command"),
    (["export", "costmap", "--run", "latest", "--resolution", "x"], "'--resolution'"),
]


@pytest.mark.parametrize("args,needle", CASES)
def test_usage_mistake_is_one_sentence(args, needle, home):
    proc = subprocess.run([sys.executable, "-c", "from flows.cli import main; main()", *args, "--home", str(home)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("homerisk: ") and needle in lines[0]
    assert "Traceback" not in proc.stderr and "Usage:" not in proc.stderr


def test_help_and_version_still_exit_zero():
    proc = subprocess.run([sys.executable, "-c", "from flows.cli import main; main()", "--version"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and "homerisk" in proc.stdout
