"""``homerisk report``: --json gives the path; unknown versions and runs are one sentence."""
from __future__ import annotations

import json
from pathlib import Path

from click.testing import CliRunner

from evaluation_fakes import FAKE_REPORTS, publish_fake_prior, standard_case
from flows.cli import cli


def test_report_json_with_latest_run(tmp_path):
    version = publish_fake_prior(tmp_path / "priors", FAKE_REPORTS)
    standard_case(tmp_path)
    quality = tmp_path / "quality.json"
    quality.write_text(json.dumps({"version": version, "params": {"types": ["cut", "fire", "fall"]}, "reports": 23,
                                   "log_loss": {"laplace": {"overall": 0.5}}, "brier": {"laplace": {"overall": 0.2}}}))
    result = CliRunner().invoke(cli, ["report", "--prior", "latest", "--run", "latest", "--quality", str(quality),
                                      "--home", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert out["path"] == str(tmp_path / "reports" / version / "index.html") and out["run"] == "run-1"
    html = Path(out["path"]).read_text()
    assert "laplace (this version)" in html and "0.5000" in html and "0.2000" in html and "Scene s2" in html


def test_report_refuses_quality_of_another_version(tmp_path):
    version = publish_fake_prior(tmp_path / "priors", FAKE_REPORTS)
    quality = tmp_path / "quality.json"
    quality.write_text(json.dumps({"version": "v-older", "log_loss": {"laplace": {"overall": 0.5}}}))
    result = CliRunner().invoke(cli, ["report", "--quality", str(quality), "--home", str(tmp_path), "--json"])
    assert result.exit_code == 1 and result.stdout == "" and "Traceback" not in result.output
    message = result.stderr.strip()
    assert str(quality) in message and "v-older" in message and version in message and message.count(". ") == 0


def test_report_errors(tmp_path):
    publish_fake_prior(tmp_path / "priors", FAKE_REPORTS)
    bad = CliRunner().invoke(cli, ["report", "--prior", "v0", "--home", str(tmp_path)])
    assert bad.exit_code == 1 and "No prior version 'v0'" in bad.stderr and "Traceback" not in bad.output
    no_run = CliRunner().invoke(cli, ["report", "--run", "r9", "--home", str(tmp_path), "--json"])
    assert no_run.exit_code == 1 and "Run 'r9'" in no_run.stderr and no_run.stdout == ""
