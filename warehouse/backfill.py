"""Fill the report fields (age, sex, location, disposition, weight, stratum, PSU) of batches that
were loaded before the warehouse kept them, from their original files.

``homerisk ingest --backfill FILE... [--profile NAME]``: each file must be a loaded batch (same
sha256); its records are read again with the profile (default: the one the batch was loaded with),
and only the report fields of that batch's reports are set (and the raw values of the rule columns
that ``ingest --reclassify`` reads, ``report_rule_values``), in one transaction for all the
files, under the writers' lock. Report ids, counts, products and types do not change; a file
that does not match its batch record for record is refused and nothing is written.
"""
from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Iterable

from warehouse.db import connect, scratch, transaction, write_lock
from warehouse.errors import UserError
from warehouse.files import sha256_file
from warehouse.ingest import (MEMORY_LIMIT, _check_readable, _column, _prepare, _resolve_columns, _stage_and_classify,
                              _unique_header, field_sql, record_fields, tally_fields)
from warehouse.profiles import FIELD_KINDS, Profile, load_profile
from warehouse.sqlfiles import read_sql, render
from warehouse.synthetic import is_marked


def backfill_fields(db_path, files: Iterable, profile=None, *, lock_timeout: float | None = None) -> list[dict]:
    """Set the report fields of each file's batch from the file (and ``batches.synthetic`` from its
    header, for batches loaded before that column); one summary per file: ``file, sha256, batch_id,
    profile, reports, fields`` (the per-field tallies, as ingest gives), ``synthetic``.

    Every file is read and checked first (into temp tables); then one transaction writes them all.
    """
    paths = [Path(f) for f in files]
    if not paths:
        raise UserError("No file to backfill was given.")
    for path in paths:
        _check_readable(path)
    db_path = Path(db_path)
    if not db_path.exists():
        raise UserError(f"There is no warehouse at {db_path}; nothing to backfill.")
    with write_lock(db_path, lock_timeout):
        con = connect(db_path, memory_limit=MEMORY_LIMIT)
        try:
            con.execute(read_sql("backfill/create_values.sql"))
            con.execute(read_sql("backfill/create_rule_values.sql"))
            staged = [_stage_one(con, path, profile) for path in paths]
            with transaction(con):
                con.execute(read_sql("backfill/update_reports.sql"))
                for out, sha, kept in staged:
                    con.execute(read_sql("backfill/set_batch_profile.sql"), {"batch_id": out["batch_id"], "profile_sha256": sha,
                                                                            "synthetic": out["synthetic"]})
                    con.execute(read_sql("backfill/clear_batch_fields.sql"), {"batch_id": out["batch_id"]})
                    record_fields(con, out["fields"], out["batch_id"])
                    for name in ("delete_rule_values", "insert_rule_values"):
                        con.execute(read_sql(f"backfill/{name}.sql"), {"batch_id": out["batch_id"]})
                    con.execute(read_sql("ingest/set_rule_columns.sql"), {"batch_id": out["batch_id"], "columns": kept})
        finally:
            con.close()
    return [out for out, _, _ in staged]


def _stage_one(con, path: Path, profile) -> tuple[dict, str | None, list[str]]:
    """Read one file's report fields for its batch into backfill_values, and its kept rule columns
    into backfill_rule_values (nothing written to the warehouse); its summary, the profile's sha256
    and the kept columns."""
    sha = sha256_file(path)
    row = con.execute(read_sql("backfill/batch_for_backfill.sql"), {"sha256": sha}).fetchone()
    if row is None:
        raise UserError(f"File {path} is not a loaded batch (no batch has its sha256); load it with "
                        "'homerisk ingest' instead.")
    batch_id, source, batch_profile, rows_loaded = row
    prof = profile if isinstance(profile, Profile) else load_profile(profile or batch_profile)
    if prof.source != source:
        raise UserError(f"Profile '{prof.name}' reads source '{prof.source}', but batch {batch_id} ({path}) "
                        f"is of source '{source}'.")
    rule_columns = prof.kept_rule_columns()
    if not prof.fields and not rule_columns:
        raise UserError(f"Profile '{prof.name}' maps no report field ([fields]) and keeps no rule column; "
                        "there is nothing to backfill.")
    with tempfile.TemporaryDirectory(prefix="homerisk-backfill-") as tmp:
        prepared = _prepare(path, prof, Path(tmp))
        header = _unique_header(prepared.header)
        cols = _resolve_columns(path, prof, header)
        with scratch(con):
            try:
                fields = _stage_and_classify(con, path, prof, prepared, header, cols)
                con.execute(read_sql("backfill/keep_batch_records.sql"), {"batch_id": batch_id, "source": source})
                kept = con.execute("select count(*) from classified").fetchone()[0]
                if kept != rows_loaded:
                    raise UserError(f"File {path} gives {kept:,} of the {rows_loaded:,} reports of batch {batch_id} "
                                    f"with profile '{prof.name}'; nothing was backfilled.")
                if rule_columns:
                    con.execute(render("backfill/stage_rule_values.sql",
                                       values=", ".join(_column(fields, c) for c in rule_columns)),
                                {"batch_id": batch_id, "source": source, "columns": rule_columns})
                fs = field_sql(prof, fields, cols)
                values = ", ".join(fs.values.get(name, "null") for name in FIELD_KINDS)
                if fs.mapped:
                    con.execute(render("backfill/stage_values.sql", field_values=values), {"batch_id": batch_id, **fs.params})
                stored = con.execute(read_sql("backfill/present_values.sql"), {"batch_id": batch_id}).fetchone()
                tallies = tally_fields(con, fs, dict(zip(FIELD_KINDS, stored)), kept)
            finally:
                con.execute(read_sql("ingest/drop_temp.sql"))
    return ({"file": str(path), "sha256": sha, "batch_id": batch_id, "profile": prof.name,
             "reports": rows_loaded, "fields": tallies, "synthetic": is_marked(prepared.header),
             "rule_columns": rule_columns}, prof.sha256 or None, rule_columns)
