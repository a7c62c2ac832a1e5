"""The README's "On real data" section, run as written in a fresh data home against the real samples
(../shared/data; skipped when absent), so that the README cannot drift from the code.

Every fenced block of the section is marked ``<!-- readme-check: run | parse | skip (why) -->``:
``run`` blocks are run line by line from the clone (shell lines through bash, Python blocks through
the venv's Python), each command must exit 0 without a traceback; ``parse`` blocks (a network, a
person at the screen, a server) must parse as homerisk command lines. The only substitutions: the
data home ``var/real`` becomes a fresh temp folder, ``.venv/bin/`` the venv running the tests, and
the placeholders ``VERSION_A``/``VERSION_B`` (the older and the newer of the two versions listed)
and ``RUN`` (the run the previous command printed). The figures the README states are checked
against what the commands print: knife cut 207 of 220, stove fire 23 of 41 with its unstable
national estimate 935.

``HOMERISK_README_TIMES=FILE`` writes each command's wall time there; ``HOMERISK_README_HOME=DIR`` (a
folder that does not exist yet, e.g. ``var/real`` itself after ``make demo``) is used instead of the
temp folder."""
from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import ROOT, shared_file

pytestmark = pytest.mark.slow
RUN_TIMEOUT_S = 1500          # it took 392 s on the 2-core machine beside five other test runs
VENV_BIN = Path(sys.executable).parent
BLOCK = re.compile(r"<!-- readme-check: (run|parse|skip)(?: \(([^)]*)\))? -->\n```(\w*)\n(.*?)```", re.S)


def section() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start = text.index("## On real data")
    end = text.index("\n## ", start + 1)
    return text[start:end]


def blocks() -> list[tuple[str, str, str, str]]:
    """(mark, why, language, body) of each fenced block of the section; every block is marked."""
    found = BLOCK.findall(section())
    assert 2 * len(found) == section().count("```"), "a fenced block of 'On real data' has no readme-check mark"
    return found


def test_every_block_of_the_section_is_marked():
    marks = [b[0] for b in blocks()]
    assert marks.count("run") >= 3 and "parse" in marks
    assert all(why for mark, why, *_ in blocks() if mark == "skip")


def _command_lines(body: str) -> list[str]:
    return [line.strip() for line in body.splitlines() if line.strip() and not line.strip().startswith("#")]


def test_the_network_and_server_lines_parse_as_commands():
    import click

    from flows.cli import cli

    lines = [line for mark, _, _, body in blocks() if mark == "parse" for line in _command_lines(body)]
    assert lines
    for line in lines:
        args = shlex.split(line, comments=True)
        assert args[0] == "$H", line
        command, ctx = cli, cli.make_context("homerisk", args[1:])
        while isinstance(command, click.Group):       # unknown commands or options, missing arguments raise
            unparsed = [*getattr(ctx, "_protected_args", []), *ctx.args]     # click ≥ 8.2 keeps the name apart
            name, command, rest = command.resolve_command(ctx, unparsed)
            ctx = command.make_context(name, rest, parent=ctx)


