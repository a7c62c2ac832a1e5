"""Populations (DESIGN §1b): definitions, per-population counts, share filter and smoothing in one
version, the empirical-Bayes hierarchy, national figures by hand, lineage and the store's views."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from priors.build import build_priors
from priors.evaluate import evaluate_priors
from priors.populations import BUILTIN, Population, load_populations
from priors.store import PriorStore
from tests.warehouse_helpers import neiss_row, write_rows
from warehouse.errors import UserError
from warehouse.ingest import ingest_files
from warehouse.profiles import PROFILE_DIR

KNIFE, STAIRS, BED = "464", "1842", "4076"


def _rows():
    """60 reports: knives (cuts) at home for adults, stairs (falls) for older adults at home and
    elsewhere, beds for small children; weights/strata/PSUs vary, two reports lack a design."""
    rows, case = [], 0

    def add(n, product, dx, narrative, age, loc, stratum, psus, weight):
        nonlocal case
        for i in range(n):
            case += 1
            rows.append(neiss_row(case=str(case), diagnosis=dx, products=(product, "0", "0"), narrative=narrative,
                                  Age=str(age), Location=str(loc), Stratum=stratum, PSU=str(psus[i % len(psus)]),
                                  Weight=f"{weight + i:.1f}"))

    add(12, KNIFE, "59", "CUT FINGER WITH KNIFE", 40, 1, "V", (1, 2), 10)
    add(4, KNIFE, "57", "KNIFE FELL ON FOOT", 30, 5, "S", (3, 4), 50)
    add(10, STAIRS, "57", "PT FELL DOWN STAIRS", 80, 1, "V", (1, 2), 20)
    add(8, STAIRS, "57", "PT FELL DOWN STAIRS", 70, 5, "L", (5, 6), 30)
    add(6, STAIRS, "59", "CUT HEAD ON STAIRS", 25, 9, "C", (7,), 5)           # stratum C: one PSU ("certainty")
    add(10, BED, "57", "PT FELL OUT OF BED", 203, 1, "V", (2, 1), 12)         # 3 months old
    add(8, BED, "62", "HIT HEAD ON BED", 3, 1, "S", (4, 3), 40)
    add(2, BED, "57", "PT FELL OUT OF BED", 2, 1, "", (1,), 7)                # no stratum: no design
    return rows


@pytest.fixture
def warehouse(tmp_path):
    path = write_rows(tmp_path / "neiss2019.csv", _rows())
    ingest_files(tmp_path / "w.duckdb", [path], "neiss")
    return tmp_path / "w.duckdb"


def test_definitions_names_files_and_errors(tmp_path):
    assert [p.name for p in load_populations()] == ["all"]
    assert [p.name for p in load_populations("home,65-plus")] == ["all", "home", "65-plus"]
    assert BUILTIN["home-65-plus"].to_dict() == {"name": "home-65-plus", "locations": ["home"], "age_min": 65.0,
                                                "age_max": None, "sexes": None}
    assert BUILTIN["under-5"].keeps("home", 4.99, "male") and not BUILTIN["under-5"].keeps("home", 5.0, "male")
    assert not BUILTIN["65-plus"].keeps("home", None, "male")          # an unknown age is in no age band
    toml = tmp_path / "p.toml"
    toml.write_text('[[population]]\nname = "women-80-plus"\nsexes = ["Female"]\nage_min = 80\n', encoding="utf-8")
    pops = load_populations(file=toml)
    assert [p.name for p in pops] == ["all", "women-80-plus"] and pops[1].sexes == ("female",)
    assert Population.from_dict(pops[1].to_dict()) == pops[1]
    with pytest.raises(UserError, match="Unknown population.*nope"):
        load_populations("home,nope")
    with pytest.raises(UserError, match="empty name"):
        load_populations("home,,65-plus")
    bad = tmp_path / "bad.toml"
    bad.write_text('[[population]]\nname = "home"\nage_min = 3\n', encoding="utf-8")
    with pytest.raises(UserError, match="redefines the built-in population 'home'"):
        load_populations(file=bad)
    bad.write_text('[[population]]\nname = "x"\nage_min = 9\nage_max = 3\n', encoding="utf-8")
    with pytest.raises(UserError, match="age_min 9 must be below age_max 3"):
        load_populations(file=bad)
    bad.write_text('[[population]]\nname = "x"\nages = 9\n', encoding="utf-8")
    with pytest.raises(UserError, match="unknown key"):
        load_populations(file=bad)


def test_one_version_holds_every_population_counted_within_it(warehouse, tmp_path):
    out = build_priors(warehouse, tmp_path / "p", populations="home,65-plus,under-5", min_share=0.2)
    prior = PriorStore(tmp_path / "p").load(out["version"])
    assert prior.population_name == "all" and prior.populations == ("all", "home", "65-plus", "under-5")
    assert set(prior.object_risk["population"]) == {"all"}
    sizes = {p["name"]: p["reports"] for p in out["populations"]}
    assert sizes == {"all": 60, "home": 42, "65-plus": 18, "under-5": 20}
    home = prior.population("home")
    assert home is prior.population("home")                            # a cached view, no disk I/O
    knife = home.object_risk.set_index(["object", "accident_type"])
    assert knife.loc[("knife", "cut"), "total"] == 12 and knife.loc[("knife", "cut"), "count"] == 12
    assert knife.loc[("knife", "cut"), "share"] == pytest.approx(12 / 42)
    assert home.risk("knife", "cut") == pytest.approx(13 / 15)          # laplace within the population
    old = prior.population("65-plus").object_risk.set_index(["object", "accident_type"])
    assert old.loc[("stairs", "fall"), "total"] == 18
    # share filter within the population: knife is 16/60 of all but 0/18 of 65-plus
    assert old.loc[("knife", "cut"), "excluded"] and old.loc[("knife", "cut"), "exclusion_reason"] == "no reports"
    assert not prior.object_risk.set_index(["object", "accident_type"]).loc[("knife", "cut"), "excluded"]
    with pytest.raises(UserError, match="has no population 'home-65-plus'; it holds: all, home, 65-plus, under-5"):
        prior.population("home-65-plus")
    manifest = prior.manifest
    assert [p["name"] for p in manifest["params"]["populations"]] == ["all", "home", "65-plus", "under-5"]
    assert manifest["populations"]["under-5"]["without_design"] == 2
    assert manifest["national"]["reports_without_design"] == 2


def test_default_build_is_the_all_population_and_equals_the_all_view(warehouse, tmp_path):
    plain = PriorStore(tmp_path / "a").load(build_priors(warehouse, tmp_path / "a")["version"])
    multi = PriorStore(tmp_path / "b").load(build_priors(warehouse, tmp_path / "b", populations="home")["version"])
    assert plain.populations == ("all",)
    for table in ("object_risk", "pair_risk"):
        a, b = getattr(plain, table), getattr(multi, table)
        assert a.equals(b), table


def test_empirical_bayes_population_shrinks_towards_the_all_risk(warehouse, tmp_path):
    out = build_priors(warehouse, tmp_path / "p", populations="65-plus,under-5", smoothing="empirical-bayes")
    prior = PriorStore(tmp_path / "p").load(out["version"])
    parent = prior.object_risk.set_index(["object", "accident_type"])["risk"]
    for name in ("65-plus", "under-5"):
        child = prior.population(name).object_risk.set_index(["object", "accident_type"])
        no_reports = child[child["total"] == 0]
        assert len(no_reports) and np.allclose(no_reports["risk"], parent[no_reports.index])   # prior mean = all's risk
        strengths = prior.manifest["populations"][name]["smoothing"]["types"]
        for t, fit in strengths.items():
            assert fit["prior"] == "population all" and fit["strength"] > 0
            seen = child.xs(t, level="accident_type")
            seen = seen[seen["total"] > 0]
            m = fit["strength"]
            expected = (seen["count"] + m * parent.xs(t, level="accident_type")[seen.index]) / (seen["total"] + m)
            assert np.allclose(seen["risk"], expected)


def _by_hand(y, w, stratum, psu):
    """DESIGN §1b's variance formula, directly."""
    total, var = float(np.sum(w * y)), 0.0
    for h in sorted(set(stratum)):
        in_h = stratum == h
        psus = sorted(set(psu[in_h]))
        if len(psus) < 2:
            continue
        z = np.array([np.sum((w * y)[in_h & (psu == i)]) for i in psus])
        var += len(psus) / (len(psus) - 1) * np.sum((z - z.mean()) ** 2)
    return total, var


