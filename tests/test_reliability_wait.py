"""Issue 27 item 8: ``priors build`` while an ingest runs refused at once ("in use by another process;
try again"), so a scheduled rebuild that met a user's ingest failed. Builds and ingests now wait for
the other process up to ``--wait SECONDS`` (default ``HOMERISK_LOCK_TIMEOUT``, 120 s), then refuse in
one sentence. The other process is a real one holding the DuckDB file for a fixed time."""
from __future__ import annotations

import subprocess
import sys
import textwrap
import time

import pytest
from click.testing import CliRunner

from flows.cli import cli
from priors.build import build_priors
from priors_fakes import make_warehouse, write_vocabulary
from tests.warehouse_helpers import neiss_row, write_rows
from warehouse.errors import UserError
from warehouse.ingest import ingest_files

HOLD = textwrap.dedent("""
    import sys, time, duckdb
    con = duckdb.connect(sys.argv[1], read_only=sys.argv[2] == "read")
    print("holding", flush=True)
    time.sleep(float(sys.argv[3]))
    con.close()
""")


def hold(db, mode: str, seconds: float) -> subprocess.Popen:
    """Another process with the warehouse open (``write``: as an ingest has it; ``read``: as a build)."""
    proc = subprocess.Popen([sys.executable, "-c", HOLD, str(db), mode, str(seconds)], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "holding"
    return proc


@pytest.fixture
def warehouse(tmp_path):
    db = tmp_path / "home" / "warehouse.duckdb"
    db.parent.mkdir()
    make_warehouse(db, [{"id": "a", "products": [464], "types": ["cut"]}])
    return db, write_vocabulary(tmp_path / "v.csv", [("knife", "product_code", "464")])


def test_a_build_waits_for_an_ingest_that_holds_the_warehouse(warehouse, tmp_path):
    db, vocab = warehouse
    writer = hold(db, "write", 1.5)
    started = time.monotonic()
    out = build_priors(db, tmp_path / "priors", vocabulary=vocab, wait=30)
    assert out["published"] and time.monotonic() - started >= 1.0
    writer.wait(10)


def test_a_build_refuses_once_its_wait_is_over(warehouse, tmp_path):
    db, vocab = warehouse
    writer = hold(db, "write", 5)
    started = time.monotonic()
    with pytest.raises(UserError, match=r"is in use by another process; gave up after waiting 0\.5 s \(--wait SECONDS"):
        build_priors(db, tmp_path / "priors", vocabulary=vocab, wait=0.5)
    assert 0.5 <= time.monotonic() - started < 3
    writer.kill()
    writer.wait(10)


def test_an_ingest_waits_for_a_build_that_reads_the_warehouse(warehouse, tmp_path):
    db, _ = warehouse
    reader = hold(db, "read", 1.5)
    path = write_rows(tmp_path / "n.csv", [neiss_row(str(i)) for i in range(1, 20)])
    [batch] = ingest_files(db, [path], "neiss", lock_timeout=30)
    assert batch["rows_loaded"] == 19
    reader.wait(10)
    reader = hold(db, "read", 5)
    with pytest.raises(UserError, match=r"gave up after waiting 0\.3 s"):
        ingest_files(db, [write_rows(tmp_path / "m.csv", [neiss_row("99")])], "neiss", lock_timeout=0.3)
    reader.kill()
    reader.wait(10)


@pytest.mark.parametrize("args, key, value", [(["priors", "build", "--wait", "7.5"], "wait", 7.5),
                                              (["ingest", "x.csv", "--profile", "neiss", "--wait", "3"], "lock_timeout", 3.0)])
def test_wait_is_an_option_of_build_and_ingest(tmp_path, monkeypatch, args, key, value):
    from flows import commands

    seen = {}

    def record(home, *a, **kw):
        seen.update(kw)
        raise UserError("stopped here by the test.")
    monkeypatch.setattr(commands, "build_priors", record)
    monkeypatch.setattr(commands, "ingest", record)
    (tmp_path / "x.csv").write_text("a\n1\n")
    res = CliRunner().invoke(cli, [*args, "--home", str(tmp_path / "home")], catch_exceptions=False)
    assert "stopped here by the test" in res.stderr and seen[key] == value
    refused = CliRunner().invoke(cli, [*args[:-1], "-1", "--home", str(tmp_path / "home")])
    assert refused.exit_code == 2 and "-1" in refused.output
