"""``homerisk ingest --verify``: read every table of the warehouse and report damage in one sentence.

DuckDB keeps a checksum per 256 KiB block and checks it whenever it reads the block, so damage is
found only where something reads. Scans read the table data; the key indexes of ``batches`` are read
only by a write, so they are loaded by one insert that is rolled back. Blocks that nothing uses
(free space) are never read and cannot change a result. The batches' own files, where they still
are at their recorded path, are hashed again against the recorded sha256 (docs/warehouse.md).
"""
from __future__ import annotations

from pathlib import Path

import duckdb

from warehouse.db import connect, open_error, write_lock
from warehouse.errors import UserError
from warehouse.files import sha256_file
from warehouse.sqlfiles import ident, read_sql, render


def verify_warehouse(db_path: str | Path, *, lock_timeout: float | None = None) -> dict:
    """``ok``, ``tables`` (rows per table), ``indexes`` (the indexes loaded), ``files`` (``checked``,
    ``changed``, ``missing``: the batches' files), or a :class:`UserError` naming the damaged table."""
    db_path = Path(db_path)
    if not db_path.is_file():
        raise UserError(f"There is no warehouse at {db_path}; load data with `homerisk ingest` first.")
    with write_lock(db_path, lock_timeout):             # the index probe writes (and rolls back)
        con = connect(db_path)
        try:
            tables = {}
            for table, _ in con.execute(read_sql("verify/tables.sql")).fetchall():
                tables[table] = _checked(con, db_path, f"table {table}",
                                         render("verify/scan_table.sql", table=ident(table)))[0]
            indexes = []
            if tables.get("batches"):
                con.execute("BEGIN TRANSACTION")
                try:
                    _checked(con, db_path, "the indexes of table batches", read_sql("verify/probe_batches_index.sql"))
                finally:
                    con.execute("ROLLBACK")
                indexes = ["batches.batch_id (primary key)", "batches.sha256 (unique)"]
            batches = con.execute("SELECT file, sha256 FROM batches ORDER BY batch_id").fetchall()
        finally:
            con.close()
    return {"ok": True, "warehouse": str(db_path), "tables": tables, "indexes": indexes, "files": _rehash(batches)}


def _checked(con: duckdb.DuckDBPyConnection, db_path: Path, what: str, sql: str) -> tuple:
    try:
        return con.execute(sql).fetchone() or ()
    except duckdb.Error as err:
        first = (str(err).splitlines() or [type(err).__name__])[0]
        raise open_error(db_path, RuntimeError(f"{what}: {first}")) from None


def _rehash(batches: list[tuple[str, str]]) -> dict:
    """The batches' files that are still where they were loaded from, hashed again."""
    checked, changed, missing = 0, [], []
    for file, sha in batches:
        path = Path(file)
        if not path.is_file():
            missing.append(file)
            continue
        checked += 1
        if sha256_file(path) != sha:
            changed.append(file)
    return {"checked": checked, "changed": changed, "missing": missing}
