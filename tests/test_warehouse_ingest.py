"""Ingest of small yearly-style NEISS files: accounting, rules, products, quarantine, bad files."""
from __future__ import annotations

import pytest

from tests.warehouse_helpers import identity_holds, neiss_row, query, snapshot, write_rows
from warehouse.errors import UserError
from warehouse.ingest import ingest_files


@pytest.fixture
def db(tmp_path):
    return tmp_path / "home" / "warehouse.duckdb"


def test_counts_types_products_and_quarantine(tmp_path, db):
    rows = [
        neiss_row("1", diagnosis="59", products=("464", "1864", "0"), narrative="CUT FINGER WITH KNIFE ON COUNTER"),
        neiss_row("2", diagnosis="51", fire="1", products=("666", "279", "0"), narrative="TOWEL CAUGHT FIRE ON STOVE"),
        neiss_row("3", diagnosis="53", products=("4056", "0", "0"), narrative="TV FELL ON PT DX CONTUSION"),
        neiss_row("4", diagnosis="57", products=("676", "1842", "0"), narrative="PT TRIPPED ON RUG ON STAIRS"),
        neiss_row("", narrative="NO CASE NUMBER"),                       # rejected: missing id
        neiss_row("6", date="13/45/2019"),                               # rejected: unparseable date
        neiss_row("7", products=("KNIFE", "0", "0")),                    # rejected: code not a number
        ",".join(neiss_row("8")[:-1]),                                   # rejected: a field too few
        neiss_row("1", narrative="SAME CASE AGAIN"),                     # duplicate within the file
    ]
    path = write_rows(tmp_path / "neiss2019.csv", rows)
    [batch] = ingest_files(db, [path], "neiss")
    assert batch["rows_read"] == 9 and identity_holds(batch)
    assert (batch["rows_loaded"], batch["rows_rejected"], batch["rows_duplicate"]) == (4, 4, 1)
    assert batch["skipped"] is False and batch["source"] == "neiss" and batch["profile"] == "neiss"
    types = dict(((r, t), rule) for r, t, rule in query(db, "select report_id, accident_type, rule from report_types"))
    assert set(types) == {("1", "cut"), ("2", "fire"), ("4", "fall"),   # the TV that fell on the patient is no fall:
                          ("3", "tipover")}                            # it is a tipover (issue 26)
    assert types[("2", "fire")] == "diagnosis in (46,47,48,49,51)"      # the first rule for a type is recorded
    products = query(db, "select report_id, position, product_code from report_products order by all")
    assert products == [("1", 1, 464), ("1", 2, 1864), ("2", 1, 666), ("2", 2, 279), ("3", 1, 4056),
                        ("4", 1, 676), ("4", 2, 1842)]
    quarantine = query(db, "select line_no, reason, raw, file from quarantine order by line_no")
    assert [q[0] for q in quarantine] == [6, 7, 8, 9]
    assert quarantine[0][1] == "missing report id" and quarantine[0][2].startswith(",01/15/2019,")
    assert "unparseable date '13/45/2019'" in quarantine[1][1]
    assert quarantine[2][1] == "product code 'KNIFE' is not a number"
    assert quarantine[3][1].startswith("wrong number of fields") and quarantine[3][2].startswith("8,")
    assert all(q[3] == str(path) for q in quarantine)
    lines = dict(query(db, "select report_id, line_no from reports"))
    assert lines == {"1": 2, "2": 3, "3": 4, "4": 5}
    assert query(db, "select report_date from reports where report_id = '1'")[0][0].isoformat() == "2019-01-15"


def test_reingest_same_file_loads_nothing(tmp_path, db):
    path = write_rows(tmp_path / "a.csv", [neiss_row("1"), neiss_row("2")])
    first = ingest_files(db, [path], "neiss")[0]
    again = ingest_files(db, [path], "neiss")[0]
    assert again["skipped"] is True and again["rows_loaded"] == 0 and identity_holds(again)
    assert "already loaded as batch" in again["message"] and again["sha256"] == first["sha256"]
    assert query(db, "select count(*) from batches")[0][0] == 1
    assert query(db, "select count(*) from reports")[0][0] == 2


def test_duplicates_across_batches_are_per_source(tmp_path, db):
    ingest_files(db, [write_rows(tmp_path / "a.csv", [neiss_row("1"), neiss_row("2")])], "neiss")
    [batch] = ingest_files(db, [write_rows(tmp_path / "b.csv", [neiss_row("2"), neiss_row("3"), neiss_row("3")])], "neiss")
    assert (batch["rows_read"], batch["rows_loaded"], batch["rows_duplicate"]) == (3, 1, 2)
    assert sorted(r for (r,) in query(db, "select report_id from reports")) == ["1", "2", "3"]


