"""``homerisk ingest FILE... --profile NAME|PATH [--codes FILE]``: load exports into the warehouse."""
from __future__ import annotations

import click

from flows import commands
from flows.cli.common import command_options, emit, progress
from warehouse.errors import UserError
from warehouse.profiles import load_profile


def _human(payload: dict) -> str:
    lines = []
    for b in payload["batches"]:
        if b.get("skipped"):
            lines.append(f"skipped  {b['file']}: {b['message']}")
            continue
        lines.append(f"loaded   {b['file']} (batch {b['batch_id']}, profile {b['profile']}): "
                     f"{b['rows_read']:,} read = {b['rows_loaded']:,} loaded + {b['rows_rejected']:,} rejected "
                     f"+ {b['rows_duplicate']:,} duplicate; {b['products_without_code']:,} products without a code")
        lines += _field_lines(b.get("fields") or {})
    return "\n".join(lines)


def _field_lines(fields: dict) -> list[str]:
    """One line per report field with invalid values (they were stored as null)."""
    return [f"         {name}: {f['invalid']:,} invalid value(s) stored as null (e.g. {f['example']!r}), "
            f"{f['missing']:,} missing" for name, f in fields.items() if f["invalid"]]


def _verified(out: dict) -> str:
    files = out["files"]
    lines = [f"warehouse {out['warehouse']}: no damage found (every block's checksum held); read "
             + ", ".join(f"{t} {n:,} rows" for t, n in out["tables"].items())
             + (f"; loaded the indexes {', '.join(out['indexes'])}" if out["indexes"] else ""),
             f"batch files hashed again: {files['checked']} ({len(files['changed'])} changed since loaded"
             + (": " + ", ".join(files["changed"]) if files["changed"] else "")
             + f"), {len(files['missing'])} no longer at their recorded path"]
    return "\n".join(lines)


def _reclassified(payload: dict) -> str:
    def types(d: dict) -> str:
        return ", ".join(f"{t} {n:,}" for t, n in sorted(d.items())) or "none"
    return "\n".join(f"reclassified batch {b['batch_id']} ({b['file']}, profile {b['profile']}): {b['reports']:,} reports; "
                     f"types {types(b['types_after'])} (before: {types(b['types_before'])})" for b in payload["batches"])


def _backfilled(payload: dict) -> str:
    lines = []
    for b in payload["batches"]:
        filled = ", ".join(f"{name} {f['present']:,}" for name, f in b["fields"].items())
        lines.append(f"backfilled batch {b['batch_id']} ({b['file']}, profile {b['profile']}): "
                     f"{b['reports']:,} reports; values: {filled}")
        lines += _field_lines(b["fields"])
    return "\n".join(lines)


@click.command()
@click.argument("files", nargs=-1, type=click.Path(dir_okay=False))
@click.option("--profile", "profile", metavar="NAME|PATH",
              help="Source profile: neiss, neiss-decoded, nite, jikojoho, or a .toml file.")
@click.option("--codes", type=click.Path(dir_okay=False), default=None,
              help="The official NEISS_FMT code table (CSV), to recover product codes from labels.")
@click.option("--drop-batch", "drop_batch", type=int, default=None, metavar="ID",
              help="Instead of loading: remove batch ID (its reports, products, types, quarantine rows).")
@click.option("--backfill", is_flag=True, default=False,
              help="Instead of loading: fill the report fields (age, sex, location, weight, stratum, PSU, ...) "
                   "of already loaded batches from their original FILE(s), in one transaction "
                   "(--profile defaults to the one each batch was loaded with).")
@click.option("--verify", is_flag=True, default=False,
              help="Instead of loading: read every table of the warehouse (and hash the batches' files again) "
                   "and say whether anything is damaged.")
@click.option("--wait", "wait", type=click.FloatRange(min=0), default=None, metavar="SECONDS",
              help="Seconds to wait for another process using the warehouse (default: $HOMERISK_LOCK_TIMEOUT, 120).")
@click.option("--reclassify", is_flag=True, default=False,
              help="Instead of loading: type the loaded batches again with their profile's current rules (or "
                   "--profile's), from what the warehouse keeps, in one transaction; --batch ID (repeatable) "
                   "chooses batches (default: all).")
@click.option("--batch", "batch_ids", type=int, multiple=True, metavar="ID", help="With --reclassify: only batch ID.")
@command_options()
def ingest(files, profile, codes, home, as_json, drop_batch, backfill, verify, wait, reclassify, batch_ids):
    """Load export files into $HOME/warehouse.duckdb (one batch per file; re-loading a file loads nothing)."""
    if verify:
        from warehouse.verify import verify_warehouse  # lazy: one module per option; 'ingest --help' loads no duckdb (~0.3 s)
        if files or profile or codes or drop_batch is not None or backfill:
            raise UserError("--verify takes no FILE, --profile, --codes, --drop-batch or --backfill.")
        emit(verify_warehouse(home.warehouse, lock_timeout=wait), as_json, _verified)
        return
    if drop_batch is not None:
        from warehouse.batches import drop_batch as drop
        if files or profile or codes:
            raise UserError("--drop-batch takes no FILE, --profile or --codes.")
        emit(drop(home.warehouse, drop_batch), as_json,
             lambda d: f"dropped  batch {d['batch_id']} ({d['file']}, profile {d['profile']}): {d['removed']['reports']:,} reports")
        return
    if batch_ids and not reclassify:
        raise UserError("--batch is for --reclassify.")
    if reclassify:
        from warehouse.reclassify import reclassify_batches
        if files or codes or backfill:
            raise UserError("--reclassify takes no FILE, --codes or --backfill (it reads what the warehouse keeps).")
        emit({"batches": reclassify_batches(home.warehouse, profile, list(batch_ids) or None)}, as_json, _reclassified)
        return
    if backfill:
        from warehouse.backfill import backfill_fields
        if not files or codes:
            raise UserError("--backfill takes the FILE(s) of loaded batches (and optionally --profile), not --codes.")
        emit({"batches": backfill_fields(home.warehouse, files, profile)}, as_json, _backfilled)
        return
    if not files or not profile:
        raise UserError("Give the FILE(s) to ingest and --profile NAME|PATH (or --drop-batch ID).")
    prof = load_profile(profile)
    with progress(as_json, f"ingest ({prof.name})", total=len(files)) as advance:
        batches = commands.ingest(home, files, profile, codes=codes, progress=advance,  # a Prefect flow run
                                  **({"lock_timeout": wait} if wait is not None else {}))
    emit({"batches": batches}, as_json, _human)
