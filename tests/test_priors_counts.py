"""Counts, share filter and smoothing on hand-computed warehouses (DESIGN §1)."""
from __future__ import annotations

import math

import pytest

from priors.build import build_priors
from priors.store import PriorStore
from priors_fakes import make_warehouse, write_vocabulary
from warehouse.errors import UserError

VOCAB = [("towel", "product_code", "666"), ("stove", "product_code", "279"), ("knife", "product_code", "464"),
         ("knife", "product_keyword", "包丁"), ("candle", "narrative_keyword", "candle"), ("ladder", "product_code", "618")]


@pytest.fixture
def vocab(tmp_path):
    return write_vocabulary(tmp_path / "vocab.csv", VOCAB)


def build(tmp_path, reports, vocab, **kw):
    db = tmp_path / "w.duckdb"
    if not db.exists():
        make_warehouse(db, reports)
    out = build_priors(db, tmp_path / "priors", vocabulary=vocab, **kw)
    return PriorStore(tmp_path / "priors").load(out["version"]), out


def rows(prior, table="object_risk"):
    frame = getattr(prior, table)
    key = ["object", "accident_type"] if table == "object_risk" else ["object_a", "object_b", "accident_type"]
    return {tuple(r[k] for k in key): r for r in frame.to_dict("records")}


def test_worked_example_towel_stove_fire_is_7_of_13(tmp_path, vocab):
    reports = [{"id": f"r{i}", "products": [666, 279], "types": ["fire"] if i < 6 else ["fall"] if i < 8 else []}
               for i in range(10)]
    prior, _ = build(tmp_path, reports, vocab, min_share=0.0)
    pair = rows(prior, "pair_risk")[("stove", "towel", "fire")]
    assert (pair["count"], pair["total"]) == (6, 10)
    assert pair["phi"] == pytest.approx(7 / 13)
    assert prior.phi("towel", "stove", "fire") == prior.phi("stove", "towel", "fire") == pytest.approx(7 / 13)
    assert prior.phi("towel", "stove", "fall") == pytest.approx(3 / 13)
    assert prior.risk("towel", "fire") == pytest.approx(7 / 13)


def test_hand_computed_counts_pairs_and_denominator(tmp_path, vocab):
    reports = [
        # maps twice to knife (code and Japanese keyword): counts once
        {"id": "a", "products": [464, "文化包丁"], "types": ["cut"]},
        # three objects: three pairs
        {"id": "b", "products": [464, 666, 279], "types": ["cut", "fire"], "narrative": None},
        # narrative keyword, case-insensitive
        {"id": "c", "products": [666], "types": ["fire"], "narrative": "PT KNOCKED OVER A CANDLE"},
        # unmapped reports still count in `reports`
        {"id": "d", "products": [1205], "types": ["fall"]},
        {"id": "e", "products": [], "types": []},
    ]
    prior, out = build(tmp_path, reports, vocab, min_share=0.0)
    assert out["reports"] == 5 and prior.manifest["reports"] == 5
    obj = rows(prior)
    assert (obj[("knife", "cut")]["count"], obj[("knife", "cut")]["total"]) == (2, 2)
    assert obj[("knife", "cut")]["share"] == pytest.approx(2 / 5)
    assert (obj[("towel", "fire")]["count"], obj[("towel", "fire")]["total"]) == (2, 2)
    assert (obj[("candle", "fire")]["count"], obj[("candle", "fire")]["total"]) == (1, 1)
    assert obj[("towel", "cut")]["risk"] == pytest.approx((1 + 1) / (2 + 3))
    pairs = rows(prior, "pair_risk")
    assert {(a, b) for a, b, _ in pairs} == {("knife", "towel"), ("knife", "stove"), ("stove", "towel"), ("candle", "towel")}
    assert pairs[("knife", "stove", "fire")]["total"] == 1 and pairs[("knife", "stove", "fire")]["count"] == 1
    assert len(prior.pair_risk) == 4 * 3