def test_national_figures_by_hand_with_a_certainty_stratum_and_reports_without_design(warehouse, tmp_path):
    import duckdb
    out = build_priors(warehouse, tmp_path / "p", populations="65-plus")
    prior = PriorStore(tmp_path / "p").load(out["version"])
    con = duckdb.connect(str(warehouse), read_only=True)
    d = con.sql("select r.report_id, r.weight, r.stratum, r.psu, r.age_years, p.product_code, "
                "exists(select 1 from report_types t where t.report_id = r.report_id and t.accident_type = 'fall') as fall "
                "from reports r join report_products p using (report_id) where r.weight is not null "
                "and r.stratum is not null").df()
    con.close()
    w, stratum, psu = d["weight"].to_numpy(), d["stratum"].to_numpy(), d["psu"].to_numpy()
    assert prior.manifest["national"]["strata"] == 4 and prior.manifest["national"]["psus"] == 7
    for pop, member in (("all", np.ones(len(d), bool)), ("65-plus", d["age_years"].to_numpy() >= 65)):
        table = prior.population(pop).object_risk.set_index(["object", "accident_type"])
        x = ((d["product_code"] == int(STAIRS)).to_numpy() & member).astype(float)
        y = x * d["fall"].to_numpy()
        est, var = _by_hand(y, w, stratum, psu)
        tot, tvar = _by_hand(x, w, stratum, psu)
        row = table.loc[("stairs", "fall")]
        assert row["national_estimate"] == pytest.approx(est, rel=1e-12)
        assert row["national_estimate_cv"] == pytest.approx(np.sqrt(var) / est, rel=1e-9)
        assert row["national_total"] == pytest.approx(tot, rel=1e-12)
        assert row["national_total_cv"] == pytest.approx(np.sqrt(tvar) / tot, rel=1e-9)
        share = est / tot
        _, svar = _by_hand(x * (d["fall"].to_numpy() - share), w, stratum, psu)
        assert row["share_weighted"] == pytest.approx(share, rel=1e-12)
        assert row["share_weighted_se"] == pytest.approx(np.sqrt(svar) / tot, rel=1e-9)
        assert row["unstable"] and "fewer than 20 reports" in row["unstable_reason"]
    bed = prior.object_risk.set_index(["object", "accident_type"]).loc[("bed", "fall")]
    assert bed["count"] == 12                        # the two reports without a design count here ...
    assert bed["national_estimate"] == pytest.approx(sum(12 + i for i in range(10)))   # ... but not here
    # a typed domain without any weighted report: estimate 0, CV undefined, unstable
    knife_fire = prior.object_risk.set_index(["object", "accident_type"]).loc[("knife", "fire")]
    assert knife_fire["national_estimate"] == 0 and np.isnan(knife_fire["national_estimate_cv"]) and knife_fire["unstable"]


