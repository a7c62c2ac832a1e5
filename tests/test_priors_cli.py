"""``homerisk priors ...``: one JSON object with --json, one sentence and exit 1 on errors."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from flows.cli import cli
from priors_fakes import make_warehouse, write_vocabulary


@pytest.fixture
def data_home(home, tmp_path):
    make_warehouse(home / "warehouse.duckdb", [
        {"id": f"r{i}", "products": [[464], [666, 279], [1842]][i % 3], "types": [["cut"], ["fire"], ["fall"]][i % 3]}
        for i in range(30)])
    return home


def run(*args, ok=True):
    result = CliRunner().invoke(cli, ["priors", *args], catch_exceptions=False)
    if ok:
        assert result.exit_code == 0, result.output
    return result


def run_json(*args, ok=True):
    result = run(*args, "--json", ok=ok)
    return result, json.loads(result.stdout)


def test_build_list_show_diff_verify_evaluate(data_home, tmp_path):
    h = ["--home", str(data_home)]
    _, built = run_json("build", *h)
    assert built["published"] is True and built["objects"] >= 80 and built["pairs"] == 1
    _, again = run_json("build", *h)
    assert again["version"] == built["version"] and again["published"] is False
    _, other = run_json("build", *h, "--k", "2", "--smoothing", "empirical-bayes", "--pair-smoothing", "shrunk")
    _, listed = run_json("list", *h)
    assert [v["version"] for v in listed["versions"]] == [other["version"], built["version"]]
    _, shown = run_json("show", "latest", "--object", "knife", *h)
    assert shown["manifest"]["version"] == other["version"]
    assert [r["accident_type"] for r in shown["rows"]] == ["cut", "fire", "fall"] and shown["pairs"] == []
    _, diffed = run_json("diff", built["version"], other["version"], *h)
    assert diffed["changed"] and {"a", "b"} <= set(diffed["changed"][0])
    _, verified = run_json("verify", built["version"], *h)
    assert verified == {"version": built["version"], "ok": True, "problems": []}
    _, evaluated = run_json("evaluate", "latest", "--folds", "3", *h)
    assert {"log_loss", "brier", "calibration", "pairs"} <= set(evaluated) and "empirical-bayes" in evaluated["log_loss"]
    _, coverage = run_json("vocabulary", *h)
    assert coverage["reports"] == 30 and coverage["mapped_reports"] == 30
    assert "knife" in run("show", built["version"], *h).output          # the human renderings work too
    assert "published" in run("build", *h).output
    assert "laplace" in run("evaluate", "--folds", "2", *h).output


def test_verify_fails_on_a_changed_byte(data_home):
    h = ["--home", str(data_home)]
    _, built = run_json("build", *h)
    path = data_home / "priors" / "object_risk" / f"version={built['version']}" / "data.parquet"
    data = bytearray(path.read_bytes())
    data[100] ^= 0x01
    path.write_bytes(bytes(data))
    result, out = run_json("verify", "latest", *h, ok=False)
    assert result.exit_code == 1 and out["ok"] is False and "object_risk" in out["problems"][0]


@pytest.mark.parametrize("args, message", [
    (["show", "nope"], "No prior version 'nope'"),
    (["build", "--vocabulary", "/absent.csv"], "Vocabulary file /absent.csv does not exist"),
    (["build", "--roles", "/absent-roles.csv"], "Roles file /absent-roles.csv does not exist"),
    (["build", "--batches", "x"], "--batches takes comma-separated batch ids"),
    (["show", "latest"], "No prior version in"),
    (["build", "--types", "cut,,fire"], "--types 'cut,,fire' has an empty type name"),
    (["build", "--types", "cut,fire,cut"], "repeats cut"),
    (["evaluate", "--types", "cut,fire,"], "has an empty type name"),
])
def test_errors_are_one_sentence_and_exit_1(data_home, args, message):
    result = CliRunner().invoke(cli, ["priors", *args, "--home", str(data_home)])
    assert result.exit_code == 1 and message in result.stderr and "Traceback" not in result.stderr
    assert result.stdout == ""


def test_no_warehouse_is_a_user_error(home):
    result = CliRunner().invoke(cli, ["priors", "build", "--home", str(home), "--json"])
    assert result.exit_code == 1 and "No warehouse at" in result.stderr


def test_build_warns_when_few_reports_map(home, tmp_path):
    """Most reports matching no vocabulary entry (e.g. labels only, vocabulary of codes) is said once,
    in the human output and in the JSON ``warnings``; the DESIGN keys stay."""
    make_warehouse(home / "warehouse.duckdb", [
        {"id": "a", "products": [464], "types": ["cut"]},
        {"id": "b", "products": ["KNIVES, NOT ELSEWHERE CLASSIFIED"], "types": ["cut"]},
        {"id": "c", "products": ["GAS RANGES OR OVENS"], "types": ["fire"]},
    ])
    vocab = write_vocabulary(tmp_path / "v.csv", [("knife", "product_code", "464"), ("stove", "product_code", "279")])
    result = CliRunner().invoke(cli, ["priors", "build", "--home", str(home), "--json", "--vocabulary", str(vocab),
                                 "--types", "cut,fire"])   # both carried: only the coverage warning
    assert result.exit_code == 0, result.output
    out = json.loads(result.output)
    assert {"version", "published", "objects", "pairs"} <= set(out)
    assert out["mapped_reports"] == 1 and len(out["warnings"]) == 1
    assert "1 of 3 reports" in out["warnings"][0] and "--codes" in out["warnings"][0]
    human = CliRunner().invoke(cli, ["priors", "build", "--home", str(home), "--vocabulary", str(vocab), "--types", "cut,fire"])
    assert human.exit_code == 0 and "already published" in human.output
    assert "warning: Only 1 of 3 reports (33.3%) map to a scene object" in human.output
    fine = CliRunner().invoke(cli, ["priors", "build", "--home", str(home), "--json", "--types", "cut,fire"])
    assert json.loads(fine.output)["warnings"] == []


def test_build_warns_about_a_type_no_report_carries_and_defaults_min_share(data_home):
    h = ["--home", str(data_home)]
    _, built = run_json("build", *h, "--types", "cut,fire,fall,poison")
    assert built["published"] and len(built["warnings"]) == 1 and "'poison' is in no input report" in built["warnings"][0]
    assert "warning: Accident type 'poison'" in run("build", *h, "--types", "cut,fire,fall,poison").output
    _, shown = run_json("show", built["version"], *h)
    assert shown["manifest"]["params"]["min_share"] == 0.0005
