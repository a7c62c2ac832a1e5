"""``homerisk serve [--cron "0 3 * * *"] [--port 4200] [--list]``: serve the scheduled deployments.

Without ``PREFECT_API_URL`` it starts its own Prefect server (API + UI) on 127.0.0.1 with its
database in ``$HOME/prefect`` (:mod:`flows.prefect_server`, recorded in ``$HOME/prefect/server.json``),
serves the deployments until Ctrl-C or SIGTERM, then stops that server. With ``PREFECT_API_URL`` it
serves against that server. Commands run meanwhile record their runs there only when
``PREFECT_API_URL`` points at it (docs/orchestration.md).
"""
from __future__ import annotations

import os
import signal

import click

from flows import interrupts, runtime
from flows.cli.common import command_options, emit


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


@click.command()
@click.option("--cron", default=None, help='Schedule of the rebuild (UTC unless configured), e.g. "0 3 * * *".')
@click.option("--port", type=click.IntRange(1, 65535), default=4200, show_default=True, help="Port of the Prefect server it starts.")
@click.option("--list", "list_only", is_flag=True, help="Print the deployments and their schedules; start nothing.")
@command_options()
def serve(cron, port, list_only, home, as_json):
    """Serve the Prefect deployments (a cron-scheduled rebuild) against a local Prefect server."""
    from flows.deployments import build_deployments, deployment_specs, describe

    runtime.configure(home, quiet=list_only)
    if list_only:
        emit({"deployments": describe(deployment_specs(home, cron))}, as_json,
             lambda p: "\n".join(f"{d['full_name']}  cron {d['schedule']['cron']} ({d['schedule']['timezone']})"
                                 for d in p["deployments"]))
        return
    started = None
    if not os.environ.get("PREFECT_API_URL"):
        from flows import prefect_server

        started, api_url = prefect_server.start(runtime.prefect_home(home), port)
        os.environ["PREFECT_API_URL"] = api_url
        click.echo(f"Prefect server and UI at {api_url[:-4]} (database in {home.prefect}); "
                   f"to record commands there: export PREFECT_API_URL={api_url}", err=True)

    with interrupts.serving(20.0):  # Ctrl-C / SIGTERM is how serve stops (its server's stop may take 15 s): exit 0
        previous = signal.signal(signal.SIGTERM, _raise_interrupt)
        try:
            specs = deployment_specs(home, cron)  # after PREFECT_API_URL is set: this imports Prefect
            from prefect import serve as prefect_serve  # lazy: Prefect only once PREFECT_API_URL is set, never for --list

            for spec in specs:
                click.echo(f"serving {spec.full_name} on cron {spec.cron!r} ({spec.timezone})", err=True)
            prefect_serve(*build_deployments(specs), print_starting_message=False)
        except KeyboardInterrupt:
            click.echo("stopping", err=True)
        finally:
            signal.signal(signal.SIGTERM, previous)
            if started is not None:
                prefect_server.stop(started, home.prefect)
    if as_json:
        emit({"stopped": True, "deployments": [s.full_name for s in specs]}, as_json)
