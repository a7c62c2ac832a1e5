"""Report fields (DESIGN §1b): age, sex, location, disposition, weight, stratum, PSU — read by the
profiles, invalid values null and counted per batch, old warehouses upgraded in place, old
batches backfilled from their files in one transaction."""
from __future__ import annotations

import json

import duckdb
import pytest
from click.testing import CliRunner

from tests.warehouse_helpers import neiss_row, query, write_rows
from warehouse.backfill import backfill_fields
from warehouse.db import connect
from warehouse.errors import UserError
from warehouse.ingest import ingest_files

NEW_REPORT_COLUMNS = ("age_years", "sex", "location", "disposition", "weight", "stratum", "psu")


def _rows():
    return [
        neiss_row(case="1", Age="30", Sex="2", Location="1", Disposition="4", Weight="15.5", Stratum="V", PSU="7"),
        neiss_row(case="2", Age="203", Sex="1", Location="9", Weight="80.25", Stratum="S", PSU="12"),  # 3 months
        neiss_row(case="3", Age="999", Sex="7", Location="42", Disposition="9", Weight="-3", Stratum="Q", PSU="x"),
        neiss_row(case="4", Age="0", Sex="0", Location="0", Weight="", Stratum="", PSU=""),       # unknowns
        neiss_row(case="5", Age="85", Sex="3", Location="6", Weight="4.75", Stratum="L", PSU="3.0"),
    ]


def _fields(db):
    return {r[0]: r[1:] for r in query(db, "select report_id, " + ", ".join(NEW_REPORT_COLUMNS)
                                           + " from reports order by report_id")}


def test_fields_are_read_and_bad_values_become_null_and_are_counted(tmp_path):
    path = write_rows(tmp_path / "neiss2019.csv", _rows())
    batch = ingest_files(tmp_path / "w.duckdb", [path], "neiss")[0]
    assert batch["rows_loaded"] == 5 and batch["rows_rejected"] == 0      # bad fields never reject a report
    f = _fields(tmp_path / "w.duckdb")
    assert f["1"] == (30.0, "female", "home", "admitted", 15.5, "V", "7")
    assert f["2"] == (pytest.approx(3 / 12), "male", "sports", "released", 80.25, "S", "12")
    assert f["3"] == (None, None, None, None, None, None, None)
    assert f["4"] == (None, None, None, "released", None, None, None)
    assert f["5"] == (85.0, "other", "mobile home", "released", 4.75, "L", "3")
    fields = batch["fields"]
    assert fields["age_years"] == {"present": 3, "missing": 1, "invalid": 1, "example": "999"}
    assert fields["weight"] == {"present": 3, "missing": 1, "invalid": 1, "example": "-3"}
    assert fields["location"]["invalid"] == 1 and fields["location"]["example"] == "42"
    assert fields["disposition"] == {"present": 4, "missing": 1, "invalid": 0, "example": None}
    assert fields["psu"]["invalid"] == 1 and fields["stratum"]["invalid"] == 1
    assert batch["invalid_values"] == 6       # age, sex, location, weight, stratum, psu of report 3 (disposition 9 = unknown)
    stored = query(tmp_path / "w.duckdb", "select field, present, missing, invalid from batch_fields order by field")
    assert ("age_years", 3, 1, 1) in stored and len(stored) == 7
    assert len(query(tmp_path / "w.duckdb", "select profile_sha256 from batches")[0][0]) == 64


def test_a_file_without_the_field_columns_still_loads(tmp_path):
    header = ["CPSC_Case_Number", "Treatment_Date", "Diagnosis", "Fire_Involvement", "Narrative",
              "Product_1", "Product_2", "Product_3"]
    path = write_rows(tmp_path / "old.csv", [["9", "01/15/2019", "59", "0", "CUT FINGER", "464", "0", "0"]], header=header)
    batch = ingest_files(tmp_path / "w.duckdb", [path], "neiss")[0]
    assert batch["rows_loaded"] == 1 and batch["fields"] == {} and batch["invalid_values"] == 0
    assert _fields(tmp_path / "w.duckdb")["9"] == (None,) * 7


def _make_old(db):
    """Turn a warehouse into one of the schema before the report fields (exactly its columns)."""
    con = duckdb.connect(str(db))
    for column in NEW_REPORT_COLUMNS:
        con.execute(f"alter table reports drop column {column}")
    con.execute("alter table batches drop column profile_sha256")
    con.execute("alter table batches drop column synthetic")
    con.execute("alter table batches drop column rule_columns")      # kept rule values came later still
    con.execute("drop table report_rule_values")
    con.execute("drop table batch_fields")
    con.close()


def _everything(db):
    con = duckdb.connect(str(db), read_only=True)
    try:
        return {t: sorted(map(repr, con.execute(f"select * exclude (loaded_at) from {t}" if t == "batches"
                                                else f"select * from {t}").fetchall()))
                for t in ("batches", "reports", "report_products", "report_types", "quarantine")}
    finally:
        con.close()


def test_old_warehouse_is_upgraded_in_place_and_backfilled(tmp_path):
    path = write_rows(tmp_path / "neiss2019.csv", _rows())
    fresh, old = tmp_path / "fresh.duckdb", tmp_path / "old.duckdb"
    ingest_files(fresh, [path], "neiss")
    ingest_files(old, [path], "neiss")
    _make_old(old)
    before = query(old, "select source, report_id, batch_id, line_no, report_date, narrative from reports order by report_id")
    connect(old).close()                                     # any writer upgrades it: nothing is lost
    after = query(old, "select source, report_id, batch_id, line_no, report_date, narrative from reports order by report_id")
    assert after == before and all(v == (None,) * 7 for v in _fields(old).values())
    assert query(old, "select profile_sha256 from batches") == [(None,)]
    assert query(old, "select synthetic from batches") == [(None,)]        # unknown until backfilled
    out = backfill_fields(old, [path])                       # profile: the batch's own
    assert out[0]["batch_id"] == 1 and out[0]["reports"] == 5 and out[0]["fields"]["age_years"]["invalid"] == 1
    assert _everything(old) == _everything(fresh)            # same ids, counts and now the same fields
    assert query(old, "select * exclude (batch_id) from batch_fields order by field") == \
        query(fresh, "select * exclude (batch_id) from batch_fields order by field")


def test_backfill_refuses_an_unknown_file_and_writes_nothing(tmp_path):
    loaded = write_rows(tmp_path / "a.csv", _rows())
    other = write_rows(tmp_path / "b.csv", _rows()[:2])
    db = tmp_path / "w.duckdb"
    ingest_files(db, [loaded], "neiss")
    _make_old(db)
    connect(db).close()
    with pytest.raises(UserError, match="not a loaded batch"):
        backfill_fields(db, [loaded, other])                 # one transaction: the first is rolled back too
    assert all(v == (None,) * 7 for v in _fields(db).values())


def test_cli_backfill_and_ingest_json(tmp_path):
    from flows.cli import cli
    path = write_rows(tmp_path / "neiss2019.csv", _rows())
    db = tmp_path / "warehouse.duckdb"
    ingest_files(db, [path], "neiss")
    _make_old(db)
    result = CliRunner().invoke(cli, ["ingest", "--backfill", str(path), "--home", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    payload = json.loads(result.output)
    assert payload["batches"][0]["fields"]["weight"]["present"] == 3
    human = CliRunner().invoke(cli, ["ingest", "--backfill", str(path), "--home", str(tmp_path)])
    assert "age_years: 1 invalid value(s) stored as null (e.g. '999')" in human.output
