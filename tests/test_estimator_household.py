"""Households (issue 12): the file, the resident → population mapping, the max-over-residents
prior, and the Scorer with a household (no disk I/O per frame)."""
from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from estimator.household import (Household, HouseholdPrior, Resident, assign, contains, definitions,
                                 fallback_sentence, population_for, read_household, specificity, with_baselines)
from estimator.runs import read_run, write_run
from estimator.scoring import Scorer
from estimator_fakes import KITCHEN, FakePrior, random_scene
from household_fakes import BUILTIN, FakePopulationPrior, ONLY_ALL, OVER_65, POPULATED, UNDER_5
from test_estimator_scoring import kitchen_scene
from warehouse.errors import UserError

EXAMPLE = """
[[resident]]
name = "Mia"
age = 2

[[resident]]
name = "Grandpa"
age = 81
"""
FAMILY = Household((Resident("Mia", 2.0), Resident("Grandpa", 81.0)))


def test_the_readme_example_reads(tmp_path):
    path = tmp_path / "household.toml"
    path.write_text(EXAMPLE)
    household = read_household(path)
    assert household.residents == FAMILY.residents and household.path == str(path)
    assert Household.from_dict(household.to_dict()) == household


@pytest.mark.parametrize("text, words", [
    ('[[resident]]\nname = "Mia"\nage = -1\n', "negative age -1"),
    ('[[resident]]\nname = "Mia"\nage = "two"\n', "not a number of years"),
    ('[[resident]]\nname = "Mia"\nage = true\n', "not a number of years"),
    ('[[resident]]\nname = "Mia"\n', "needs an age"),
    ('[[resident]]\nage = 3\n', "needs a name"),
    ("", "has no residents"),
    ("resident = []\n", "has no residents"),
    ('pets = 2\n[[resident]]\nname = "Mia"\nage = 2\n', "unknown key(s) pets"),
    ('[[resident]]\nname = "Mia"\nage = 2\nheight = 90\n', "unknown key(s) height"),
    ('[[resident]]\nname = "Mia"\nage = 2\n[[resident]]\nname = "Mia"\nage = 3\n', "twice"),
    ("[[resident]\n", "not valid TOML"),
])
def test_bad_household_files_are_refused_in_one_sentence(tmp_path, text, words):
    path = tmp_path / "h.toml"
    path.write_text(text)
    with pytest.raises(UserError) as err:
        read_household(path)
    message = str(err.value)
    assert words in message and str(path) in message and "\n" not in message


def test_most_specific_population_wins():
    toddler, grandpa, adult = Resident("Mia", 2), Resident("Grandpa", 81), Resident("Dad", 34)
    assert population_for(toddler, BUILTIN) == "home-under-5"
    assert population_for(grandpa, BUILTIN) == "home-65-plus"
    assert population_for(adult, BUILTIN) == "home"
    without = {k: v for k, v in BUILTIN.items() if not k.startswith("home-")}
    assert population_for(toddler, without) == "under-5"          # under-5 before home
    assert population_for(adult, {k: BUILTIN[k] for k in ("all", "under-5", "65-plus")}) == "all"
    assert population_for(Resident("Baby", 4.99), BUILTIN) == "home-under-5"
    assert population_for(Resident("Kid", 5), BUILTIN) == "home"  # age_max is exclusive
    women = {**BUILTIN, "women-80-plus": {"name": "women-80-plus", "age_min": 80, "sexes": ["female"]}}
    assert population_for(Resident("Gran", 85, "female"), women) == "women-80-plus"   # sex before location
    assert population_for(Resident("Gran", 85), women) == "home-65-plus"   # an unknown sex is in no sex


AGE = st.floats(0, 130, allow_nan=False)
POPULATION = st.builds(
    lambda i, loc, lo, width, sex: {"name": f"p{i}", "locations": ["home"] if loc == 1 else (["work"] if loc == 2 else None),
                                    "age_min": lo, "age_max": None if lo is None or width is None else lo + width,
                                    "sexes": sex},
    st.integers(0, 10 ** 6), st.integers(0, 2), st.none() | st.floats(0, 100), st.none() | st.floats(1, 50),
    st.none() | st.sampled_from([["female"], ["male"], ["female", "male"]]))


@settings(max_examples=150, deadline=None)
@given(age=AGE, sex=st.none() | st.sampled_from(["female", "male"]), extra=st.lists(POPULATION, max_size=6))
def test_the_chosen_population_contains_the_resident_and_none_is_more_specific(age, sex, extra):
    defs = {**BUILTIN, **{d["name"]: d for d in extra}}
    resident = Resident("r", age, sex)
    chosen = population_for(resident, defs)
    assert contains(defs[chosen], resident)
    assert all(specificity(d) <= specificity(defs[chosen]) for d in defs.values() if contains(d, resident))