@pytest.mark.parametrize("narrative, fall", [
    ("PT FELL DOWN STAIRS", True),
    ("87YOF GLF AT HOME", True),
    ("SHE SLIPPED AND FELL ON HER BACK IN THE TUB", True),
    ("PT TRIPPED OVER THE CORD", True),
    ("4YOM FELL ONTO HIS RIGHT HAND", True),
    ("TV FELL ON PT", False),
    ("A BOX FELL ON HIS HEAD", False),
    ("DRESSER FELL ONTO PATIENT'S FOOT", False),
    ("THE KNIFE SLIPPED AND CUT HIS FINGER", False),
    ("LACERATION TO FINGER WHILE COOKING", False),
])
def test_fall_rule_excludes_objects_falling_on_the_patient(tmp_path, db, narrative, fall):
    ingest_files(db, [write_rows(tmp_path / "f.csv", [neiss_row("1", narrative=narrative)])], "neiss")
    assert bool(query(db, "select count(*) from report_types where accident_type = 'fall'")[0][0]) is fall


@pytest.mark.parametrize("diagnosis, fire, expected", [
    ("50", "0", {"cut"}), ("63", "0", {"cut"}), ("46", "0", {"fire", "shock"}), ("49", "0", {"fire"}),  # 46: electrical burn
    ("57", "2", {"fire"}), ("57", "3", {"fire"}), ("59", "1", {"cut", "fire"}), ("72", "0", set()),
])
def test_diagnosis_and_fire_rules(tmp_path, db, diagnosis, fire, expected):
    row = neiss_row("1", diagnosis=diagnosis, fire=fire, narrative="PT WAS INJURED")
    ingest_files(db, [write_rows(tmp_path / "d.csv", [row])], "neiss")
    assert {t for (t,) in query(db, "select accident_type from report_types")} == expected


def test_tsv_without_quoting_and_crlf(tmp_path, db):
    rows = [neiss_row("1", narrative='PT SAID "OUCH AFTER A FALL'), neiss_row("2", narrative="5'6\" MALE TRIPPED")]
    path = tmp_path / "neiss2020.tsv"
    path.write_text("\t".join(neiss_row.__globals__["HEADER"]) + "\r\n"
                    + "".join("\t".join(r) + "\r\n" for r in rows), encoding="utf-8")
    [batch] = ingest_files(db, [path], "neiss")
    assert (batch["rows_read"], batch["rows_loaded"]) == (2, 2)
    assert query(db, "select narrative from reports order by report_id")[0][0] == 'PT SAID "OUCH AFTER A FALL'
    assert dict(query(db, "select report_id, line_no from reports")) == {"1": 2, "2": 3}


def test_multiline_field_and_blank_lines_keep_physical_line_numbers(tmp_path, db):
    rows = [neiss_row("1", narrative="FIRST LINE\nSECOND LINE"), "", neiss_row("2", date="bad"), neiss_row("3")]
    [batch] = ingest_files(db, [write_rows(tmp_path / "m.csv", rows)], "neiss")
    assert (batch["rows_read"], batch["rows_loaded"], batch["rows_rejected"]) == (3, 2, 1)
    assert batch["line_numbers_exact"] is True
    assert dict(query(db, "select report_id, line_no from reports")) == {"1": 2, "3": 6}
    assert query(db, "select line_no from quarantine")[0][0] == 5


def test_custom_profile_with_a_fourth_type(tmp_path, db):
    text = (tmp_path / "neiss.toml")
    from warehouse.profiles import PROFILE_DIR

    base = (PROFILE_DIR / "neiss.toml").read_text(encoding="utf-8")
    assert '"poisoning"' in base.split("[columns]")[0]     # the profile's types include it (issue 26)
    text.write_text(base.replace('name = "neiss"', 'name = "neiss-poison"') + '''
[[rules]]
type = "poisoning"
columns = ["diagnosis"]
in = ["68"]
''', encoding="utf-8")
    rows = [neiss_row("1", diagnosis="68", narrative="INGESTED CLEANER"), neiss_row("2", diagnosis="59", narrative="CUT WITH KNIFE")]
    [batch] = ingest_files(db, [write_rows(tmp_path / "p.csv", rows)], text)
    assert batch["profile"] == str(text)
    assert sorted(query(db, "select report_id, accident_type from report_types")) == [("1", "poisoning"), ("2", "cut")]


