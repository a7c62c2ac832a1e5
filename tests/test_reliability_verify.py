"""Issue 27 item 10: a flipped byte in ``warehouse.duckdb`` went unnoticed and ``priors build`` published
from it. DuckDB checksums every 256 KiB block and checks it when the block is read; the flip that went
unnoticed sat in blocks no read touches (the key indexes of ``batches``, read only by a write).
``homerisk ingest --verify`` reads every table and loads those indexes: a flip in any used block of a
copy is reported in one sentence."""
from __future__ import annotations

import json
import shutil

import duckdb
import pytest
from click.testing import CliRunner

from flows.cli import cli
from priors_fakes import make_warehouse
from warehouse.errors import UserError
from warehouse.verify import verify_warehouse

HEADER, BLOCK = 3 * 4096, 256 * 1024            # DuckDB's file layout: three header pages, then 256 KiB blocks


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    db = tmp_path_factory.mktemp("verify") / "warehouse.duckdb"
    make_warehouse(db, [{"id": f"r{i}", "products": [464 if i % 2 else 279], "types": ["cut" if i % 3 else "fire"],
                         "narrative": "x" * 50} for i in range(20_000)])
    con = duckdb.connect(str(db), read_only=True)
    total, free = con.execute("select total_blocks, free_blocks from pragma_database_size()").fetchall()[0]
    con.close()
    assert free == 0 and total >= 5                  # every block is in use: each flip below hits something
    return db, total


def copy_of(pristine, tmp_path):
    db = tmp_path / "home" / "warehouse.duckdb"
    db.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(pristine, db)
    return db


def test_an_intact_warehouse_verifies_and_is_left_as_it_was(pristine, tmp_path):
    db = copy_of(pristine[0], tmp_path)
    out = verify_warehouse(db)
    assert out["ok"] and out["tables"]["reports"] == 20_000 and out["tables"]["batches"] == 1
    assert out["indexes"] and out["files"] == {"checked": 0, "changed": [], "missing": ["batch.csv"]}
    assert verify_warehouse(db)["tables"] == out["tables"]           # the index probe was rolled back


def test_a_flipped_byte_in_any_block_of_a_copy_is_one_sentence(pristine, tmp_path):
    source, total = pristine
    found = {}
    for block in range(total):
        db = copy_of(source, tmp_path / f"b{block}")
        data = bytearray(db.read_bytes())
        data[HEADER + block * BLOCK + 1000] ^= 0xFF
        db.write_bytes(bytes(data))
        with pytest.raises(UserError) as err:
            verify_warehouse(db)
        message = str(err.value)
        assert message.startswith(f"The warehouse {db} is damaged (") and "move it aside" in message, message
        assert "\n" not in message
        found[block] = message.split("(", 1)[1].split(":", 1)[0]
    assert "the indexes of table batches" in found.values()          # the blocks no read touches are covered


def test_ingest_verify_on_the_command_line(pristine, tmp_path):
    db = copy_of(pristine[0], tmp_path)
    ok = CliRunner().invoke(cli, ["ingest", "--verify", "--json", "--home", str(db.parent)])
    assert ok.exit_code == 0 and json.loads(ok.stdout)["ok"] is True
    data = bytearray(db.read_bytes())
    for block in range(1, len(data) // BLOCK):
        data[HEADER + block * BLOCK + 1000] ^= 0xFF
    db.write_bytes(bytes(data))
    bad = CliRunner().invoke(cli, ["ingest", "--verify", "--home", str(db.parent)])
    assert bad.exit_code == 1 and bad.stderr.count("\n") == 1 and "is damaged" in bad.stderr
    assert CliRunner().invoke(cli, ["ingest", "x.csv", "--verify", "--home", str(db.parent)]).exit_code == 1