def test_rare_object_raw_one_versus_smoothed(tmp_path, vocab):
    reports = [{"id": "x", "products": [618], "types": ["fall"]}] + [{"id": f"k{i}", "products": [464], "types": ["cut"]} for i in range(99)]
    prior, _ = build(tmp_path, reports, vocab, min_share=0.0)
    ladder = rows(prior)[("ladder", "fall")]
    assert ladder["risk_raw"] == 1.0
    assert ladder["risk"] == pytest.approx((1 + 1) / (1 + 3))      # one report: smoothing pulls 1.0 to 0.5
    knife = rows(prior)[("knife", "cut")]
    assert knife["risk_raw"] == 1.0 and knife["risk"] == pytest.approx(100 / 102)


def test_share_filter_and_objects_without_reports(tmp_path, vocab):
    reports = [{"id": f"k{i}", "products": [464], "types": ["cut"]} for i in range(199)] + [{"id": "t", "products": [666]}]
    prior, _ = build(tmp_path, reports, vocab, min_share=0.01)
    obj = rows(prior)
    towel = obj[("towel", "cut")]
    assert towel["excluded"] and towel["share"] == pytest.approx(1 / 200)
    assert towel["exclusion_reason"].startswith("share 0.005000 below min_share 0.01")
    stove = obj[("stove", "fire")]
    assert stove["total"] == 0 and stove["risk_raw"] is None or math.isnan(stove["risk_raw"])
    assert stove["risk"] == pytest.approx(1 / 3) and stove["excluded"] and stove["exclusion_reason"] == "no reports"
    assert prior.is_excluded("knife") == (False, None)
    assert prior.is_excluded("towel")[0] and prior.is_excluded("sofa") == (True, "not in prior vocabulary")
    assert prior.risk("sofa", "cut") is None


def test_k_and_configured_types(tmp_path, vocab):
    reports = [{"id": "a", "products": [464], "types": ["cut", "poison"]}, {"id": "b", "products": [464], "types": ["fire"]}]
    prior, _ = build(tmp_path, reports, vocab, min_share=0.0, k=2.0, types=("cut", "poison"))
    obj = rows(prior)
    assert prior.types == ("cut", "poison")
    assert obj[("knife", "cut")]["risk"] == pytest.approx((1 + 2) / (2 + 2 * 2))
    assert obj[("knife", "poison")]["count"] == 1 and obj[("knife", "poison")]["total"] == 2
    assert prior.missing_phi("cut") == pytest.approx(2 / (2 * 2))
    assert not any(r["accident_type"] == "fire" for r in prior.object_risk.to_dict("records"))


def test_batches_and_source_select_inputs(tmp_path, vocab):
    db = tmp_path / "w.duckdb"
    b1 = make_warehouse(db, [{"id": "a", "products": [464], "types": ["cut"]}], file="one.csv")
    b2 = make_warehouse(db, [{"id": "b", "products": [464], "types": ["fire"]}], file="two.csv", source="nite")
    all_ = build_priors(db, tmp_path / "p", vocabulary=vocab, min_share=0.0)
    only1 = build_priors(db, tmp_path / "p", vocabulary=vocab, min_share=0.0, batches=[b1])
    nite = build_priors(db, tmp_path / "p", vocabulary=vocab, min_share=0.0, sources=["nite"])
    assert len({all_["version"], only1["version"], nite["version"]}) == 3
    store = PriorStore(tmp_path / "p")
    assert [i["batch_id"] for i in store.manifest(all_["version"])["inputs"]] == [b1, b2]
    assert [i["file"] for i in store.manifest(only1["version"])["inputs"]] == ["one.csv"]
    assert store.manifest(nite["version"])["inputs"][0]["source"] == "nite"
    assert rows(store.load(only1["version"]))[("knife", "cut")]["count"] == 1
    with pytest.raises(UserError, match="not in the warehouse"):
        build_priors(db, tmp_path / "p", vocabulary=vocab, batches=[99])
    with pytest.raises(UserError, match="no batch"):
        build_priors(db, tmp_path / "p", vocabulary=vocab, sources=["jikojoho"])


