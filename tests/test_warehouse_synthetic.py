"""The synthetic NEISS export: deterministic, real codes, context pairs, malformed rows quarantined."""
from __future__ import annotations

import csv

import pytest

from tests.warehouse_helpers import identity_holds, neiss_row, query, write_rows
from warehouse.ingest import ingest_files
from demo_data.neiss import (DIAGNOSES, DX_WORDS, OUTCOMES, PAIRS, PRODUCTS, SAMPLE_MIX, WORDS,
                                 write_neiss_export)


def test_same_arguments_same_bytes(tmp_path):
    a = write_neiss_export(tmp_path / "a.csv", n_reports=400, seed=3)
    b = write_neiss_export(tmp_path / "b.csv", n_reports=400, seed=3)
    c = write_neiss_export(tmp_path / "c.csv", n_reports=400, seed=4)
    assert a.read_bytes() == b.read_bytes() != c.read_bytes()


def test_generated_batches_are_recorded_as_synthetic(tmp_path):
    """The generator marks what it writes; ingest records it per batch (a hand-made file is real)."""
    generated = write_neiss_export(tmp_path / "generated.csv", n_reports=300, seed=1)
    db = tmp_path / "warehouse.duckdb"
    [first] = ingest_files(db, [generated], "neiss")
    again = write_neiss_export(tmp_path / "again.csv", n_reports=300, seed=1)
    [skipped] = ingest_files(db, [again], "neiss")
    [real] = ingest_files(db, [write_rows(tmp_path / "real.csv", [neiss_row()])], "neiss")
    assert first["synthetic"] is True and skipped["skipped"] and skipped["synthetic"] is True
    assert real["synthetic"] is False
    assert query(db, "select file like '%generated.csv', synthetic from batches order by batch_id") == [(True, True),
                                                                                                      (False, False)]


@pytest.mark.parametrize("style, suffix, profile", [("yearly", ".csv", "neiss"), ("yearly", ".tsv", "neiss"),
                                                     ("decoded", ".csv", "neiss-decoded")])
def test_loads_with_its_profile(tmp_path, style, suffix, profile):
    path = write_neiss_export(tmp_path / f"synthetic{suffix}", n_reports=3000, seed=0, style=style)
    db = tmp_path / "warehouse.duckdb"
    [batch] = ingest_files(db, [path], profile)
    assert batch["rows_read"] == 3000 and identity_holds(batch)
    assert batch["rows_rejected"] == 6 and batch["rows_duplicate"] == 1
    reasons = {r for (r,) in query(db, "select reason from quarantine")}
    assert any(r == "missing report id" for r in reasons) and any(r.startswith("unparseable date") for r in reasons)
    assert any(r.startswith("wrong number of fields") for r in reasons)
    if style == "yearly":
        assert "product code 'KNIFE' is not a number" in reasons
        assert {c for (c,) in query(db, "select distinct product_code from report_products")} <= set(PRODUCTS)
    types = dict(query(db, "select accident_type, count(*) from report_types group by 1"))
    assert min(types.get(t, 0) for t in ("cut", "fire", "fall")) > 200
    pairs = set(query(db, "select a.product_name, b.product_name from report_products a join report_products b "
                          "using (source, report_id) where a.position < b.position"))
    label = PRODUCTS if style == "decoded" else None
    names = {(x, y) for x, y in pairs}
    if label:
        assert ("TOWELS OR CLOTHS", "GAS RANGES OR OVENS") in names
        assert ("RUGS OR CARPETS, NOT SPECIFIED", "STAIRS OR STEPS") in names
    else:
        codes = set(query(db, "select a.product_code, b.product_code from report_products a join report_products b "
                              "using (source, report_id) where a.position < b.position"))
        assert {(666, 279), (676, 1842), (464, 1864)} <= codes


def test_codes_and_labels_are_official(neiss_codes):
    with open(neiss_codes, encoding="utf-8") as fh:
        table = {(r["Format name"], int(r["Starting value for format"])): r["Format value label"]
                 for r in csv.DictReader(fh)}
    for code, label in PRODUCTS.items():
        assert table[("PROD", code)].split(" - ", 1)[1] == label
    for code, label in DIAGNOSES.items():
        assert table[("DIAG", code)].split(" - ", 1)[1] == label


