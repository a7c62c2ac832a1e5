"""Priors from the real NEISS samples in ../shared/data (skipped when absent): plausible orderings."""
from __future__ import annotations

import pytest

from priors.build import build_priors
from priors.evaluate import evaluate_priors
from priors.store import PriorStore
from conftest import shared_file
from warehouse.ingest import ingest_files


@pytest.fixture(scope="module")
def real_prior(tmp_path_factory):
    sample = shared_file("neiss", "neiss_2017_2021_sample_10000.csv")
    codes = shared_file("neiss", "neiss_fmt_codes.csv")
    root = tmp_path_factory.mktemp("real")
    db = root / "warehouse.duckdb"
    assert sum(b["rows_loaded"] for b in ingest_files(db, [sample], "neiss-decoded", codes=codes)) == 10000
    built = build_priors(db, root / "priors")
    return db, root / "priors", PriorStore(root / "priors").load(built["version"])


def ranks(prior, accident_type: str, min_total: int = 10) -> list[str]:
    rows = prior.object_risk
    rows = rows[(rows["accident_type"] == accident_type) & (rows["total"] >= min_total)]
    return list(rows.sort_values("risk", ascending=False)["object"])


def test_real_samples_give_plausible_orderings(real_prior):
    _, _, prior = real_prior
    cut, fire, fall = ranks(prior, "cut"), ranks(prior, "fire"), ranks(prior, "fall")
    assert cut[0] == "knife"
    assert prior.risk("knife", "cut") > max(prior.risk("knife", "fire"), prior.risk("knife", "fall"))
    assert fire.index("stove") < len(fire) // 10                      # top decile of fire
    assert prior.risk("stove", "fire") > 10 * prior.risk("floor", "fire")
    for obj in ("stairs", "ladder"):
        assert fall.index(obj) < len(fall) // 5
        assert prior.risk(obj, "fall") > max(prior.risk(obj, "cut"), prior.risk(obj, "fire"))
    assert prior.risk("floor", "fall") > prior.risk("knife", "fall")
    # default min_share 0.0005 = 5 of 10,000 reports: stove (41), towel (9), candle (5) are kept, rarer ones not
    for obj in ("knife", "stove", "towel", "candle", "heater", "microwave", "pot"):
        assert not prior.is_excluded(obj)[0], obj
    rows = prior.object_risk[prior.object_risk["accident_type"] == "fire"]
    assert (rows["excluded"] == (rows["total"] < 5)).all()
    assert prior.manifest["reports"] == 10000


def test_the_design_share_filter_stays_available(real_prior):
    db, priors, _ = real_prior
    strict_dir = priors.parent / "strict"          # its own store: `latest` of the fixture's stays the default build
    strict = PriorStore(strict_dir).load(build_priors(db, strict_dir, min_share=0.005)["version"])
    assert strict.manifest["params"]["min_share"] == 0.005
    assert not strict.is_excluded("knife")[0] and strict.is_excluded("stove")[0]   # 41 of 10,000 < 0.5 %
    assert strict.is_excluded("stove")[1] == "share 0.004100 below min_share 0.005"


def test_real_pairs_and_evaluation(real_prior):
    db, priors, prior = real_prior
    pairs = prior.pair_risk
    bed_floor = pairs[(pairs["object_a"] == "bed") & (pairs["object_b"] == "floor")]
    assert len(bed_floor) == 3 and bed_floor["total"].iloc[0] >= 100
    assert prior.phi("floor", "bed", "fall") > 0.7
    out = evaluate_priors(db, priors_dir=priors, version="latest", folds=5)
    ll = out["log_loss"]
    assert ll["laplace"]["overall"] < ll["base_rate"]["overall"] and ll["laplace"]["overall"] < ll["raw"]["overall"]
    assert out["reports"] > 6000 and out["pair_cases"] > 1000


def test_decoded_sample_without_codes_gives_the_same_totals(tmp_path):
    """The labels in the default vocabulary make ``--codes`` optional: ingesting the decoded sample
    without the code table (names only) gives exactly the same ``total`` per object."""
    from warehouse.ingest import ingest_files

    sample = shared_file("neiss", "neiss_2017_2021_sample_10000.csv")
    codes = shared_file("neiss", "neiss_fmt_codes.csv")
    totals = {}
    for name, code_table in (("with", codes), ("without", None)):
        db = tmp_path / f"{name}.duckdb"
        ingest_files(db, [sample], "neiss-decoded", codes=code_table)
        built = build_priors(db, tmp_path / f"priors-{name}")
        assert built["warnings"] == [] and built["mapped_reports"] > 0.6 * built["reports"]
        rows = PriorStore(tmp_path / f"priors-{name}").load(built["version"]).object_risk
        totals[name] = dict(zip(rows["object"], rows["total"]))
        totals[name + "_mapped"] = built["mapped_reports"]
    assert totals["with"] == totals["without"]
    assert totals["with_mapped"] == totals["without_mapped"]
    assert totals["with"]["knife"] > 100
