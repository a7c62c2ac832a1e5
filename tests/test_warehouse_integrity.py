"""Ingest integrity (issue 17): what is hashed is what was read; ambiguous headers and broken
encodings, line endings and date formats are one sentence, and nothing is loaded."""
from __future__ import annotations

import pytest

import warehouse.ingest as ingest
from demo_data.neiss import HEADER
from tests.warehouse_helpers import neiss_row, query, snapshot, write_rows
from warehouse.errors import UserError
from warehouse.ingest import ingest_files
from warehouse.profiles import PROFILE_DIR


@pytest.fixture
def db(tmp_path):
    return tmp_path / "home" / "warehouse.duckdb"


def rows(n: int, start: int = 1) -> list[list[str]]:
    return [neiss_row(str(i), narrative=f"PT FELL {i}") for i in range(start, start + n)]


def test_a_file_that_changes_while_it_is_ingested_is_refused_and_then_loads_whole(tmp_path, db, monkeypatch):
    path = write_rows(tmp_path / "growing.csv", rows(50))
    real = ingest._checked_raw

    def grow_then_read(con, prepared):      # another process appends while the ingest reads
        with open(path, "a", encoding="utf-8") as fh:
            for row in rows(30, start=51):
                fh.write(",".join(row) + "\n")
        real(con, prepared)

    monkeypatch.setattr(ingest, "_checked_raw", grow_then_read)
    with pytest.raises(UserError, match="changed while it was being ingested.*nothing was loaded"):
        ingest_files(db, [path], "neiss")
    assert snapshot(db).get("batches", []) == []
    monkeypatch.setattr(ingest, "_checked_raw", real)
    [batch] = ingest_files(db, [path], "neiss")                 # the complete file is not "already loaded"
    assert batch["skipped"] is False and batch["rows_loaded"] == 80
    assert query(db, "select sha256 from batches") == [(batch["sha256"],)]


def test_a_header_that_repeats_a_column_the_profile_reads_is_refused(tmp_path, db):
    header = ["Narrative" if h == "Age" else h for h in HEADER]
    path = write_rows(tmp_path / "dup.csv", rows(5), header=header)
    with pytest.raises(UserError, match="has the column 'Narrative' 2 times in its header"):
        ingest_files(db, [path], "neiss")
    assert not db.exists()
    other = ["Comment" if h == "Age" else h for h in HEADER] + ["Comment"]   # a column nobody reads may repeat
    path = tmp_path / "ok.csv"
    write_rows(path, [r + [""] for r in rows(5)], header=other)
    assert ingest_files(db, [path], "neiss")[0]["rows_loaded"] == 5


def test_cr_only_line_endings_are_one_sentence(tmp_path, db):
    path = write_rows(tmp_path / "mac.csv", rows(5), newline="\r")
    with pytest.raises(UserError, match="bare carriage return"):
        ingest_files(db, [path], "neiss")


def _profile(tmp_path, **replace) -> str:
    text = (PROFILE_DIR / "neiss.toml").read_text(encoding="utf-8")
    for key, value in replace.items():
        lines = [f"{key} = {value}" if line.split("=")[0].strip() == key else line for line in text.splitlines()]
        text = "\n".join(lines) + "\n"
    out = tmp_path / "p.toml"
    out.write_text(text, encoding="utf-8")
    return str(out)


def test_a_wrong_encoding_or_date_format_in_the_profile_is_one_sentence(tmp_path, db):
    path = write_rows(tmp_path / "n.csv", rows(5))
    with pytest.raises(UserError, match="cannot be read as utf-16"):
        ingest_files(db, [path], _profile(tmp_path, encoding='"utf-16"'))
    with pytest.raises(UserError, match="date format '%Q' is not a strptime format"):
        ingest_files(db, [path], _profile(tmp_path, date_formats='["%Q"]'))
    assert not db.exists()
