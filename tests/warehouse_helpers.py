"""Small NEISS-style files for the warehouse tests, written by the tests themselves."""
from __future__ import annotations

import csv
from pathlib import Path

import duckdb

from demo_data.neiss import HEADER


def neiss_row(case="190000001", date="01/15/2019", diagnosis="57", fire="0", products=("1842", "0", "0"),
              narrative="PT FELL DOWN STAIRS DX FX", **extra) -> list[str]:
    """One yearly-style NEISS record (numeric codes) as a list of fields in HEADER order."""
    values = dict(zip(HEADER, [""] * len(HEADER)))
    values.update(CPSC_Case_Number=case, Treatment_Date=date, Age="30", Sex="1", Race="1", Hispanic="2",
                  Body_Part="75", Diagnosis=diagnosis, Disposition="1", Location="1", Fire_Involvement=fire,
                  Product_1=products[0], Product_2=products[1], Product_3=products[2], Alcohol="0", Drug="0",
                  Narrative=narrative, Stratum="V", PSU="1", Weight="15.0")
    values.update(extra)
    return [values[h] for h in HEADER]


def write_rows(path: Path, rows, header=HEADER, delimiter=",", newline="\n") -> Path:
    with open(path, "w", encoding="utf-8", newline="") as fh:
        writer = csv.writer(fh, delimiter=delimiter, lineterminator=newline)
        writer.writerow(header)
        for row in rows:
            if isinstance(row, str):
                fh.write(row + newline)
            else:
                writer.writerow(row)
    return path


def snapshot(db: Path) -> dict:
    """Every warehouse table's rows, to compare before and after a refused ingest."""
    if not db.exists():
        return {}
    con = duckdb.connect(str(db), read_only=True, config={"autoinstall_known_extensions": False})
    try:
        return {t: sorted(map(repr, con.execute(f"select * from {t}").fetchall()))
                for t in ("batches", "reports", "report_products", "report_types", "quarantine")}
    finally:
        con.close()


def query(db: Path, sql: str, params=None):
    con = duckdb.connect(str(db), read_only=True, config={"autoinstall_known_extensions": False})
    try:
        return con.execute(sql, params or []).fetchall()
    finally:
        con.close()


def identity_holds(batch: dict) -> bool:
    return batch["rows_read"] == batch["rows_loaded"] + batch["rows_rejected"] + batch["rows_duplicate"]