class Session:
    """The section's shell state: variables set by its lines, placeholders, each command's outcome."""

    def __init__(self, home: Path):
        self.home = home
        self.env = {k: v for k, v in os.environ.items() if k not in ("PREFECT_API_URL", "PREFECT_HOME", "HOMERISK_HOME")}
        self.env.update(PREFECT_SERVER_ANALYTICS_ENABLED="false", DO_NOT_TRACK="1")
        self.outputs: list[tuple[str, str]] = []
        self.times: list[tuple[str, float]] = []

    def substitute(self, line: str) -> str:
        line = line.replace("var/real", str(self.home)).replace(".venv/bin/", f"{VENV_BIN}/")
        if "VERSION_A" in line or "VERSION_B" in line:
            versions = [v["version"] for v in json.loads(self.run_quiet("$H priors list --json"))["versions"]]
            line = line.replace("VERSION_A", versions[1]).replace("VERSION_B", versions[0])
        if re.search(r"\bRUN\b", line):
            line = re.sub(r"\bRUN\b", json.loads(self.outputs[-1][1])["run"], line)
        return line

    def run_quiet(self, line: str) -> str:
        done = subprocess.run(["bash", "-c", line], cwd=ROOT, env=self.env, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, (line, done.stderr)
        return done.stdout

    def shell(self, line: str) -> str:
        assignment = re.fullmatch(r"(?:export\s+)?([A-Z_]+)=(\S+)(?:\s+#.*)?", line)
        if assignment:
            self.env[assignment.group(1)] = self.substitute(assignment.group(2))
            return ""
        command = self.substitute(line)
        started = time.perf_counter()
        done = subprocess.run(["bash", "-c", command], cwd=ROOT, env=self.env, capture_output=True, text=True,
                              timeout=600)
        self.times.append((line, time.perf_counter() - started))
        assert done.returncode == 0, (line, done.stderr)
        assert "Traceback" not in done.stderr + done.stdout, (line, done.stderr)
        self.outputs.append((line, done.stdout))
        return done.stdout

    def python(self, body: str) -> str:
        started = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", self.substitute(body)], cwd=ROOT, env=self.env,
                              capture_output=True, text=True, timeout=300)
        self.times.append(("(the DuckDB snippet)", time.perf_counter() - started))
        assert done.returncode == 0, done.stderr
        self.outputs.append(("python", done.stdout))
        return done.stdout

    def printed(self, command_start: str) -> str:
        return next(out for line, out in self.outputs if line.startswith(command_start))


@pytest.mark.timeout(RUN_TIMEOUT_S)
def test_the_real_data_section_runs_as_written(tmp_path):
    shared_file("neiss", "neiss_2017_2021_sample_10000.csv")
    shared_file("neiss", "neiss_fmt_codes.csv")
    shared_file("nyu", "frames")
    home = Path(os.environ.get("HOMERISK_README_HOME") or tmp_path / "real").resolve()
    assert not home.exists(), f"{home} is not a fresh home"
    session = Session(home)
    for mark, _, language, body in blocks():
        if mark != "run":
            continue
        if language == "python":
            session.python(body)
        else:
            for line in _command_lines(body):
                session.shell(line)
    if os.environ.get("HOMERISK_README_TIMES"):
        Path(os.environ["HOMERISK_README_TIMES"]).write_text(json.dumps(session.times, indent=1))

    ingest = json.loads(session.printed("$H ingest ../shared"))["batches"][0]
    assert (ingest["rows_loaded"], ingest["synthetic"]) == (10000, False)
    first, again = (json.loads(out) for line, out in session.outputs if line.startswith("$H priors build --json"))
    assert first["published"] and not again["published"] and first["version"] == again["version"]
    assert first["reports"] == 10000                                  # the sample alone, nothing synthetic
    assert re.search(r"^knife\s+cut\s+207\s+220\s", session.printed("$H priors show latest --object knife "), re.M)
    assert "knife cut 207 of 220" in section()
    stove = session.printed("$H priors show latest --object stove")
    line = next(x for x in stove.splitlines() if re.match(r"stove\s+fire\s", x))
    assert re.match(r"stove\s+fire\s+23\s+41\s", line) and "935 (95% CI 479–1,390) unstable" in line, line
    assert "935 (95% CI 479–1,390) unstable" in section()                # what the README says it prints
    duck = session.printed("python")
    # 2 versions × 3 types and the eight-type (hazards) version × 8, population all
    assert sum(1 for x in duck.splitlines() if "│ knife" in x) == 2 * 3 + 8
    assert sum(bool(re.search(r"│ cut\s+│\s+207 │\s+220 │", x)) for x in duck.splitlines()) == 3
    report = json.loads(session.printed("$H score ../shared/data/nyu/frames --prior latest --json"))
    assert report["scenes"] == 2
    household = session.outputs[-1][1]
    assert household.startswith("household: ") and "scene " in household
    html = next(iter((home / "reports").glob("*/index.html"))).read_text()
    assert 'id="synthetic"' not in html and "synthetic_neiss" not in html          # real inputs, real frames