def test_lineage_population_definitions_and_profile_content_change_the_version(warehouse, tmp_path):
    a = build_priors(warehouse, tmp_path / "p", populations="65-plus")["version"]
    toml = tmp_path / "pop.toml"
    toml.write_text('[[population]]\nname = "70-plus"\nage_min = 70\n', encoding="utf-8")
    b = build_priors(warehouse, tmp_path / "p", populations_file=toml)["version"]
    toml.write_text('[[population]]\nname = "70-plus"\nage_min = 71\n', encoding="utf-8")
    c = build_priors(warehouse, tmp_path / "p", populations_file=toml)["version"]
    assert len({a, b, c}) == 3
    assert build_priors(warehouse, tmp_path / "p", populations_file=toml)["published"] is False
    # the same file under a profile whose rules differ (same name, other content) is another version
    profile = tmp_path / "neiss.toml"
    shutil.copy(PROFILE_DIR / "neiss.toml", profile)
    profile.write_text(profile.read_text(encoding="utf-8").replace('name = "neiss"', 'name = "neiss-mine"'), encoding="utf-8")
    path = write_rows(tmp_path / "again.csv", _rows())
    other = tmp_path / "w2.duckdb"
    ingest_files(other, [path], profile)
    mine = build_priors(other, tmp_path / "q")
    shipped = build_priors(warehouse, tmp_path / "q")
    assert mine["version"] != shipped["version"]
    manifest = PriorStore(tmp_path / "q").manifest(mine["version"])
    assert len(manifest["inputs"][0]["profile_sha256"]) == 64