def test_bad_parameters_and_missing_warehouse(tmp_path, vocab):
    with pytest.raises(UserError, match="No warehouse"):
        build_priors(tmp_path / "absent.duckdb", tmp_path / "p", vocabulary=vocab)
    make_warehouse(tmp_path / "w.duckdb", [{"id": "a", "products": [464], "types": ["cut"]}])
    for kw, msg in (({"k": 0}, "--k"), ({"min_share": 1.5}, "--min-share"), ({"types": ()}, "--types"),
                    ({"types": ("cut", "cut")}, "repeats"), ({"smoothing": "magic"}, "--smoothing"),
                    ({"pair_smoothing": "x"}, "--pair-smoothing")):
        with pytest.raises(UserError, match=msg):
            build_priors(tmp_path / "w.duckdb", tmp_path / "p", vocabulary=vocab, **kw)


@pytest.mark.parametrize("types, message", [
    ("cut,,fire", "empty type name"), ("cut,fire,", "empty type name"), (("cut", " ", "fire"), "empty type name"),
    ("cut,fire,cut", "repeats cut"), (" fire ,fire", "repeats fire"), ("", "at least one"), ((), "at least one")])
def test_types_with_empty_or_repeated_names_are_user_errors(tmp_path, vocab, types, message):
    make_warehouse(tmp_path / "w.duckdb", [{"id": "a", "products": [464], "types": ["cut"]}])
    with pytest.raises(UserError, match=message):
        build_priors(tmp_path / "w.duckdb", tmp_path / "p", vocabulary=vocab, types=types)
    assert not (tmp_path / "p" / "manifests").exists() or not any((tmp_path / "p" / "manifests").iterdir())


def test_types_string_and_sequence_give_the_same_version(tmp_path, vocab):
    make_warehouse(tmp_path / "w.duckdb", [{"id": "a", "products": [464], "types": ["cut"]}])
    text = build_priors(tmp_path / "w.duckdb", tmp_path / "p", vocabulary=vocab, types=" cut, fire ,fall")
    seq = build_priors(tmp_path / "w.duckdb", tmp_path / "p", vocabulary=vocab, types=("cut", "fire", "fall"))
    assert text["version"] == seq["version"] and seq["published"] is False
    assert PriorStore(tmp_path / "p").manifest(text["version"])["params"]["types"] == ["cut", "fire", "fall"]


def test_a_type_no_input_report_carries_is_a_warning(tmp_path, vocab):
    reports = [{"id": "a", "products": [464], "types": ["cut"]}, {"id": "b", "products": [618], "types": ["fall"]},
               {"id": "c", "products": [618], "types": ["fall", "cut"]}]
    prior, out = build(tmp_path, reports, vocab, min_share=0.0, types="cut,fire,fall,poison")
    missing = [w for w in out["warnings"] if w.startswith("Accident type")]
    assert len(missing) == 2 and out["warnings"] == missing      # coverage is fine: no other warning
    assert "'fire' is in no input report" in missing[0] and "'poison' is in no input report" in missing[1]
    assert missing[0].endswith("the inputs carry: cut (2), fall (2).")
    poison = prior.object_risk[prior.object_risk["accident_type"] == "poison"]
    assert (poison["count"] == 0).all() and len(poison) == len(VOCAB) - 1     # still published, every object
    again = build_priors(tmp_path / "w.duckdb", tmp_path / "priors", vocabulary=vocab, min_share=0.0,
                         types="cut,fire,fall,poison")
    assert again["published"] is False and again["warnings"] == out["warnings"]
    _, fine = build(tmp_path, reports, vocab, min_share=0.0, types="cut,fall")
    assert fine["warnings"] == []
