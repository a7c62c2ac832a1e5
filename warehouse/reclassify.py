"""Type loaded batches again with a profile's current rules, from what the warehouse keeps.

``homerisk ingest --reclassify [--profile NAME|PATH] [--batch ID ...]``: for each batch (default:
every batch; the profile it was loaded with, re-read now, unless ``--profile`` names one), its
reports' accident types are recomputed from ``reports.narrative`` and ``report_rule_values`` (the
raw rule columns, e.g. NEISS Diagnosis) by the same SQL as ingest (``insert_types.sql``), in one
transaction for all batches, under the writers' lock, and the batch records the profile's sha256
(so the prior versions built from it get a new id). Reports, products and fields do not change.
A batch loaded before the warehouse kept rule values (``rule_columns`` null) whose profile has a
rule on a kept column is refused until ``ingest --backfill FILE`` stores them; nothing is written.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

from warehouse.db import connect, transaction, write_lock
from warehouse.errors import UserError
from warehouse.ingest import _column, _insert_types
from warehouse.profiles import Profile, load_profile
from warehouse.sqlfiles import read_sql


def reclassify_batches(db_path, profile=None, batch_ids: Sequence[int] | None = None, *,
                       lock_timeout: float | None = None) -> list[dict]:
    """Reclassify; one summary per batch: ``batch_id, file, profile, reports, types_before, types_after``."""
    db_path = Path(db_path)
    if not db_path.exists():
        raise UserError(f"There is no warehouse at {db_path}; nothing to reclassify.")
    with write_lock(db_path, lock_timeout):
        con = connect(db_path)
        try:
            rows = con.execute(read_sql("reclassify/batches.sql"),
                               {"batch_ids": list(batch_ids) if batch_ids else None}).fetchall()
            missing = sorted(set(batch_ids or ()) - {r[0] for r in rows})
            if missing:
                raise UserError(f"The warehouse {db_path} has no batch {', '.join(map(str, missing))}.")
            if not rows:
                raise UserError(f"The warehouse {db_path} holds no batch; nothing to reclassify.")
            plans = [_plan(row, profile) for row in rows]
            out = []
            with transaction(con):
                for (batch_id, source, recorded, file, rows_loaded, _), prof in zip(rows, plans):
                    before = dict(con.execute(read_sql("reclassify/type_counts.sql"), {"batch_id": batch_id}).fetchall())
                    _retype(con, prof, batch_id, source)
                    con.execute(read_sql("reclassify/set_profile.sql"), {
                        "batch_id": batch_id, "profile": recorded if profile is None else (prof.name if isinstance(profile, Profile) else str(profile)),
                        "profile_sha256": prof.sha256 or None})
                    after = dict(con.execute(read_sql("reclassify/type_counts.sql"), {"batch_id": batch_id}).fetchall())
                    out.append({"batch_id": batch_id, "file": file, "profile": prof.name, "profile_sha256": prof.sha256,
                                "reports": rows_loaded, "types_before": before, "types_after": after})
        finally:
            con.close()
    return out


def _plan(row, profile) -> Profile:
    """The profile for one batch, checked against what the warehouse keeps of it."""
    batch_id, source, batch_profile, file, _, kept = row
    prof = profile if isinstance(profile, Profile) else load_profile(profile or batch_profile)
    if prof.source != source:
        raise UserError(f"Profile '{prof.name}' reads source '{prof.source}', but batch {batch_id} ({file}) "
                        f"is of source '{source}'; nothing was reclassified.")
    needed = prof.kept_rule_columns()
    lacking = [c for c in needed if c not in (kept or [])]
    if lacking:
        when = ("was loaded before the warehouse kept rule columns" if kept is None
                else f"keeps only {', '.join(kept) or 'no rule column'}")
        raise UserError(f"Batch {batch_id} ({file}) {when}, and profile '{prof.name}' has rules on "
                        f"{', '.join(lacking)}: run 'homerisk ingest --backfill {file}' once to store them, then "
                        "--reclassify; nothing was reclassified.")
    return prof


def _retype(con, prof: Profile, batch_id: int, source: str) -> None:
    """Rebuild ``classified`` for the batch from the warehouse, then type it as ingest does."""
    kept = prof.kept_rule_columns()
    narrative = prof.text_columns[0] if len(prof.text_columns) == 1 else None
    fields = list(dict.fromkeys([*( [narrative] if narrative else []), *kept]))
    params: dict = {"batch_id": batch_id, "source": source}
    pivots, columns = [], []
    for name in fields:
        f = _column(fields, name)
        if name == narrative:
            columns.append(f"r.narrative as {f}")
        else:
            params[f"column_{len(pivots)}"] = name
            pivots.append(f'max(rv.value) filter (where rv."column" = $column_{len(pivots)}) as {f}')
            columns.append(f"v.{f}")
    if not pivots:      # no kept column: the pivot is empty but must be valid SQL
        pivots.append("null::varchar as f_none")
    con.execute(read_sql("reclassify/stage.sql").format(pivots=", ".join(pivots), fields=", ".join(columns) or "null as f_none"),
                params)
    try:
        con.execute(read_sql("reclassify/delete_types.sql"), {"batch_id": batch_id})
        _insert_types(con, prof, fields)
    finally:
        con.execute("drop table if exists classified")
