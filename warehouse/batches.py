"""Undo a batch: ``drop_batch`` removes one ingested file's rows from the warehouse, atomically."""
from __future__ import annotations

import re
from pathlib import Path

from warehouse import faults
from warehouse.db import connect, transaction, write_lock
from warehouse.errors import UserError
from warehouse.sqlfiles import read_sql

_STATEMENT_END = re.compile(r";\s*$", re.MULTILINE)


def drop_batch(db_path, batch_id: int, *, lock_timeout: float | None = None) -> dict:
    """Delete batch ``batch_id`` with its reports, their products and types, and its quarantine rows.

    One transaction under the writers' lock: either all of it goes or nothing does. Afterwards its
    file can be ingested again (with any profile). Returns what was dropped (the batch's file,
    profile and counts of removed rows).
    """
    db_path = Path(db_path)
    if not db_path.exists():
        raise UserError(f"There is no warehouse at {db_path}; nothing to drop.")
    with write_lock(db_path, lock_timeout):
        con = connect(db_path)
        try:
            row = con.execute(read_sql("batches/batch_info.sql"), {"batch_id": batch_id}).fetchone()
            if row is None:
                raise UserError(f"The warehouse {db_path} has no batch {batch_id}.")
            removed = {t: con.execute(read_sql(f"batches/count_{t}.sql"), {"batch_id": batch_id}).fetchone()[0]
                       for t in ("reports", "report_products", "report_types", "quarantine")}
            with transaction(con):
                for statement in _STATEMENT_END.split(read_sql("batches/drop_batch.sql")):
                    if _has_sql(statement):
                        con.execute(statement, {"batch_id": batch_id})
                faults.reached("drop:commit")
        finally:
            con.close()
    keys = ("batch_id", "source", "profile", "file", "rows_loaded", "rows_rejected")
    return {**dict(zip(keys, row)), "dropped": True, "removed": removed}


def _has_sql(statement: str) -> bool:
    return any(line.strip() and not line.strip().startswith("--") for line in statement.splitlines())
