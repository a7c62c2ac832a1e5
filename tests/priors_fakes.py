"""Small hand-made warehouses for the priors tests (the schema comes from warehouse/sql/schema.sql)."""
from __future__ import annotations

import hashlib
from pathlib import Path

import duckdb
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
SCHEMA = ROOT / "warehouse" / "sql" / "schema.sql"


def make_warehouse(path: Path, reports: list[dict], *, source: str = "neiss", file: str = "batch.csv",
                   append: bool = False) -> int:
    """Insert one batch of reports; each report: ``id``, ``products`` (codes or names), ``types``,
    optional ``narrative``. Returns the batch id."""
    con = duckdb.connect(str(path), config={"autoinstall_known_extensions": False})
    try:
        con.execute(SCHEMA.read_text())
        sha = hashlib.sha256(f"{file}:{len(reports)}:{[r['id'] for r in reports]}".encode()).hexdigest()
        batch_id = con.execute(
            "insert into batches (source, profile, file, sha256, bytes, rows_read, rows_loaded, rows_rejected, "
            "rows_duplicate, loaded_at) values (?, 'test', ?, ?, 0, ?, ?, 0, 0, now()) returning batch_id",
            [source, file, sha, len(reports), len(reports)]).fetchone()[0]
        rep, prod, typ = [], [], []
        for line, r in enumerate(reports, start=2):
            rid = str(r["id"])
            rep.append((source, rid, batch_id, line, r.get("narrative")))
            for pos, p in enumerate(r.get("products", ()), start=1):
                code, name = p if isinstance(p, tuple) else ((p, None) if isinstance(p, int) else (None, p))
                prod.append((source, rid, pos, code, name))
            for t in r.get("types", ()):
                typ.append((source, rid, t, "test"))
        frames = {
            "reports": pd.DataFrame(rep, columns=["source", "report_id", "batch_id", "line_no", "narrative"]),
            "report_products": pd.DataFrame(prod, columns=["source", "report_id", "position", "product_code", "product_name"]),
            "report_types": pd.DataFrame(typ, columns=["source", "report_id", "accident_type", "rule"]),
        }
        frames["report_products"]["product_code"] = frames["report_products"]["product_code"].astype("Int64")
        frames["report_products"]["product_name"] = frames["report_products"]["product_name"].astype(object)
        for table, frame in frames.items():
            if len(frame):
                con.register("frame", frame)
                con.execute(f"insert into {table} by name select * from frame")
                con.unregister("frame")
        return batch_id
    finally:
        con.close()


def write_vocabulary(path: Path, rows: list[tuple[str, str, str]]) -> Path:
    path.write_text("object,match,value\n" + "".join(f"{o},{m},{v}\n" for o, m, v in rows), encoding="utf-8")
    return path
