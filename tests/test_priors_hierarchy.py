"""``--smoothing hierarchical``: the family table, the hierarchy's fits, the build and evaluate."""
from __future__ import annotations

import copy

import numpy as np
import pytest

from priors import hierarchy, smoothing
from priors.build import build_priors
from priors.evaluate import evaluate_priors
from priors.families import load_families
from priors.store import PriorStore, PriorVersion
from priors.vocabulary import load_vocabulary
from priors_fakes import make_warehouse, write_vocabulary
from warehouse.errors import UserError


def test_shipped_family_table_gives_every_coded_object_a_family():
    fams = load_families()
    vocab = load_vocabulary()
    of = fams.of_objects(vocab)
    coded = {o for o, m, _ in vocab.rows if m == "product_code"}
    assert coded == set(of)
    assert of["knife"] == "cutlery" and of["stove"] == of["oven"] == of["microwave"]
    assert of["stairs"] == "stairs and steps" and of["chair"] == of["sofa"] == "seating"


def test_object_family_is_the_majority_of_its_codes_ties_to_the_first(tmp_path):
    fams = tmp_path / "f.csv"
    fams.write_text("code_from,code_to,family\n1,9,a\n10,19,b\n", encoding="utf-8")
    vocab = load_vocabulary(write_vocabulary(tmp_path / "v.csv", [
        ("x", "product_code", "12"), ("x", "product_code", "3"), ("x", "product_code", "4"),
        ("y", "product_code", "15"), ("y", "product_code", "2"), ("z", "product_code", "77"),
        ("w", "product_keyword", "W")]))
    assert load_families(fams).of_objects(vocab) == {"x": "a", "y": "b"}


@pytest.mark.parametrize("text, message", [
    ("from,to,family\n1,2,a\n", "header"),
    ("code_from,code_to,family\n1,x,a\n", "line 2: code_from and code_to must be integers"),
    ("code_from,code_to,family\n5,2,a\n", "line 2: code_from 5 is above code_to 2"),
    ("code_from,code_to,family\n1,5,a\n4,9,b\n", "line 3: codes 4–9 overlap 1–5"),
    ("code_from,code_to,family\n1,5,\n", "line 2: the family name is empty"),
    ("code_from,code_to,family\n", "no ranges"),
])
def test_a_bad_family_table_is_a_user_error(tmp_path, text, message):
    path = tmp_path / "f.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(UserError, match=message):
        load_families(path)


def test_a_rare_object_borrows_from_its_family_not_from_the_base_rate():
    """Family 0: cutlery-like (cut rate ~0.9), family 1: furniture-like (~0.05). A rare object of
    family 0 must get a prior near 0.9 (the base rate is far lower); an object alone in its family
    falls back to the base rate (leave-one-out), and so does one without family."""
    rng = np.random.default_rng(0)
    totals = np.array([200, 150, 120, 2, 300, 250, 180, 3, 40, 5])
    family = np.array([0, 0, 0, 0, 1, 1, 1, 1, 2, -1])
    rates = np.array([0.9, 0.85, 0.92, 0.9, 0.05, 0.04, 0.06, 0.05, 0.3, 0.3])
    count = rng.binomial(totals, rates).astype(float)[:, None]
    fit = hierarchy.fit_all(count, totals.astype(float), family, 3)
    base = smoothing.pooled_rate(count[:, 0], totals)
    assert fit.prior[3, 0] > 0.8 and fit.prior[7, 0] < 0.1
    assert fit.prior[8, 0] == pytest.approx(base) and fit.prior[9, 0] == pytest.approx(base)
    # leave-one-out: object 0's prior is its family's rate without its own reports
    others = count[1:4, 0].sum(), totals[1:4].sum()
    m = fit.family_strength[0]
    assert fit.prior[0, 0] == pytest.approx((others[0] + m * base) / (others[1] + m))
    assert fit.risk[3, 0] == pytest.approx(smoothing.smooth(count[3, 0], totals[3], fit.prior[3, 0], fit.object_strength[3, 0]))


