"""Prior quality: cross-validation, metrics, and the improved smoothing modes on data with known truth."""
from __future__ import annotations

import numpy as np
import pytest

from priors.build import build_priors
from priors.evaluate import by_support, calibration, evaluate_priors, log_loss, pair_incidence, scores
from priors.smoothing import fit_strength
from priors.store import PriorStore
from priors_fakes import make_warehouse, write_vocabulary
from warehouse.errors import UserError

TYPES = ("cut", "fire", "fall")
BASE = np.array([0.25, 0.03, 0.35])


def synthetic(n_reports: int = 3000, n_objects: int = 150, seed: int = 7):
    """Objects with true per-type rates around skewed base rates (fire rare); object popularity
    Zipf-like so that most objects are sparse; a report with two objects has the mean of their rates."""
    rng = np.random.default_rng(seed)
    strength = 8.0
    truth = rng.beta(BASE * strength, (1 - BASE) * strength, size=(n_objects, 3))
    popularity = 1.0 / np.arange(1, n_objects + 1)
    popularity /= popularity.sum()
    reports = []
    for i in range(n_reports):
        two = rng.random() < 0.4
        objs = rng.choice(n_objects, size=2 if two else 1, replace=False, p=popularity)
        rate = truth[objs].mean(axis=0)
        types = [t for t, hit in zip(TYPES, rng.random(3) < rate) if hit]
        reports.append({"id": f"s{i:05d}", "products": [int(o) + 1 for o in objs], "types": types})
    vocab = [(f"obj{o + 1:03d}", "product_code", str(o + 1)) for o in range(n_objects)]
    return reports, vocab


@pytest.fixture(scope="module")
def synthetic_home(tmp_path_factory):
    root = tmp_path_factory.mktemp("synthetic")
    reports, vocab = synthetic()
    make_warehouse(root / "w.duckdb", reports)
    return root / "w.duckdb", write_vocabulary(root / "v.csv", vocab), reports


def test_improved_modes_are_not_worse_than_laplace_on_known_truth(synthetic_home):
    db, vocab, _ = synthetic_home
    out = evaluate_priors(db, vocabulary=vocab, folds=5)
    ll, br = out["log_loss"], out["brier"]
    assert ll["empirical-bayes"]["overall"] <= ll["laplace"]["overall"]
    assert br["empirical-bayes"]["overall"] <= br["laplace"]["overall"]
    assert ll["empirical-bayes"]["fire"] < ll["laplace"]["fire"]          # laplace's pull to 1/N hurts the rare type
    pll, pbr = out["pairs"]["log_loss"], out["pairs"]["brier"]
    for mode in ("shrunk", "shrunk/empirical-bayes"):
        assert pll[mode]["overall"] <= pll["laplace"]["overall"]
        assert pbr[mode]["overall"] <= pbr["laplace"]["overall"]
    assert ll["laplace"]["overall"] < ll["raw"]["overall"]                 # smoothing beats the raw ratio
    assert ll["empirical-bayes"]["overall"] < ll["base_rate"]["overall"]   # objects carry information
    assert out["cases"] > 0 and out["pair_cases"] > 0 and out["reports"] == 3000


def test_evaluation_is_deterministic_and_independent_of_load_order(synthetic_home, tmp_path):
    db, vocab, reports = synthetic_home
    a = evaluate_priors(db, vocabulary=vocab, folds=4, seed=3)
    b = evaluate_priors(db, vocabulary=vocab, folds=4, seed=3)
    assert a == b
    shuffled = tmp_path / "shuffled.duckdb"
    make_warehouse(shuffled, list(reversed(reports)))
    c = evaluate_priors(shuffled, vocabulary=vocab, folds=4, seed=3)
    assert c["log_loss"] == a["log_loss"] and c["pairs"]["brier"] == a["pairs"]["brier"]
    d = evaluate_priors(db, vocabulary=vocab, folds=4, seed=4)
    assert d["log_loss"] != a["log_loss"]


def test_evaluate_a_version_uses_its_parameters(synthetic_home, tmp_path):
    db, vocab, _ = synthetic_home
    built = build_priors(db, tmp_path / "priors", vocabulary=vocab, k=2.0, smoothing="empirical-bayes", pair_smoothing="shrunk")
    by_version = evaluate_priors(db, priors_dir=tmp_path / "priors", version="latest", folds=3)
    direct = evaluate_priors(db, vocabulary=vocab, k=2.0, folds=3)
    assert by_version["version"] == built["version"] and by_version["log_loss"] == direct["log_loss"]
    manifest = PriorStore(tmp_path / "priors").manifest(built["version"])
    fitted = manifest["smoothing"]["types"]
    assert manifest["params"]["smoothing"] == "empirical-bayes" and fitted["fire"]["prior_mean"] < 0.1
    assert 0 < fitted["fire"]["strength"] < 1e6
    assert manifest["smoothing"]["pairs"]["mode"] == "shrunk"
    with pytest.raises(UserError, match="--folds"):
        evaluate_priors(db, vocabulary=vocab, folds=1)


