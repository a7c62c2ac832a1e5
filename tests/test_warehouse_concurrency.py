"""Two ingests at once do not corrupt the warehouse; a failed batch leaves it exactly as it was."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import duckdb
import pytest

import warehouse.ingest as ingest_module
from tests.warehouse_helpers import neiss_row, query, snapshot, write_rows
from warehouse.db import connect, write_lock
from warehouse.errors import UserError
from warehouse.ingest import ingest_files

ROOT = Path(__file__).resolve().parent.parent
CHILD = "import json,sys; from warehouse.ingest import ingest_files; print(json.dumps(ingest_files(sys.argv[1], [sys.argv[2]], 'neiss')))"


def test_two_processes_ingesting_at_once(tmp_path):
    db = tmp_path / "warehouse.duckdb"
    files = [write_rows(tmp_path / f"part{k}.csv", [neiss_row(f"{k}{i:05d}") for i in range(2000)]) for k in (1, 2)]
    procs = [subprocess.Popen([sys.executable, "-c", CHILD, str(db), str(f)], cwd=ROOT, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for f in files]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1][-500:] for o in outs]
    batches = [json.loads(o[0])[0] for o in outs]
    assert all(b["rows_loaded"] == 2000 for b in batches)
    assert query(db, "select count(*), count(distinct batch_id) from reports")[0] == (4000, 2)


def test_second_writer_waits_then_refuses(tmp_path):
    db = tmp_path / "warehouse.duckdb"
    path = write_rows(tmp_path / "a.csv", [neiss_row("1")])
    with write_lock(db):
        with pytest.raises(UserError, match="Another ingest is writing"):
            ingest_files(db, [path], "neiss", lock_timeout=0.2)
    assert ingest_files(db, [path], "neiss")[0]["rows_loaded"] == 1


def test_open_by_another_connection_is_a_user_error(tmp_path):
    db = tmp_path / "warehouse.duckdb"
    connect(db).close()
    holder = subprocess.Popen([sys.executable, "-c", "import duckdb,sys,time; c=duckdb.connect(sys.argv[1]); "
                               "print('ready', flush=True); time.sleep(30)", str(db)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "ready"
        with pytest.raises(UserError, match="in use by another process"):
            connect(db)
    finally:
        holder.kill()
        holder.wait()


def test_failure_inside_the_batch_rolls_everything_back(tmp_path, monkeypatch):
    db = tmp_path / "warehouse.duckdb"
    ingest_files(db, [write_rows(tmp_path / "a.csv", [neiss_row("1")])], "neiss")
    before = snapshot(db)
    real = ingest_module.read_sql

    def broken(name):
        return "select no_such_column from quarantine" if name == "ingest/insert_types.sql" else real(name)

    monkeypatch.setattr(ingest_module, "read_sql", broken)
    with pytest.raises(duckdb.Error):
        ingest_files(db, [write_rows(tmp_path / "b.csv", [neiss_row("2"), neiss_row("3", date="x")])], "neiss")
    assert snapshot(db) == before
    monkeypatch.setattr(ingest_module, "read_sql", real)
    [batch] = ingest_files(db, [tmp_path / "b.csv"], "neiss")          # nothing half-written blocks a retry
    assert (batch["rows_loaded"], batch["rows_rejected"]) == (2 - 1, 1)
