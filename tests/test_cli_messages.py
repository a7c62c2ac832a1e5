"""What a new user reads: a mistyped command gets the closest one, every option of ``priors build`` has
help text."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from click.testing import CliRunner

from flows.cli import cli

CLI = str(Path(sys.executable).with_name("homerisk"))


def _hr(*args):
    return subprocess.run([CLI, *args], capture_output=True, text=True, timeout=120)


def test_a_mistyped_command_gets_the_closest_one():
    scor = _hr("scor")
    assert scor.returncode == 2 and scor.stdout == ""
    assert scor.stderr.strip() == "homerisk: No such command 'scor' (did you mean 'score'?); see 'homerisk --help'."
    buld = _hr("priors", "buld")
    assert buld.returncode == 2 and "did you mean 'build'?" in buld.stderr and "homerisk priors --help" in buld.stderr
    far = _hr("zzzz")
    assert far.returncode == 2 and "did you mean" not in far.stderr and "No such command 'zzzz'" in far.stderr


def test_every_priors_build_option_says_what_it_does():
    build = cli.get_command(None, "priors").get_command(None, "build")
    undocumented = [p.opts[0] for p in build.params if isinstance(p, type(build.params[0])) and not p.help]
    assert undocumented == []
    text = " ".join(CliRunner().invoke(cli, ["priors", "build", "--help"]).output.split())
    assert "empirical-bayes (pulled" in text and "--allow-synthetic-mix" in text and "--sources" in text
