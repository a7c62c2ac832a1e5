"""``homerisk ingest FILE... --profile NAME|PATH [--codes FILE]``: load exports into the warehouse."""
from __future__ import annotations

import click

from flows.cli.common import command_options, emit, progress


def _human(payload: dict) -> str:
    lines = []
    for b in payload["batches"]:
        if b.get("skipped"):
            lines.append(f"skipped  {b['file']}: {b['message']}")
            continue
        lines.append(f"loaded   {b['file']} (batch {b['batch_id']}, profile {b['profile']}): "
                     f"{b['rows_read']:,} read = {b['rows_loaded']:,} loaded + {b['rows_rejected']:,} rejected "
                     f"+ {b['rows_duplicate']:,} duplicate; {b['products_without_code']:,} products without a code")
    return "\n".join(lines)


@click.command()
@click.argument("files", nargs=-1, type=click.Path(dir_okay=False))
@click.option("--profile", "profile", metavar="NAME|PATH",
              help="Source profile: neiss, neiss-decoded, nite, jikojoho, or a .toml file.")
@click.option("--codes", type=click.Path(dir_okay=False), default=None,
              help="The official NEISS_FMT code table (CSV), to recover product codes from labels.")
@click.option("--drop-batch", "drop_batch", type=int, default=None, metavar="ID",
              help="Instead of loading: remove batch ID (its reports, products, types, quarantine rows).")
@command_options()
def ingest(files, profile, codes, home, as_json, drop_batch):
    """Load export files into $HOME/warehouse.duckdb (one batch per file; re-loading a file loads nothing)."""
    from warehouse.errors import UserError
    from flows import commands
    from warehouse.profiles import load_profile

    if drop_batch is not None:
        from warehouse.batches import drop_batch as drop
        if files or profile or codes:
            raise UserError("--drop-batch takes no FILE, --profile or --codes.")
        emit(drop(home.warehouse, drop_batch), as_json,
             lambda d: f"dropped  batch {d['batch_id']} ({d['file']}, profile {d['profile']}): {d['removed']['reports']:,} reports")
        return
    if not files or not profile:
        raise UserError("Give the FILE(s) to ingest and --profile NAME|PATH (or --drop-batch ID).")
    prof = load_profile(profile)
    with progress(as_json, f"ingest ({prof.name})", total=len(files)) as advance:
        batches = commands.ingest(home, files, profile, codes=codes, progress=advance)  # a Prefect flow run
    emit({"batches": batches}, as_json, _human)