def test_a_version_with_only_all_is_refused_with_how_to_build():
    with pytest.raises(UserError, match=r"holds only the population 'all'.*homerisk priors build --population"):
        HouseholdPrior(ONLY_ALL, FAMILY)
    with pytest.raises(UserError, match="holds only"):
        assign(FAMILY, definitions({"params": {"types": ["cut"]}}), "v1")   # a manifest from before populations


def test_fallback_is_said_in_one_line():
    defs = {k: BUILTIN[k] for k in ("all", "under-5", "65-plus")}
    family = Household((Resident("Mia", 2), Resident("Dad", 34)))
    assignments = assign(family, defs, "v1")
    assert [a.population for a in assignments] == ["under-5", "all"] and assignments[1].fallback
    line = fallback_sentence(assignments, "v1")
    assert line.startswith("Dad (34) is in no population of prior version v1 but 'all'") and "\n" not in line
    assert fallback_sentence(assign(FAMILY, defs, "v1"), "v1") is None


def test_risk_is_the_highest_over_the_residents_and_says_whose():
    prior = HouseholdPrior(POPULATED, FAMILY)
    assert [(a.resident.name, a.population) for a in prior.assignments] == [("Mia", "home-under-5"),
                                                                            ("Grandpa", "home-65-plus")]
    labels = ["knife", "stove", "towel", "chair", "lamp", "unicorn"]
    got, whose = prior.risk_matrix(labels), prior.whose(labels)
    who = whose.resident
    want = np.fmax(UNDER_5.risk_matrix(labels[:4]), OVER_65.risk_matrix(labels[:4]))
    np.testing.assert_array_equal(got[:4], want)
    t = {a: i for i, a in enumerate(KITCHEN.types)}
    assert who[0, t["cut"]] == 0 and who[1, t["fire"]] == 0          # Mia: knife cut, stove fire
    assert who[2, t["fall"]] == 1 and who[3, t["fall"]] == 1         # Grandpa: towel and chair falls
    assert whose.population_name(3, t["fall"]) == "home-65-plus" and whose.population_name(0, t["cut"]) == "home-under-5"
    # lamp: 'all' and the 65-plus view exclude or lack it, Mia's population keeps it
    assert prior.is_excluded("lamp") == (False, None)
    np.testing.assert_array_equal(got[4], UNDER_5.risk_matrix(["lamp"])[0]) and (who[4] == 0).all()
    assert np.isnan(got[5]).all() and (who[5] == -1).all() and prior.is_excluded("unicorn")[0]
    np.testing.assert_array_equal(prior.phi_tensor(["stove", "towel"]), KITCHEN.phi_tensor(["stove", "towel"]))


def test_an_object_a_thin_population_lacks_falls_back_to_a_broader_one():
    from household_fakes import HOME, _scaled

    no_chairs = _scaled(OVER_65, {}, drop=("chair",))
    populated = FakePopulationPrior(KITCHEN, {"home": HOME, "home-65-plus": no_chairs})
    prior = HouseholdPrior(populated, Household((Resident("Grandpa", 81),)))
    t = KITCHEN.types.index("fall")
    assert prior.risk("chair", "fall") == HOME.risk("chair", "fall")          # from 'home', not excluded
    assert prior.whose(["chair"]).population_name(0, t) == "home"
    assert prior.risk("towel", "fall") == no_chairs.risk("towel", "fall")
    assert prior.whose(["towel"]).describe(0, t, "fall", 0.84) == "fall 0.84 for Grandpa (81): home-65-plus"


def test_an_object_every_resident_excludes_stays_excluded():
    grandparents = Household((Resident("Grandpa", 81), Resident("Gran", 79)))
    prior = HouseholdPrior(POPULATED, grandparents)   # lamp: 65-plus lacks it, home and all exclude it
    assert prior.is_excluded("lamp") == KITCHEN.is_excluded("lamp")
    np.testing.assert_array_equal(prior.risk_matrix(["lamp"]), KITCHEN.risk_matrix(["lamp"]))   # still painted
    assert HouseholdPrior(POPULATED, FAMILY).is_excluded("lamp") == (False, None)   # Mia's population keeps it