def test_narratives_fit_the_diagnoses(tmp_path):
    # Was: every knife report a cut diagnosis, every stairs narrative a fall. The real sample has
    # knife reports of no type (5 %) and stairs reports that are not falls (17 %), so the checks
    # are now per row: the narrative's DX says the diagnosis, and only cut diagnoses say CUT.
    path = write_neiss_export(tmp_path / "d.csv", n_reports=600, seed=1, style="decoded", malformed=False)
    with open(path, encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    knives = [r for r in rows if r["Product_1"].startswith("KNIVES")]
    cuts = [r for r in knives if r["Diagnosis"] in ("LACERATION", "PUNCTURE", "AMPUTATION")]
    assert knives and len(cuts) >= 0.85 * len(knives)
    stairs = [r for r in rows if r["Product_1"] == "STAIRS OR STEPS"]
    falls = [r for r in stairs if any(w in r["Narrative"] for w in ("FELL", "SLIPPED", "TRIPPED"))]
    assert stairs and len(falls) >= 0.7 * len(stairs)
    codes = {v: k for k, v in DIAGNOSES.items()}
    for r in rows:
        assert " DX " + DX_WORDS[codes[r["Diagnosis"]]] in r["Narrative"]
        if " CUT " in r["Narrative"]:
            assert r["Diagnosis"] in ("LACERATION", "PUNCTURE", "AMPUTATION"), r["Narrative"]


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    """The demo's export (3,000 reports, seed 7) ingested: per report its product codes and types."""
    root = tmp_path_factory.mktemp("generated")
    path = write_neiss_export(root / "x.csv", n_reports=3000, seed=7, style="yearly", malformed=False)
    db = root / "w.duckdb"
    ingest_files(db, [path], "neiss")
    rows = query(db, "select r.report_id, list(distinct p.product_code order by p.product_code), "
                     "list(distinct t.accident_type) filter (where t.accident_type is not null) "
                     "from reports r join report_products p using (source, report_id) "
                     "left join report_types t using (source, report_id) group by 1")
    return [(frozenset(codes), frozenset(types or ())) for _, codes, types in rows]


def _share(reports, accident_type, has, alone=False):
    chosen = [t for codes, t in reports if has <= codes and (not alone or codes == has)]
    assert len(chosen) >= 15, (has, len(chosen))
    return sum(accident_type in t for t in chosen) / len(chosen)


def test_context_carries_the_signal(generated):
    assert _share(generated, "fire", {666}, alone=True) < 0.15            # a towel alone: seldom fire
    assert _share(generated, "fire", {666, 279}) > 0.65                   # a towel on a gas stove: fire
    assert _share(generated, "fall", {676, 1842}) > 0.85 > _share(generated, "fall", {676}, alone=True) - 0.05
    assert _share(generated, "cut", {464, 1864}) > 0.85
    assert _share(generated, "fall", {685, 1807}) > 0.7 > _share(generated, "fall", {685}, alone=True)
    assert _share(generated, "fire", {463, 617}) > 0.75 > _share(generated, "fire", {617}, alone=True)


def _tolerance(p: float, n: int) -> float:
    return 3 * (p * (1 - p) / n) ** 0.5 + 0.01


def test_single_products_follow_the_real_sample_mix(generated):
    """Products with enough reports keep the outcome shares measured on the real sample (± 3 binomial s.d.)."""
    for code, (_, mix) in SAMPLE_MIX.items():
        alone = [t for codes, t in generated if codes == {code}]
        if len(alone) < 120:
            continue
        shares = dict(zip(OUTCOMES, mix))
        for accident_type in ("cut", "fire", "fall"):
            want = sum(v for k, v in shares.items() if accident_type in k.split("+"))
            got = sum(accident_type in t for t in alone) / len(alone)
            assert abs(got - want) <= _tolerance(want, len(alone)), (code, accident_type, got, want)
        got = sum(not t for t in alone) / len(alone)
        assert abs(got - shares["none"]) <= _tolerance(shares["none"], len(alone)), (code, got)
    none = sum(not t for _, t in generated) / len(generated)
    assert 0.1 < none < 0.4                       # many reports are of no type (the sample: 39 %)


def test_every_generated_code_is_known_and_worded():
    codes = set(SAMPLE_MIX) | {c for pair in PAIRS for c in pair.products}
    assert codes <= set(PRODUCTS) and set(SAMPLE_MIX) <= set(WORDS)
    for pair in PAIRS:
        assert abs(sum(pair.mix) - 1) < 1e-9 and all(OUTCOMES[i] in pair.texts or OUTCOMES[i] in ("cut+fall", "fire+fall")
                                                     for i, v in enumerate(pair.mix) if v)


def test_mix_matches_the_real_sample(tmp_path, neiss_10000, neiss_codes):
    """The typed-in shares are those of the real sample (products with at least 50 reports, ± 0.03)."""
    db = tmp_path / "real.duckdb"
    ingest_files(db, [neiss_10000], "neiss-decoded", codes=neiss_codes)
    rows = query(db, "select p.product_code, list(distinct t.accident_type) filter (where t.accident_type is not null) "
                     "from (select distinct source, report_id, product_code from report_products) p "
                     "left join (select * from report_types where accident_type in ('cut', 'fire', 'fall')) t "   # the mix's types
                     "using (source, report_id) group by p.source, p.report_id, p.product_code")
    by_code: dict = {}
    for code, types in rows:
        by_code.setdefault(code, []).append("+".join(sorted(types or ())) or "none")
    for code, (per_10k, mix) in SAMPLE_MIX.items():
        seen = by_code.get(code, [])
        if len(seen) < 50:
            continue
        assert abs(len(seen) - per_10k) <= 1, code
        for outcome, share in zip(OUTCOMES, mix):
            assert abs(seen.count(outcome) / len(seen) - share) <= 0.03, (code, outcome)


@pytest.mark.parametrize("style, profile", [("yearly", "neiss"), ("decoded", "neiss-decoded")])
def test_the_profile_rules_give_back_the_outcome_drawn(tmp_path, monkeypatch, style, profile):
    """Diagnosis, fire involvement and narrative agree: every report gets exactly the types drawn for it."""
    import demo_data.neiss as synthetic

    drawn, event = [], synthetic._event
    monkeypatch.setattr(synthetic, "_event", lambda s, outcome, *a: drawn.append(outcome) or event(s, outcome, *a))
    path = write_neiss_export(tmp_path / "x.csv", n_reports=1500, seed=2, style=style, malformed=False)
    db = tmp_path / "w.duckdb"
    ingest_files(db, [path], profile)
    got = query(db, "select coalesce(string_agg(distinct t.accident_type, '+' order by t.accident_type), 'none') "
                    "from reports r left join (select * from report_types where accident_type in ('cut', 'fire', 'fall')) t "
                    "using (source, report_id) group by r.line_no order by r.line_no")   # the generator draws these three
    assert len(got) == len(drawn) == 1500
    assert [g for (g,) in got] == ["+".join(sorted(o.split("+"))) for o in drawn]