def test_the_family_level_is_blended_in_only_as_far_as_a_type_follows_its_families():
    """Type 0 follows the families (0.9 vs 0.05), type 1 does not (every object 0.3, families
    drawn at random): type 0 takes the family rate whole, type 1 stays near the base rate."""
    rng = np.random.default_rng(1)
    family = np.repeat([0, 1], 20)
    totals = np.full(40, 60.0)
    rates = np.c_[np.where(family == 0, 0.9, 0.05), np.full(40, 0.3)]
    count = rng.binomial(totals.astype(int)[:, None], rates).astype(float)
    fit = hierarchy.fit_all(count, totals, family, 2)
    assert fit.blend[0] == 1.0 and fit.blend[1] <= 0.5
    base = smoothing.pooled_rate(count[:, 1], totals)
    assert np.abs(fit.prior[:, 1] - base).max() < np.abs(fit.family_loo[:, 1] - base).max()
    assert fit.prior[:, 0] == pytest.approx(fit.family_loo[:, 0])


def test_each_family_gets_its_own_strength_held_by_the_hyper_prior():
    """Family 0's objects all share one rate (the prior explains them: strong shrinkage), family
    1's are spread from 0.02 to 0.98 (weak); family 2 has one report: it stays at the centre."""
    rng = np.random.default_rng(2)
    family = np.r_[np.zeros(15, int), np.ones(15, int), [2]]
    totals = np.r_[np.full(30, 40.0), [1.0]]
    rates = np.r_[np.full(15, 0.5), np.linspace(0.02, 0.98, 15), [0.5]]
    count = rng.binomial(totals.astype(int), rates).astype(float)
    prior = np.full(31, 0.5)
    m = hierarchy.family_strengths(count, totals, prior, family, centre=10.0)
    assert m[0] > 30 and m[15] < 5
    assert len(set(m[:15])) == 1 and len(set(m[15:30])) == 1
    # one report says nothing about a strength (its likelihood is flat): the hyper-prior's centre
    with_hyper = smoothing.fit_strength(count[30:], totals[30:], prior[30:], log_prior=(np.log(10.0), 1.0))
    assert with_hyper == pytest.approx(m[30]) == pytest.approx(10.0, rel=1e-3)


def test_a_population_moves_all_by_its_family_difference():
    """A population whose family 0 has a much higher rate than all's: its objects of family 0 are
    pulled up from all's risk even with few reports of their own; family 1 stays with all."""
    totals = np.array([100.0, 100.0, 100.0, 100.0])
    family = np.array([0, 0, 1, 1])
    count = np.array([[20.0], [20.0], [50.0], [50.0]])
    parent = hierarchy.fit_all(count, totals, family, 2)
    p_total = np.array([30.0, 1.0, 30.0, 1.0])
    p_count = np.array([[27.0], [1.0], [15.0], [0.0]])
    pop = hierarchy.fit_population(p_count, p_total, family, 2, parent)
    assert pop.prior[1, 0] > parent.risk[1, 0] + 0.3
    assert abs(pop.prior[3, 0] - parent.risk[3, 0]) < 0.1


def test_pairs_combine_their_objects_in_log_odds():
    """mix 0: the mean of the log-odds (0.1 and 0.9 → 0.5; 0.1 and 0.5 → 0.25); mix 1: the larger
    risk; ``probability``: model 1's arithmetic mean."""
    assert hierarchy.combine(np.array([0.1]), np.array([0.9]), 0.0) == pytest.approx(0.5)
    assert hierarchy.combine(np.array([0.1]), np.array([0.5]), 0.0) == pytest.approx(0.25)
    assert hierarchy.combine(np.array([0.1]), np.array([0.5]), 1.0) == pytest.approx(0.5)
    assert hierarchy.combine(np.array([0.1]), np.array([0.5]), 0.0, "probability") == pytest.approx(0.3)


def test_pairs_above_their_objects_get_a_positive_shift():
    """Pairs whose rate (0.5) is above what their objects' risks (0.3 each) combine to: the fitted
    shift is positive and moves the prior towards 0.5; pairs at their objects' rate get none."""
    rng = np.random.default_rng(4)
    n = 300
    total = np.full(n, 8.0)
    risk = np.full((n, 2), 0.3)
    count = np.c_[rng.binomial(8, 0.5, n), rng.binomial(8, 0.3, n)].astype(float)
    out = hierarchy.pair_priors(count, total, risk, risk, np.full(n, 1.0), np.full(n, -1))
    assert out["shift"][0] == max(hierarchy.SHIFT_GRID) and out["prior"][0, 0] > 0.35
    assert out["shift"][1] == 0.0 and out["prior"][0, 1] == pytest.approx(0.3)