def test_scorer_with_a_household_propagates_the_household_prior_as_today():
    scene = kitchen_scene()
    result = Scorer(HouseholdPrior(POPULATED, FAMILY)).score(scene)
    # the same scores as a plain prior holding the household's risks: propagation runs as today
    labels = ["knife", "stove", "towel", "cutting board", "chair", "lamp"]
    merged = HouseholdPrior(POPULATED, FAMILY)
    plain = FakePrior({l: dict(zip(KITCHEN.types, merged.risk_matrix([l])[0])) for l in labels}, KITCHEN._pairs)
    expected = Scorer(plain).score(scene)
    for mode in result.modes:
        np.testing.assert_array_equal(result.modes[mode].risk_final, expected.modes[mode].risk_final)
        for a in KITCHEN.types:
            np.testing.assert_array_equal(result.modes[mode].heatmaps[a], expected.modes[mode].heatmaps[a])
    rows = {(r["object_id"], r["accident_type"]): r for r in result.object_rows()}
    assert rows[(1, "fire")]["resident"] == "Mia" and rows[(2, "fall")]["resident"] == "Grandpa"
    assert rows[(4, "fall")]["resident"] is None                                   # unknown label
    assert result.for_whom(2, "fall") == f"fall {merged.risk('towel', 'fall'):.2f} for Grandpa (81): home-65-plus"
    assert result.params["household"]["residents"][0] == {"name": "Mia", "age": 2.0, "sex": None,
                                                          "population": "home-under-5", "fallback": False}


def test_without_a_household_nothing_changes():
    scene = kitchen_scene()
    before, after = Scorer(KITCHEN).score(scene), Scorer(POPULATED).score(scene)
    assert "household" not in after.params and after.whose is None
    assert all(r["resident"] is None for r in after.object_rows()) and after.for_whom(1, "fire") is None
    for mode in before.modes:
        np.testing.assert_array_equal(before.modes[mode].risk_final, after.modes[mode].risk_final)
        for a in KITCHEN.types:
            assert before.modes[mode].heatmaps[a].tobytes() == after.modes[mode].heatmaps[a].tobytes()


def test_batched_scoring_with_a_household_matches_per_frame():
    rng = np.random.default_rng(4)
    scenes = [random_scene(rng, ["knife", "stove", "towel", "chair", "lamp", "unicorn"], scene_id=f"s{i}") for i in range(5)]
    scorer = Scorer(HouseholdPrior(POPULATED, FAMILY))
    one = [scorer.score(s) for s in scenes]
    many = scorer.score_many(scenes, backend="torch")
    for a, b in zip(one, many):
        np.testing.assert_allclose(a.modes["damped"].risk_final, b.modes["damped"].risk_final, atol=1e-9)
        np.testing.assert_array_equal(a.whose.resident, b.whose.resident)


def test_a_household_run_records_the_mapping_and_the_all_baseline(tmp_path):
    rng = np.random.default_rng(5)
    scenes = [random_scene(rng, ["knife", "stove", "towel", "chair"], scene_id=f"s{i}") for i in range(3)]
    scorer = Scorer(HouseholdPrior(POPULATED, FAMILY))
    results = list(with_baselines(scorer, scenes, lambda items: (scorer.score(s) for s in items)))
    run_dir = write_run(tmp_path, results, prior_version="v-test", params=None, source="test")
    run = read_run(run_dir)
    assert [r["population"] for r in run.meta["household"]] == ["home-under-5", "home-65-plus"]
    assert set(run.objects["resident"].dropna()) <= {"Mia", "Grandpa"} and run.objects["resident"].notna().all()
    assert set(run.objects["population"]) <= {"home-under-5", "home-65-plus", "under-5", "65-plus", "home", "all"}
    assert run.meta["baseline"] == {"folder": "baseline", "population": "all", "mode": "damped"}
    plain = Scorer(POPULATED, modes=("damped",), maps="final")
    for scene in scenes:
        with np.load(run_dir / "baseline" / "heatmaps" / f"{scene.scene_id}.npz") as maps:
            expected = plain.score(scene).primary.heatmaps
            for a in KITCHEN.types:
                np.testing.assert_allclose(maps[a], expected[a], atol=1e-7)
    base = json.loads((run_dir / "run.json").read_text())
    assert base["params"]["household"]["rule"].startswith("max over residents")


def test_a_run_without_household_has_a_null_resident_column(tmp_path):
    rng = np.random.default_rng(6)
    scorer = Scorer(KITCHEN)
    run = read_run(write_run(tmp_path, [scorer.score(random_scene(rng, ["knife", "stove"]))], prior_version="v",
                             params=None, source="t"))
    assert run.objects["resident"].isna().all() and run.objects["population"].isna().all()
    assert "household" not in run.meta and "baseline" not in run.meta
    assert not (run.path / "baseline").exists()


def test_the_scorer_does_not_import_the_household_module():
    """No circle: a household is a prior the caller passes in; ``estimator.scoring`` knows only the protocol."""
    import subprocess
    import sys

    done = subprocess.run([sys.executable, "-c", "import sys, estimator.scoring; print(sorted(m for m in sys.modules "
                           "if m.startswith('estimator.')))"], capture_output=True, text=True, check=True)
    assert "estimator.scoring" in done.stdout and "estimator.household" not in done.stdout, done.stdout