def test_evaluate_population_and_cli(warehouse, tmp_path):
    from flows.cli import cli
    out = evaluate_priors(warehouse, population="65-plus", folds=2)
    pop = out["population"]
    assert pop["name"] == "65-plus" and pop["reports"] == 18 and pop["cases"] == 18
    assert set(pop["log_loss"]) == {"population/empirical-bayes", "population/empirical-bayes-flat",
                                    "population/laplace", "population/raw", "all/empirical-bayes",
                                    "all/laplace", "base_rate",
                                    "population/hierarchical", "all/hierarchical"}   # issue 26 adds the hierarchy
    home = tmp_path / "home"
    home.mkdir()
    shutil.copy(warehouse, home / "warehouse.duckdb")
    runner = CliRunner()
    built = runner.invoke(cli, ["priors", "build", "--population", "home,65-plus", "--home", str(home), "--json"])
    assert built.exit_code == 0, built.output
    assert [p["name"] for p in json.loads(built.output)["populations"]] == ["all", "home", "65-plus"]
    shown = runner.invoke(cli, ["priors", "show", "latest", "--object", "stairs", "--population", "65-plus",
                                "--home", str(home), "--json"])
    assert shown.exit_code == 0, shown.output
    rows = json.loads(shown.output)["rows"]
    fall = next(r for r in rows if r["accident_type"] == "fall")
    assert fall["population"] == "65-plus" and fall["national_estimate_low"] < fall["national_estimate"] < fall["national_estimate_high"]
    text = runner.invoke(cli, ["priors", "show", "latest", "--object", "stairs", "--population", "65-plus", "--home", str(home)])
    assert "95% CI" in text.output and "unstable" in text.output
    bad = runner.invoke(cli, ["priors", "show", "latest", "--population", "under-5", "--home", str(home)])
    assert bad.exit_code == 1 and "has no population 'under-5'" in bad.output
    runner.invoke(cli, ["priors", "build", "--population", "home,65-plus", "--k", "2", "--home", str(home), "--json"])
    versions = PriorStore(home / "priors").list()
    diffed = runner.invoke(cli, ["priors", "diff", versions[1]["version"], versions[0]["version"],
                                 "--population", "65-plus", "--home", str(home), "--json"])
    assert diffed.exit_code == 0, (diffed.output, diffed.exception)
    changed = json.loads(diffed.output)["changed"]
    assert changed and {r["population"] for r in changed} == {"65-plus"}
    ev = runner.invoke(cli, ["priors", "evaluate", "latest", "--population", "65-plus", "--folds", "2",
                             "--home", str(home), "--json"])
    assert ev.exit_code == 0, ev.output
    assert json.loads(ev.output)["population"]["name"] == "65-plus"


def test_a_source_without_a_survey_design_leaves_the_national_columns_null(tmp_path):
    header = ["CPSC_Case_Number", "Treatment_Date", "Diagnosis", "Fire_Involvement", "Narrative",
              "Product_1", "Product_2", "Product_3"]
    rows = [[str(i), "01/15/2019", "59", "0", "CUT FINGER", KNIFE, "0", "0"] for i in range(1, 6)]
    ingest_files(tmp_path / "w.duckdb", [write_rows(tmp_path / "old.csv", rows, header=header)], "neiss")
    out = build_priors(tmp_path / "w.duckdb", tmp_path / "p", populations="home")
    prior = PriorStore(tmp_path / "p").load(out["version"])
    frame = prior.rows("object_risk", every_population=True)
    assert frame["national_estimate"].isna().all() and frame["unstable"].isna().all()
    assert prior.manifest["national"]["reports_without_design"] == 5 and prior.manifest["national"]["strata"] == 0
    assert prior.population("home").object_risk["total"].sum() == 0          # no location: in no location band
    assert prior.object_risk.set_index(["object", "accident_type"]).loc[("knife", "cut"), "count"] == 5