def test_pairs_of_rare_objects_follow_their_family_pair():
    """Many pairs of one family pair with a rate far from their objects' risks: rare pairs get
    the family pair's rate (tau finite), a pair of another family pair keeps its objects' mean."""
    n = 40
    count = np.r_[np.full(n, 4.0), [0.0]][:, None]
    total = np.r_[np.full(n, 5.0), [5.0]]
    risk = np.full((n + 1, 1), 0.1)
    out = hierarchy.pair_priors(count, total, risk, risk, np.full(n + 1, 1.0), np.r_[np.zeros(n, int), [7]])
    assert out["tau"][0] is not None and out["prior"][0, 0] > 0.5
    # the other family pair keeps its objects' combined risk (with the type's fitted pair shift)
    assert out["prior"][-1, 0] == pytest.approx(hierarchy.combine(0.1, 0.1, out["mix"][0], shift=out["shift"][0]))
    assert out["prior"][-1, 0] < 0.2


@pytest.fixture
def family_home(tmp_path):
    """Two families: knives 1–3 (cut) and chairs 10–13 (fall); knife3 and chair13 are rare."""
    reports, i = [], 0
    def add(code, types, n):
        nonlocal i
        for _ in range(n):
            i += 1
            reports.append({"id": i, "products": [code], "types": types})
    for code in (1, 2):
        add(code, ["cut"], 30); add(code, ["fall"], 3)
    add(3, ["cut"], 1)
    for code in (10, 11, 12):
        add(code, ["fall"], 30); add(code, ["cut"], 2)
    add(13, ["fall"], 1)
    for n in range(6):
        i += 1
        reports.append({"id": i, "products": [1, 10], "types": ["cut"]})
    db = tmp_path / "w.duckdb"
    make_warehouse(db, reports)
    vocab = write_vocabulary(tmp_path / "v.csv", [(f"knife{c}", "product_code", str(c)) for c in (1, 2, 3)]
                             + [(f"chair{c}", "product_code", str(c)) for c in (10, 11, 12, 13)])
    fams = tmp_path / "f.csv"
    fams.write_text("code_from,code_to,family\n1,9,cutlery\n10,19,seating\n", encoding="utf-8")
    return db, vocab, fams, tmp_path / "priors"


def test_build_hierarchical_publishes_the_hierarchy_and_hashes_the_family_table(family_home, tmp_path):
    db, vocab, fams, priors = family_home
    out = build_priors(db, priors, vocabulary=vocab, smoothing="hierarchical", pair_smoothing="hierarchical",
                       families=fams, min_share=0.0)
    version = PriorStore(priors).load(out["version"])
    assert version.risk("knife3", "cut") > 0.6 > version.risk("chair13", "cut")
    m = version.manifest
    assert m["params"]["families"] == load_families(fams).sha256 == m["families"]["sha256"]
    assert m["smoothing"]["families"]["cutlery"]["cut"] > 0.7
    rows = version.object_risk.set_index(["object", "accident_type"])
    t = m["smoothing"]["types"]["cut"]
    assert t["prior"] == "product family" and t["strength"] > 0
    assert version.phi("knife1", "chair10", "cut") > 0.5
    # a pair the table lacks: mix·max + (1 − mix)·mean of the two single risks' log-odds + shift, as fitted
    mix, shift = (m["smoothing"]["pairs"]["types"]["cut"][key] for key in ("mix", "shift"))
    a, b = version.risk("knife3", "cut"), version.risk("chair13", "cut")
    la, lb = np.log(a / (1 - a)), np.log(b / (1 - b))
    expected = 1 / (1 + np.exp(-(mix * max(la, lb) + (1 - mix) * (la + lb) / 2 + shift)))
    assert m["smoothing"]["pairs"]["combine"] == "log-odds" and m["params"]["hierarchy"] == hierarchy.MODEL
    assert version.phi("knife3", "chair13", "cut") == pytest.approx(expected)
    # a model-1 manifest (no pairs.combine) keeps combining the probabilities themselves
    old = copy.deepcopy(m)
    for record in (old["smoothing"], old["populations"]["all"]["smoothing"]):
        del record["pairs"]["combine"]
        record["pairs"]["types"]["cut"]["mix"] = 0.0
    model_1 = PriorVersion(version.version, old, version.object_risk, version.pair_risk)
    assert model_1.phi("knife3", "chair13", "cut") == pytest.approx((a + b) / 2)
    for record in (old["smoothing"], old["populations"]["all"]["smoothing"]):
        record["pairs"]["combine"] = "log-odds"
        record["pairs"]["types"]["cut"]["shift"] = 0.5
    at_mean = PriorVersion(version.version, old, version.object_risk, version.pair_risk)
    assert at_mean.phi("knife3", "chair13", "cut") == pytest.approx(1 / (1 + np.exp(-((la + lb) / 2 + 0.5))))
    # another family table is another version; the default build records no family table at all
    other = tmp_path / "g.csv"
    other.write_text("code_from,code_to,family\n1,19,everything\n", encoding="utf-8")
    assert build_priors(db, priors, vocabulary=vocab, smoothing="hierarchical", families=other,
                        min_share=0.0)["version"] != out["version"]
    plain = PriorStore(priors).manifest(build_priors(db, priors, vocabulary=vocab)["version"])
    assert "families" not in plain["params"] and "families" not in plain
    assert rows.loc[("knife3", "cut"), "count"] == 1


