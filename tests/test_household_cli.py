"""``homerisk score --household``: the mapping in the run, the resident column, the ``all``
baseline, the refusals, and the report's household section."""
from __future__ import annotations

import json

import pandas as pd
import pytest
from click.testing import CliRunner

from estimator_fakes import KITCHEN
from flows.cli import cli
from household_fakes import UNDER_5, FakePopulationPrior, publish_populated
from test_estimator_cli import publish_kitchen

FAMILY = '[[resident]]\nname = "Mia"\nage = 2\n\n[[resident]]\nname = "Grandpa"\nage = 81\n'


@pytest.fixture
def household_home(home, tmp_path):
    publish_kitchen(home / "priors")                                   # v-kitchen: 'all' only
    publish_populated(home / "priors", FakePopulationPrior(KITCHEN, {"under-5": UNDER_5}), "v-young")
    version = publish_populated(home / "priors")                       # v-populated: the six built-ins
    scenes = {"scenes": [
        {"scene_id": f"s{i}", "width": 64, "height": 48, "objects": [
            {"id": 1, "label": "stove", "bbox": [5, 5, 20, 20], "centroid_m": [0.0, 0.0, 1.0]},
            {"id": 2, "label": "towel", "bbox": [21, 5, 30, 20], "centroid_m": [0.2, 0.0, 1.0]},
            {"id": 3, "label": "knife", "bbox": [40, 30, 50, 40], "centroid_m": [1.0, 0.0, 2.0]},
            {"id": 4, "label": "chair", "bbox": [50, 30, 60, 45], "centroid_m": [1.5, 0.0, 3.0 + i]}]}
        for i in range(2)]}
    source = tmp_path / "scenes.json"
    source.write_text(json.dumps(scenes))
    family = tmp_path / "family.toml"
    family.write_text(FAMILY)
    return home, source, family, version


def test_score_with_a_household_records_who_and_the_all_baseline(household_home, tmp_path, capsys):
    home, source, family, version = household_home
    res = CliRunner().invoke(cli, ["score", str(source), "--prior", version, "--household", str(family),
                                   "--home", str(home), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert [(r["name"], r["population"]) for r in out["household"]] == [("Mia", "home-under-5"),
                                                                        ("Grandpa", "home-65-plus")]
    assert out["warnings"] == []
    run_dir = home / "scores" / out["run"]
    objects = pd.read_parquet(run_dir / "objects.parquet")
    assert set(objects["resident"]) == {"Mia", "Grandpa"}
    fire = objects[(objects["label"] == "stove") & (objects["accident_type"] == "fire")]
    assert fire["resident"].tolist() == ["Mia", "Mia"] and fire["prior"].iloc[0] == pytest.approx(0.70 * 1.3)
    base = pd.read_parquet(run_dir / "baseline" / "objects.parquet")
    stove = base[(base["label"] == "stove") & (base["accident_type"] == "fire")]
    assert stove["prior"].iloc[0] == pytest.approx(0.70) and stove["resident"].isna().all()
    assert (run_dir / "baseline" / "heatmaps" / "s0.npz").is_file()
    meta = json.loads((run_dir / "run.json").read_text())
    assert meta["household"] == out["household"] and meta["params"]["household"]["path"] == str(family)

    from reports.build import write_report

    report = write_report(home / "priors", version, tmp_path / "reports", run_dir=run_dir)
    text = report.with_name("index.md").read_text()
    assert "### Household" in text and "| Mia (2) | home-under-5 |" in text
    assert "#### Household against population all" in text and "fire 0.91 for Mia (2): home-under-5" in text
    assert "Household against population all" in report.read_text()

    from reports.household_section import main

    capsys.readouterr()
    assert main([str(run_dir)]) == 0
    listed = capsys.readouterr().out.splitlines()
    assert listed[0] == "household: Mia (2) -> home-under-5; Grandpa (81) -> home-65-plus"
    assert any("fire 0.91 for Mia (2): home-under-5" in line and "+0.2" in line for line in listed)
    assert main([str(home / "scores")]) == 1


def test_score_without_a_household_is_unchanged(household_home):
    home, source, _, version = household_home
    res = CliRunner().invoke(cli, ["score", str(source), "--prior", version, "--home", str(home), "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert "household" not in out
    run_dir = home / "scores" / out["run"]
    assert pd.read_parquet(run_dir / "objects.parquet")["resident"].isna().all()
    assert not (run_dir / "baseline").exists() and "household" not in json.loads((run_dir / "run.json").read_text())


def test_a_resident_only_all_covers_is_said_in_one_line(household_home, tmp_path):
    home, source, _, _ = household_home
    family = tmp_path / "with-dad.toml"
    family.write_text(FAMILY + '\n[[resident]]\nname = "Dad"\nage = 34\n')
    res = CliRunner().invoke(cli, ["score", str(source), "--prior", "v-young", "--household", str(family),
                                   "--home", str(home)])
    assert res.exit_code == 0, res.output
    notes = [line for line in res.stdout.splitlines() if line.startswith("note:")]
    assert notes == ["note: Grandpa (81), Dad (34) are in no population of prior version v-young but 'all', "
                     "so scored with 'all'."]
    assert "household: Mia (2) → under-5; Grandpa (81) → all; Dad (34) → all" in res.stdout


@pytest.mark.parametrize("text, words", [
    ('[[resident]]\nname = "Mia"\nage = -2\n', "negative age"),
    ('[[resident]]\nname = "Mia"\nage = "two"\n', "not a number of years"),
    ("", "has no residents"),
    ('[[resident]]\nname = "Mia"\nage = 2\nshoe_size = 20\n', "unknown key(s) shoe_size"),
])
def test_bad_household_files_are_refused_before_anything_runs(household_home, tmp_path, text, words):
    home, source, _, version = household_home
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    res = CliRunner().invoke(cli, ["score", str(source), "--prior", version, "--household", str(bad), "--home", str(home)])
    assert res.exit_code == 1 and words in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert "Traceback" not in res.output and not any((home / "scores").glob("*/run.json"))


def test_a_version_with_only_all_is_refused_with_how_to_build(household_home):
    home, source, family, _ = household_home
    res = CliRunner().invoke(cli, ["score", str(source), "--prior", "v-kitchen", "--household", str(family),
                                   "--home", str(home)])
    assert res.exit_code == 1 and len(res.stderr.strip().splitlines()) == 1
    assert "holds only the population 'all'" in res.stderr and "homerisk priors build --population" in res.stderr
