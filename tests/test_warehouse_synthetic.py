"""The synthetic NEISS export: deterministic, real codes, context pairs, malformed rows quarantined."""
from __future__ import annotations

import csv

import pytest

from tests.warehouse_helpers import identity_holds, query
from warehouse.ingest import ingest_files
from warehouse.synthetic import DIAGNOSES, PRODUCTS, write_neiss_export


def test_same_arguments_same_bytes(tmp_path):
    a = write_neiss_export(tmp_path / "a.csv", n_reports=400, seed=3)
    b = write_neiss_export(tmp_path / "b.csv", n_reports=400, seed=3)
    c = write_neiss_export(tmp_path / "c.csv", n_reports=400, seed=4)
    assert a.read_bytes() == b.read_bytes() != c.read_bytes()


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
    path = write_neiss_export(tmp_path / "d.csv", n_reports=600, seed=1, style="decoded", malformed=False)
    with open(path, encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    knives = [r for r in rows if r["Product_1"].startswith("KNIVES")]
    assert knives and all(r["Diagnosis"] in ("LACERATION", "PUNCTURE", "AMPUTATION") for r in knives)
    stairs = [r for r in rows if r["Product_1"] == "STAIRS OR STEPS"]
    assert stairs and all(any(w in r["Narrative"] for w in ("FELL", "SLIPPED")) for r in stairs)
