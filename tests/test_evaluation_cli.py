"""``homerisk evaluate`` on a small run folder: --json, run lookup, one-sentence errors."""
from __future__ import annotations

import json

from click.testing import CliRunner

from evaluation_fakes import standard_case
from flows.cli import cli


def test_evaluate_json_and_latest(tmp_path):
    run_dir, annotations = standard_case(tmp_path)       # the run lives in tmp_path/scores
    result = CliRunner().invoke(cli, ["evaluate", "--run", "latest", "--annotations", str(annotations),
                                      "--home", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert out["binary_accuracy"] == 1.0 and out["confusion"]["matrix"] == [[1, 0], [0, 2]]
    assert set(out["per_mode"]) == {"paper", "damped"} and out["evaluation_json"].endswith("evaluation.json")

    human = CliRunner().invoke(cli, ["evaluate", "--run", "run-1", "--annotations", str(annotations),
                                     "--home", str(tmp_path)])
    assert human.exit_code == 0 and "[damped] binary accuracy 0.333" in human.stdout


def test_evaluate_errors_are_one_sentence(tmp_path):
    run_dir, annotations = standard_case(tmp_path)
    missing = CliRunner().invoke(cli, ["evaluate", "--run", "nope", "--annotations", str(annotations), "--home", str(tmp_path)])
    assert missing.exit_code == 1 and "Run 'nope' was found neither" in missing.stderr and "Traceback" not in missing.output
    bad = tmp_path / "bad.jsonl"; bad.write_text("{oops\n")
    broken = CliRunner().invoke(cli, ["evaluate", "--run", "latest", "--annotations", str(bad), "--home", str(tmp_path), "--json"])
    assert broken.exit_code == 1 and "bad.jsonl line 1 is not valid JSON" in broken.stderr and broken.stdout == ""
    empty_home = tmp_path / "empty"; empty_home.mkdir()
    none = CliRunner().invoke(cli, ["evaluate", "--run", "latest", "--annotations", str(annotations), "--home", str(empty_home)])
    assert none.exit_code == 1 and "no score run" in none.stderr
