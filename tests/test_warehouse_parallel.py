"""The ingest's parallel parts (issue 16): DuckDB reads a large file on several threads into a
scratch catalog with small row groups while the record scan runs beside it, and the file is
hashed again beside the inserts. None of it may move a record to another line or lose one."""
from __future__ import annotations

import csv
import signal
import subprocess
import sys
import textwrap
import time

import duckdb
import pytest

from warehouse import db as warehouse_db
from warehouse.errors import UserError
from warehouse.ingest import ingest_files
from warehouse_helpers import HEADER, neiss_row, query, write_rows

FILLER = "PT WAS COOKING AT HOME AND CUT FINGER ON A KITCHEN KNIFE WHILE SLICING ONIONS, " * 3


def _large_file(path, reports: int):
    """A NEISS file of about 30 MB (DuckDB's reader splits it among its threads) with malformed
    rows, blank lines, quoted line breaks and repeated ids at known places; returns the expected
    physical line of every loaded report id and of every rejected record."""
    loaded, rejected = {}, []
    line = 1                                            # the header
    with open(path, "w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(HEADER)
        for i in range(reports):
            case = str(300_000_000 + i)
            narrative = f"{i} {FILLER}"
            if i % 1733 == 5:
                narrative = f"{i} PT FELL\nOFF A LADDER {FILLER}"    # a quoted line break: two lines
            if i % 1499 == 7:
                fh.write("\n")                          # a blank line before the record
                line += 1
            row = neiss_row(case, narrative=narrative)
            if i % 2011 == 11 and i > 11:
                row[0] = str(300_000_000 + i - 1)       # the previous record's id: a duplicate
            line += 1
            if i % 997 == 3:
                fh.write(",".join(row[:-4]) + "\n")     # too few fields: rejected by the reader
                rejected.append(line)
            elif i % 1301 == 9:
                row[1] = "2019/31/31"                   # an unparseable date: rejected by the checks
                writer.writerow(row)
                rejected.append(line)
            else:
                writer.writerow(row)
                loaded.setdefault(row[0], line)
            line += narrative.count("\n")
    return loaded, rejected


def test_a_file_read_on_several_threads_keeps_every_record_on_its_line(tmp_path):
    path = tmp_path / "large.csv"
    loaded, rejected = _large_file(path, 95_000)
    assert path.stat().st_size > 28e6                  # large enough for DuckDB to split the read
    db = tmp_path / "warehouse.duckdb"
    [batch] = ingest_files(db, [path], "neiss")
    assert batch["rows_read"] == batch["rows_loaded"] + batch["rows_rejected"] + batch["rows_duplicate"] == 95_000
    assert batch["rows_loaded"] == len(loaded) and batch["rows_rejected"] == len(rejected)
    assert batch["line_numbers_exact"]
    assert dict(query(db, "select report_id, line_no from reports")) == loaded
    assert sorted(r[0] for r in query(db, "select line_no from quarantine")) == rejected


def test_a_record_longer_than_duckdbs_default_line_limit_loads_whole(tmp_path):
    long_text = "PT FELL " + "X" * (3 << 20)            # 3 MiB: over the reader's default 2 MiB line limit
    path = tmp_path / "long.csv"
    with open(path, "w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(HEADER)
        writer.writerow(neiss_row("1", narrative=long_text))
        writer.writerow(neiss_row("2"))
    db = tmp_path / "warehouse.duckdb"
    [batch] = ingest_files(db, [path], "neiss")
    assert batch["rows_loaded"] == 2 and batch["rows_rejected"] == 0
    assert query(db, "select report_id, length(narrative), line_no from reports order by report_id") == [
        ("1", len(long_text), 2), ("2", len("PT FELL DOWN STAIRS DX FX"), 3)]


def test_bad_utf8_found_by_the_scan_beside_the_read_is_the_error_given(tmp_path):
    path = tmp_path / "bad.csv"
    loaded, _ = _large_file(path, 40_000)
    with open(path, "ab") as fh:
        fh.write(b"\xff\xfe not utf-8\n")
    db = tmp_path / "warehouse.duckdb"
    with pytest.raises(UserError, match="not valid utf-8"):
        ingest_files(db, [path], "neiss")
    assert not db.exists()


def test_the_scratch_catalog_has_small_row_groups_and_leaves_no_trace(tmp_path):
    con = warehouse_db.connect(tmp_path / "warehouse.duckdb")
    try:
        search_path = con.execute("select current_setting('search_path')").fetchone()[0]
        with warehouse_db.scratch(con) as folder:
            assert folder.parent == tmp_path and folder.name.startswith(".warehouse.duckdb.scratch-")
            con.execute("create table scratch.staged as select range as i from range(100000)")
            assert con.execute("select count(*) from staged").fetchone()[0] == 100_000   # found unqualified
            groups = con.execute("select count(distinct row_group_id) from pragma_storage_info('scratch.staged')")
            assert groups.fetchone()[0] == -(-100_000 // warehouse_db.SCRATCH_ROW_GROUP_SIZE)
            assert con.execute("select count(*) from reports").fetchone()[0] == 0          # the warehouse's tables too
        with pytest.raises(RuntimeError):
            with warehouse_db.scratch(con):
                raise RuntimeError("a failure inside")
        assert con.execute("select current_setting('search_path')").fetchone()[0] == search_path
        assert not folder.exists() and not list(tmp_path.glob(".warehouse.duckdb.scratch-*"))
        assert "scratch" not in {r[0] for r in con.execute("select database_name from duckdb_databases()").fetchall()}
        with pytest.raises(duckdb.CatalogException):
            con.execute("select * from staged")
    finally:
        con.close()


SLOW_SCAN = textwrap.dedent("""
    import sys, time, click
    from flows import interrupts
    from flows.cli.common import command_options
    from warehouse import files, ingest

    real = ingest.scan_records

    def slow_scan(*args, stop=None, **kwargs):   # a scan of a very large file, chunk by chunk
        print("scanning", flush=True)
        for _ in range(300):
            if stop is not None and stop.is_set():
                raise files.Stopped()
            time.sleep(0.05)
        return real(*args, stop=stop, **kwargs)

    ingest.scan_records = slow_scan

    @click.command()
    @command_options()
    def load(home, as_json):
        ingest.ingest_files(home.warehouse, [sys.argv[2]], "neiss")
        print("finished", flush=True)

    interrupts.install()
    load(["--home", sys.argv[1]])
""")


@pytest.mark.parametrize("signum,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_while_the_scan_runs_beside_the_read_leaves_nothing_behind(tmp_path, signum, code):
    """The scan's thread stops at its next chunk, so the ingest unwinds within the grace time:
    no scratch folder beside the warehouse, and no warehouse where there was none."""
    home = tmp_path / "home"
    home.mkdir()
    path = write_rows(tmp_path / "small.csv", [neiss_row(str(i)) for i in range(1, 200)])
    proc = subprocess.Popen([sys.executable, "-c", SLOW_SCAN, str(home), str(path)], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout.readline().strip() == "scanning"
    time.sleep(0.5)                                     # the read is done, the scan goes on
    sent = time.monotonic()
    proc.send_signal(signum)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == code and time.monotonic() - sent < 2.0
    assert "finished" not in out and "Traceback" not in err
    assert {p.name for p in home.iterdir()} <= {".in-use.lock", "warehouse.duckdb.lock"}
