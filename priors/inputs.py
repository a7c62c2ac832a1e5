"""The build's inputs: a read-only warehouse connection, the selected batches and the temp tables
(``selected_batches``, ``vocabulary``, ``vocab_objects``, ``report_objects``; ``selected_reports`` a view)
that the counting SQL reads."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import duckdb
import pyarrow as pa

from priors.queries import sql
from priors.vocabulary import Vocabulary
from warehouse.db import open_waiting, upgrade
from warehouse.errors import UserError

REQUIRED_TABLES = ("batches", "reports", "report_products", "report_types")
REPORT_FIELDS = ("age_years", "sex", "location", "weight", "stratum", "psu")


def connect_warehouse(db_path: str | Path, *, wait: float | None = None) -> duckdb.DuckDBPyConnection:
    """Open the warehouse read-only (priors never write it); a missing file is a UserError, and so is one
    that an ingest still holds after ``wait`` seconds (default ``HOMERISK_LOCK_TIMEOUT``, 120)."""
    db_path = Path(db_path)
    if not db_path.exists():
        raise UserError(f"No warehouse at {db_path}; load data first with 'homerisk ingest'.")
    con = open_waiting(lambda: duckdb.connect(str(db_path), read_only=True, config={"autoinstall_known_extensions": False}),
                       db_path, wait)
    tables: dict[str, set[str]] = {}
    for table, column in con.sql("select table_name, column_name from duckdb_columns()").fetchall():
        tables.setdefault(table, set()).add(column)
    missing = [t for t in REQUIRED_TABLES if t not in tables]
    if missing:
        con.close()
        raise UserError(f"The warehouse {db_path} lacks the table(s) {', '.join(missing)}; is it a homerisk warehouse?")
    if not set(REPORT_FIELDS) <= tables["reports"] or "synthetic" not in tables["batches"]:   # an older schema
        con.close()
        upgrade(db_path)
        return connect_warehouse(db_path, wait=wait)
    return con


def select_inputs(con: duckdb.DuckDBPyConnection, vocabulary: Vocabulary, *,
                  batches: Sequence[int] | None = None, sources: Sequence[str] | None = None) -> list[dict]:
    """Create the temp tables for the selected batches and return those batches (DESIGN §4 ``inputs``).

    ``batches``/``sources`` select a subset; None means every batch. No selected batch is a UserError.
    """
    batch_list = [int(b) for b in batches] if batches else None
    source_list = [str(s) for s in sources] if sources else None
    con.execute("create or replace temp table selected_batches as " + sql("selected_batches"), [batch_list, source_list])
    rows = con.sql("select * from selected_batches order by batch_id").to_arrow_table().to_pylist()
    if batch_list:
        found = {r["batch_id"] for r in rows}
        absent = [b for b in batch_list if b not in found]
        if absent:
            raise UserError(f"Batch(es) {', '.join(map(str, absent))} are not in the warehouse"
                            + (" (or not of the chosen source)." if source_list else "."))
    if not rows:
        raise UserError("The warehouse has no batch" + (f" of source {', '.join(source_list)}" if source_list else "")
                        + "; load data first with 'homerisk ingest'.")
    con.register("vocabulary_arrow", vocabulary.table())
    con.execute("create or replace temp table vocabulary as select * from vocabulary_arrow")
    con.register("vocab_objects_arrow", vocabulary.objects_table())
    con.execute("create or replace temp table vocab_objects as select * from vocab_objects_arrow")
    con.unregister("vocabulary_arrow")
    con.unregister("vocab_objects_arrow")
    con.execute("create or replace temp view selected_reports as " + sql("selected_reports"))
    terms = [r[0] for r in con.sql(sql("narrative_terms")).fetchall()]
    con.execute("create or replace temp table report_objects as " + sql("report_objects"),
                {"narrative_any": any_term_pattern(terms)})
    return rows


def refuse_synthetic_mix(inputs: Sequence[dict]) -> None:
    """A build over generated (synthetic, ``warehouse.synthetic``) and real batches at once is refused:
    the demo's reports would silently join the real counts and national figures."""
    synthetic = [b for b in inputs if b.get("synthetic")]
    real = [b for b in inputs if not b.get("synthetic")]
    if not synthetic or not real:
        return
    listed = lambda rows: ", ".join(f"{b['batch_id']} {Path(str(b['file'])).name}" for b in rows)
    raise UserError(f"The selected batches mix synthetic data (batch {listed(synthetic)}) with real data (batch "
                    f"{listed(real)}); build from the real ones with --batches {','.join(str(b['batch_id']) for b in real)} "
                    "(or --sources, when they come from another source than the synthetic ones), use a data home "
                    "of their own, or pass --allow-synthetic-mix to build on both.")


def any_term_pattern(terms: Sequence[str]) -> str | None:
    """An RE2 pattern that matches a text exactly when one of ``terms`` is a substring of it: the
    terms as literals (every character but an ASCII letter or digit written ``\\x{hex}``), joined
    by ``|``; None (no match) for no terms."""
    if not terms:
        return None
    return "|".join("".join(c if c.isascii() and c.isalnum() else f"\\x{{{ord(c):x}}}" for c in term)
                    for term in terms)


def register_table(con: duckdb.DuckDBPyConnection, name: str, table: pa.Table) -> None:
    """Materialise an Arrow table as a temp table ``name``."""
    con.register(f"{name}_arrow", table)
    con.execute(f"create or replace temp table {name} as select * from {name}_arrow")  # name: a fixed identifier
    con.unregister(f"{name}_arrow")