def test_rules_over_two_columns(tmp_path, db):
    """An "in" rule fires when either column's value is listed (an empty one never matches); a
    pattern rule reads the non-empty columns joined by a newline."""
    from warehouse.profiles import PROFILE_DIR

    base = (PROFILE_DIR / "neiss.toml").read_text(encoding="utf-8")
    base = base.replace('types = ["cut", "fire", "fall", "tipover", "poisoning", "choking", "drowning", "shock"]', 'types = ["cut", "fire", "fall", "tipover", "poisoning", "choking", "drowning", "shock", "burn"]')
    text = tmp_path / "two.toml"
    text.write_text(base.replace('name = "neiss"', 'name = "neiss-two"') + '''
[[rules]]
type = "poisoning"
columns = ["diagnosis", "Other_Diagnosis"]
in = ["68", "POISON"]

[[rules]]
type = "burn"
columns = ["narrative", "Other_Diagnosis"]
pattern = "(?s)STOVE.*HOT|^HOT$"
''', encoding="utf-8")
    rows = [neiss_row("1", diagnosis="68", narrative="X"),
            neiss_row("2", diagnosis="57", narrative="X", Other_Diagnosis=" poison "),
            neiss_row("3", diagnosis="57", narrative="X", Other_Diagnosis=""),
            neiss_row("4", diagnosis="57", narrative="TOUCHED STOVE", Other_Diagnosis="HOT"),
            neiss_row("5", diagnosis="57", narrative="", Other_Diagnosis="HOT"),
            neiss_row("6", diagnosis="57", narrative="STOVE HOT")]
    ingest_files(db, [write_rows(tmp_path / "two.csv", rows)], text)
    got = sorted(query(db, "select report_id, accident_type from report_types where accident_type in ('poisoning', 'burn')"))
    assert got == [("1", "poisoning"), ("2", "poisoning"), ("4", "burn"), ("5", "burn"), ("6", "burn")]


def _bad(tmp_path, db, path, profile="neiss", match=None):
    ingest_files(db, [write_rows(tmp_path / "ok.csv", [neiss_row("1")])], "neiss")
    before = snapshot(db)
    with pytest.raises(UserError, match=match) as err:
        ingest_files(db, [path], profile)
    assert str(path) in str(err.value) or profile in str(err.value)
    assert snapshot(db) == before
    return str(err.value)


def test_empty_file_is_refused(tmp_path, db):
    path = tmp_path / "empty.csv"
    path.write_bytes(b"")
    assert "is empty" in _bad(tmp_path, db, path)


def test_header_only_is_refused(tmp_path, db):
    assert "no data rows" in _bad(tmp_path, db, write_rows(tmp_path / "h.csv", []))


def test_missing_required_column_is_refused(tmp_path, db):
    header = [h for h in neiss_row.__globals__["HEADER"] if h != "Treatment_Date"]
    path = write_rows(tmp_path / "nodate.csv", [["1"] * len(header)], header=header)
    message = _bad(tmp_path, db, path)
    assert "Treatment_Date" in message and "lacks the column" in message


def test_undecodable_file_is_refused(tmp_path, db):
    path = tmp_path / "latin.csv"
    path.write_bytes(write_rows(tmp_path / "x.csv", [neiss_row("9", narrative="CAFE")]).read_bytes().replace(b"CAFE", b"CAF\xe9"))
    message = _bad(tmp_path, db, path)
    assert "not valid utf-8" in message and "line 2" in message


def test_unknown_profile_is_refused(tmp_path, db):
    with pytest.raises(UserError, match="Unknown profile 'nosuch'"):
        ingest_files(db, [write_rows(tmp_path / "a.csv", [neiss_row("1")])], "nosuch")
    assert not db.exists()


def test_refused_first_ingest_leaves_no_warehouse(tmp_path, db):
    empty = tmp_path / "header_only.csv"
    write_rows(empty, [])
    with pytest.raises(UserError, match="no data rows"):
        ingest_files(db, [empty], "neiss")
    assert not db.exists()


def test_missing_file_is_refused(tmp_path, db):
    with pytest.raises(UserError, match="does not exist"):
        ingest_files(db, [tmp_path / "nope.csv"], "neiss")


def test_row_group_size_is_the_attachments_and_older_warehouses_take_new_batches(tmp_path, db, monkeypatch):
    """A warehouse written with DuckDB's default row groups (as older code wrote them) takes a new
    batch in row groups of ``ROW_GROUP_SIZE`` rows; every row stays readable, by plain DuckDB too."""
    from warehouse import db as warehouse_db

    first = write_rows(tmp_path / "a.csv", [neiss_row(str(i)) for i in range(3000)])
    second = write_rows(tmp_path / "b.csv", [neiss_row(str(i)) for i in range(3000, 8000)])
    monkeypatch.setattr(warehouse_db, "ROW_GROUP_SIZE", 122_880)         # DuckDB's default
    ingest_files(db, [first], "neiss")
    monkeypatch.setattr(warehouse_db, "ROW_GROUP_SIZE", 2_048)
    ingest_files(db, [second], "neiss")
    assert query(db, "select count(*), count(distinct report_id) from reports") == [(8000, 8000)]
    groups = query(db, "select row_group_id, max(count) from pragma_storage_info('reports') "
                       "where column_name = 'report_id' and segment_type = 'VARCHAR' group by all order by 1")
    assert groups[0][1] == 3000 and len(groups) > 2 and all(rows <= 2048 for _, rows in groups[1:])


def test_a_writer_spills_beside_the_warehouse_not_into_the_working_directory(tmp_path):
    from warehouse.db import connect

    path = tmp_path / "w.duckdb"
    con = connect(path)
    try:
        assert con.sql("select current_setting('temp_directory')").fetchall() == [(str(path) + ".tmp",)]
    finally:
        con.close()