def test_pair_hierarchical_needs_object_hierarchical(family_home):
    db, vocab, fams, priors = family_home
    with pytest.raises(UserError, match="--pair-smoothing hierarchical needs --smoothing hierarchical"):
        build_priors(db, priors, vocabulary=vocab, smoothing="empirical-bayes", pair_smoothing="hierarchical")


def test_evaluate_compares_hierarchical_for_objects_pairs_and_populations(family_home):
    db, vocab, fams, _ = family_home
    out = evaluate_priors(db, vocabulary=vocab, families=fams, folds=3, population="all")
    assert {"laplace", "empirical-bayes", "hierarchical"} <= set(out["log_loss"])
    assert "hierarchical" in out["pairs"]["log_loss"]
    assert out["log_loss"]["hierarchical"]["overall"] < out["log_loss"]["empirical-bayes"]["overall"]
    pop = out["population"]
    assert {"population/hierarchical", "all/hierarchical"} <= set(pop["log_loss"])
    assert pop["pair_cases"] == out["pair_cases"] and "population/shrunk/empirical-bayes" in pop["pairs"]["log_loss"]


def test_show_ranks_the_objects_most_prone_to_a_type(family_home, tmp_path):
    import json

    from click.testing import CliRunner

    from flows.cli import cli

    db, vocab, fams, _ = family_home
    home = tmp_path / "home"
    home.mkdir()
    (home / "warehouse.duckdb").write_bytes(db.read_bytes())
    version = build_priors(home / "warehouse.duckdb", home / "priors", vocabulary=vocab, min_share=0.0)["version"]
    res = CliRunner().invoke(cli, ["priors", "show", version, "--type", "cut", "--top", "2", "--home", str(home), "--json"])
    assert res.exit_code == 0, res.output
    rows = json.loads(res.output)["rows"]
    assert [r["object"] for r in rows] == ["knife1", "knife2"]     # laplace: 37/41 and 31/35 above knife3's 2/3
    assert all(r["accident_type"] == "cut" for r in rows) and rows[0]["risk"] >= rows[1]["risk"]
    bad = CliRunner().invoke(cli, ["priors", "show", version, "--top", "2", "--home", str(home)])
    assert bad.exit_code != 0 and "give --type too" in bad.output
    other = CliRunner().invoke(cli, ["priors", "show", version, "--type", "poison", "--home", str(home)])
    assert other.exit_code != 0 and "not in prior version" in other.output


def test_evaluate_of_a_version_uses_its_family_table(family_home):
    db, vocab, fams, priors = family_home
    version = build_priors(db, priors, vocabulary=vocab, smoothing="hierarchical", families=fams, min_share=0.0)["version"]
    table = load_families(fams)
    stored = PriorStore(priors).families_path(version)
    assert stored.read_bytes() == table.content and PriorStore(priors).verify(version)["ok"]
    fams.unlink()                                   # the store keeps its own copy
    with_version = evaluate_priors(db, priors_dir=priors, version=version, folds=3)
    assert with_version["log_loss"]["hierarchical"] == evaluate_priors(db, vocabulary=vocab, families=table, folds=3)["log_loss"]["hierarchical"]
    stored.write_text("code_from,code_to,family\n1,99,x\n", encoding="utf-8")
    assert any("families/" in p for p in PriorStore(priors).verify(version)["problems"])
    assert with_version["log_loss"]["hierarchical"] != evaluate_priors(db, vocabulary=vocab, folds=3)["log_loss"]["hierarchical"]
