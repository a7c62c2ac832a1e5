"""Issue 27 item 11: a file changed and changed back during ingest was loaded from the changed bytes,
under the sha256 of the unchanged file, so nothing could ever tell. Now each file is copied while it is
hashed and the copy is read: what is loaded is what was hashed. The windows are made deterministic with
hooks (monkeypatch), never with timing."""
from __future__ import annotations

import pytest

import warehouse.files as files
import warehouse.ingest as ingest
from tests.warehouse_helpers import neiss_row, query, write_rows
from warehouse.errors import UserError
from warehouse.ingest import ingest_files

ROWS = [neiss_row(str(i), narrative=f"PT FELL OFF LADDER {i:05d}") for i in range(1, 2001)]


def flip(path, old: bytes, new: bytes) -> None:
    data = path.read_bytes()
    assert data.count(old) == 1 and len(old) == len(new)
    path.write_bytes(data.replace(old, new))


def narratives(db):
    return sorted(r[0] for r in query(db, "select narrative from reports"))


@pytest.fixture
def export(tmp_path):
    return write_rows(tmp_path / "neiss.csv", ROWS)


def test_bytes_flipped_while_the_file_is_read_and_restored_before_the_commit_are_not_loaded(tmp_path, export, monkeypatch):
    """The attack's window: flipped after hashing, during the read, restored before the re-hash at commit."""
    original = export.read_bytes()
    real_prepare, real_checked = ingest._prepare, ingest._checked_raw

    def flip_then_read(path, prof, workdir):          # the read of the file starts right after this
        flip(export, b"LADDER 01000", b"POISON 01000")
        return real_prepare(path, prof, workdir)

    def restore_then_go_on(con, prepared):            # the last read is over; the commit's re-hash follows
        export.write_bytes(original)
        return real_checked(con, prepared)

    monkeypatch.setattr(ingest, "_prepare", flip_then_read)
    monkeypatch.setattr(ingest, "_checked_raw", restore_then_go_on)
    db = tmp_path / "home" / "warehouse.duckdb"
    [batch] = ingest_files(db, [export], "neiss")
    assert batch["rows_loaded"] == 2000 and export.read_bytes() == original
    loaded = narratives(db)
    assert "PT FELL OFF LADDER 01000" in loaded and not any("POISON" in n for n in loaded)
    import hashlib
    assert batch["sha256"] == hashlib.sha256(original).hexdigest()


def test_bytes_flipped_and_restored_while_the_file_is_hashed_are_refused(tmp_path, export, monkeypatch):
    """Flipped during the hashing read itself: the copy and its hash hold the flipped bytes, the file at
    commit does not, so the ingest is refused and nothing is loaded."""
    original = export.read_bytes()
    monkeypatch.setattr(files, "CHUNK", 4096)
    real_check, chunks = files._check, [0]

    def between_chunks(stop):
        chunks[0] += 1
        if chunks[0] == 2:
            flip(export, b"LADDER 01000", b"POISON 01000")
        elif chunks[0] == 40:
            export.write_bytes(original)
        real_check(stop)

    monkeypatch.setattr(files, "_check", between_chunks)
    db = tmp_path / "home" / "warehouse.duckdb"
    with pytest.raises(UserError, match=f"File {export} changed while it was being ingested.*nothing was loaded"):
        ingest_files(db, [export], "neiss")
    monkeypatch.setattr(files, "_check", real_check)
    assert chunks[0] > 40 and export.read_bytes() == original
    assert not db.exists() or query(db, "select count(*) from reports") == [(0,)]
    [batch] = ingest_files(db, [export], "neiss")
    assert batch["rows_loaded"] == 2000 and not any("POISON" in n for n in narratives(db))


def test_the_staged_copy_is_gone_after_the_ingest_and_errors_name_the_users_file(tmp_path, export):
    db = tmp_path / "home" / "warehouse.duckdb"
    ingest_files(db, [export], "neiss")
    bad = tmp_path / "bad.csv"
    bad.write_bytes(export.read_bytes().replace(b"LADDER 01000", b"LADDER \xff\xfe000"))
    with pytest.raises(UserError) as err:
        ingest_files(db, [bad], "neiss")
    assert str(bad) in str(err.value) and "staged-" not in str(err.value)
    assert not list(db.parent.glob(".warehouse.duckdb.scratch-*"))


def test_an_append_during_the_read_is_changed_while_ingested_not_a_parser_error(tmp_path, export, monkeypatch):
    """The attack: an append 4 s into an ingest gave "cannot be read as delimited text (…state machine reached
    an invalid state.)"; the staged copy is read instead, and the change is named as what it is."""
    real_prepare = ingest._prepare

    def append_then_read(path, prof, workdir):
        with open(export, "a", encoding="utf-8") as fh:
            fh.write('190009999,01/15/2019,57,0,1842,0,0,"PT FELL OFF A HALF WRITTEN')   # a half-written record
        return real_prepare(path, prof, workdir)

    monkeypatch.setattr(ingest, "_prepare", append_then_read)
    db = tmp_path / "home" / "warehouse.duckdb"
    with pytest.raises(UserError) as err:
        ingest_files(db, [export], "neiss")
    assert "changed while it was being ingested" in str(err.value) and "state machine" not in str(err.value)
