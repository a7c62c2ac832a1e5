"""Issue 27 item 13: a household of 100,000 residents (3.9 MB of TOML) was passed to Prefect as a flow
parameter and refused as a leaked "PrefectHTTPStatusError: Client error 422". Households are bounded
(residents, file size) and the flow gets the file's path, not its data."""
from __future__ import annotations

import os

import pytest
from click.testing import CliRunner

from estimator.household import MAX_FILE_BYTES, MAX_RESIDENTS, read_household
from flows.cli import cli
from test_household_cli import household_home  # noqa: F401 (fixture)
from warehouse.errors import UserError


def residents(n: int) -> str:
    return "".join(f'[[resident]]\nname = "r{i}"\nage = {i % 90}\n\n' for i in range(n))


def test_a_household_of_100000_residents_is_refused_in_one_sentence_before_anything_runs(household_home, tmp_path):
    home, source, _, version = household_home
    crowd = tmp_path / "crowd.toml"
    crowd.write_text(residents(100_000))
    assert crowd.stat().st_size > 3_000_000
    res = CliRunner().invoke(cli, ["score", str(source), "--prior", version, "--household", str(crowd), "--home", str(home)])
    assert res.exit_code == 1 and len(res.stderr.strip().splitlines()) == 1, res.output
    assert f"above the limit of {MAX_FILE_BYTES:,}" in res.stderr and str(crowd) in res.stderr
    assert "Prefect" not in res.stderr and "Unexpected" not in res.stderr
    assert not any((home / "scores").glob("*/run.json"))


def test_more_residents_than_a_household_has_are_refused(tmp_path):
    path = tmp_path / "many.toml"
    path.write_text(residents(MAX_RESIDENTS + 1))
    assert path.stat().st_size < MAX_FILE_BYTES
    with pytest.raises(UserError, match=f"has {MAX_RESIDENTS + 1} residents, more than the {MAX_RESIDENTS} a household may have"):
        read_household(path)
    path.write_text(residents(MAX_RESIDENTS))
    assert len(read_household(path).residents) == MAX_RESIDENTS


def test_a_deeply_nested_household_is_one_sentence(tmp_path):
    path = tmp_path / "nested.toml"
    path.write_text("x = " + "[" * 5000 + "]" * 5000 + "\n")
    with pytest.raises(UserError, match="nests arrays or tables too deeply"):
        read_household(path)


def test_the_score_flow_gets_the_households_path_not_its_data(household_home, monkeypatch):
    home, source, family, version = household_home
    from flows import commands

    seen = {}

    def score(*args, options=None, **kwargs):
        seen.update(options)
        raise UserError("stopped here by the test.")
    monkeypatch.setattr(commands, "score", score)
    res = CliRunner().invoke(cli, ["score", str(source), "--prior", version, "--household", str(family), "--home", str(home)])
    assert "stopped here by the test" in res.stderr
    assert seen["household"] == os.path.abspath(family)