def test_shrunk_pairs_fall_back_on_the_single_objects(synthetic_home, tmp_path):
    db, vocab, _ = synthetic_home
    store = PriorStore(tmp_path / "p")
    prior = store.load(build_priors(db, tmp_path / "p", vocabulary=vocab, smoothing="empirical-bayes",
                                    pair_smoothing="shrunk")["version"])
    meta = prior.manifest["smoothing"]
    pairs = prior.pair_risk
    one = pairs[(pairs["total"] == 1) & (pairs["accident_type"] == "fire")].iloc[0]
    mean_single = (prior.risk(one["object_a"], "fire") + prior.risk(one["object_b"], "fire")) / 2
    m = meta["pairs"]["types"]["fire"]["strength"]
    assert one["phi"] == pytest.approx((one["count"] + m * mean_single) / (1 + m))
    # a pair never seen: the mean of the single risks, not 1/N
    seen = set(zip(pairs["object_a"], pairs["object_b"]))
    a, b = next((x, y) for x in sorted(prior.object_risk["object"].unique()) for y in sorted(prior.object_risk["object"].unique())
                if x < y and (x, y) not in seen)
    assert prior.phi(a, b, "cut") == pytest.approx((prior.risk(a, "cut") + prior.risk(b, "cut")) / 2)
    assert prior.missing_phi("fire") == pytest.approx(meta["types"]["fire"]["prior_mean"])


def test_metric_functions_by_hand():
    assert log_loss(np.array([0.5]), np.array([1.0]))[0] == pytest.approx(np.log(2))
    assert log_loss(np.array([0.0]), np.array([1.0]))[0] == pytest.approx(-np.log(1e-6))
    s = scores({"m": np.array([[0.2, 0.9]])}, np.array([[0.0, 1.0]]), ("cut", "fire"))
    assert s["brier"]["m"] == {"overall": pytest.approx((0.04 + 0.01) / 2), "cut": pytest.approx(0.04), "fire": pytest.approx(0.01)}
    cal = calibration({"m": np.array([[0.05, 0.07, 0.95]])}, np.array([[0.0, 1.0, 1.0]]))["m"]
    assert cal == [{"bin": [0.0, 0.1], "cases": 2, "mean_predicted": pytest.approx(0.06), "observed": 0.5},
                   {"bin": [0.9, 1.0], "cases": 1, "mean_predicted": pytest.approx(0.95), "observed": 1.0}]


def test_pair_incidence_and_strength_fit():
    reports = np.array([0, 0, 0, 1, 2, 2])
    objects = np.array([1, 4, 7, 3, 5, 2])
    r, a, b = pair_incidence(reports, objects)
    assert sorted(zip(r.tolist(), a.tolist(), b.tolist())) == [(0, 1, 4), (0, 1, 7), (0, 4, 7), (2, 2, 5)]
    rng = np.random.default_rng(0)
    p = rng.beta(2.0, 18.0, size=4000)          # true strength 20 around 0.1
    n = np.full(4000, 30)
    c = rng.binomial(n, p)
    assert 12 < fit_strength(c, n, 0.1) < 30


def test_support_bins_by_hand():
    p = {m: np.array([[0.5], [0.5], [0.9]]) for m in ("laplace", "empirical-bayes", "base_rate")}
    p["base_rate"] = np.array([[0.5], [0.5], [0.5]])
    out = by_support(p, np.array([[1.0], [0.0], [1.0]]), np.array([0.0, 2.0, 500.0]), edges=(0, 1, 10))
    assert [(b["total_from"], b["total_below"], b["cases"]) for b in out] == [(0, 1, 1), (1, 10, 1), (10, None, 1)]
    assert out[2]["log_loss"]["laplace"] == pytest.approx(-np.log(0.9))
    assert out[2]["log_loss"]["base_rate"] == pytest.approx(np.log(2))


def test_support_shows_well_observed_objects_beat_the_base_rate(synthetic_home):
    db, vocab, _ = synthetic_home
    out = evaluate_priors(db, vocabulary=vocab, folds=3)
    support = out["support"]
    assert sum(b["cases"] for b in support) == out["cases"]
    assert support[-1]["total_below"] is None and [b["total_from"] for b in support] == sorted(b["total_from"] for b in support)
    well = [b for b in support if b["total_from"] >= 20]
    assert well and all(b["log_loss"]["laplace"] < b["log_loss"]["base_rate"] for b in well)
