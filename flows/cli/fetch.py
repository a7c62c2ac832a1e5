"""``homerisk fetch URL|neiss:YEAR… [--into DIR]``: download exports into the inbox (DESIGN §5)."""
from __future__ import annotations

import click

from flows import commands, runtime
from flows.cli.common import command_options, emit, progress


def _human(payload: dict) -> str:
    return "\n".join(f"{'unchanged' if f['skipped'] else 'fetched  '} {f['path']}  {f['bytes']:,} bytes  "
                     f"sha256 {f['sha256'][:12]}" for f in payload["files"])


@click.command()
@click.argument("sources", nargs=-1, required=True)
@click.option("--into", type=click.Path(file_okay=False), default=None,
              help="Folder to download into (default: $HOME/inbox).")
@command_options()
def fetch(sources, into, home, as_json):
    """Download exports (a URL, or neiss:YEAR for the CPSC yearly file): resumable and checksummed."""
    from flows.settings import load_settings  # lazy: keeps 'fetch --help' from loading numpy (~0.25 s)
    from warehouse.fetch import fetch_one

    settings = load_settings(home)
    if runtime.api_url():  # the user's Prefect server: the fetch flow, recorded there
        emit({"files": commands.fetch(home, sources, into)}, as_json, _human)
        return
    target = into or home.inbox
    files = []
    for source in sources:
        with progress(as_json, f"fetch {source}") as advance:
            files.append(fetch_one(source, target, policy=settings.fetch_policy,
                                   neiss_template=settings.neiss_url, progress=advance))
    emit({"files": files}, as_json, _human)
