"""``homerisk serve [--cron "0 3 * * *"] [--port 4200] [--list]``: serve the scheduled deployments.

Without ``PREFECT_API_URL`` it starts a Prefect server (API + UI) on 127.0.0.1 with its database in
``$HOME/prefect``, records it in ``$HOME/prefect/server.json`` (so that CLI commands run meanwhile
use it instead of starting their own), serves the deployments until Ctrl-C or SIGTERM, then stops
the server it started and removes the record. With ``PREFECT_API_URL`` it serves against that server.
"""
from __future__ import annotations

import os
import signal
import subprocess
from pathlib import Path

import click

from flows import home_server
from flows.cli.common import command_options, emit
from warehouse.errors import UserError


healthy = home_server.healthy  # one Prefect health probe, shared by the command and its test


def start_server(prefect_home, port: int, timeout_s: float = 120.0) -> tuple[subprocess.Popen, str]:
    """Prefect's server (API and UI) on 127.0.0.1:``port``; returns the process and its API URL once healthy.

    It runs in its own session and stops by itself if this process dies (``kill -9`` included).
    """
    prefect_home = Path(prefect_home)
    prefect_home.mkdir(parents=True, exist_ok=True)
    sock = home_server.bind(port)
    try:
        process = home_server.spawn(prefect_home, sock, parent=os.getpid(), ui=True)
    finally:
        sock.close()
    api_url = f"http://127.0.0.1:{port}/api"
    try:
        home_server.wait_healthy({"api_url": api_url, "pid": process.pid}, prefect_home, timeout_s)
    except BaseException:
        stop_server(process)
        raise
    return process, api_url


def stop_server(process: subprocess.Popen) -> None:
    """SIGTERM to the server's process group, then SIGKILL after 15 s."""
    if process.poll() is not None:
        return
    try:
        os.killpg(process.pid, signal.SIGTERM)
        process.wait(timeout=15)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    except ProcessLookupError:
        pass


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


@click.command()
@click.option("--cron", default=None, help='Schedule of the rebuild (UTC unless configured), e.g. "0 3 * * *".')
@click.option("--port", type=click.IntRange(1, 65535), default=4200, show_default=True, help="Port of the Prefect server it starts.")
@click.option("--list", "list_only", is_flag=True, help="Print the deployments and their schedules; start nothing.")
@command_options()
def serve(cron, port, list_only, home, as_json):
    """Serve the Prefect deployments (a cron-scheduled rebuild) against a local Prefect server."""
    from flows import runtime
    from flows.deployments import deployment_specs, describe

    runtime.configure(home, quiet=list_only)
    if list_only:
        emit({"deployments": describe(deployment_specs(home, cron))}, as_json,
             lambda p: "\n".join(f"{d['full_name']}  cron {d['schedule']['cron']} ({d['schedule']['timezone']})"
                                 for d in p["deployments"]))
        return
    started = None
    if not os.environ.get("PREFECT_API_URL"):
        prefect_home = runtime.prefect_home(home)
        with home_server.start_lock(prefect_home, runtime.startup_timeout()):  # one start at a time per home
            existing = home_server.read_record(prefect_home)
            if existing and existing.get("owner") == "serve":
                raise UserError(f"`homerisk serve` already runs for {home.root} (pid {existing['pid']}, "
                                f"{existing['api_url'][:-4]}).")
            if existing:  # a command's shared server: let it finish creating the database first
                home_server.wait_healthy(existing, prefect_home, runtime.startup_timeout())
            started, api_url = start_server(prefect_home, port)
            runtime.write_server_record(prefect_home, api_url, started.pid, "serve")
        os.environ["PREFECT_API_URL"] = api_url
        click.echo(f"Prefect server and UI at {api_url[:-4]} (database in {home.prefect})", err=True)
    from flows import interrupts

    with interrupts.serving(20.0):  # Ctrl-C / SIGTERM is how serve stops (its server's stop may take 15 s): exit 0
        previous = signal.signal(signal.SIGTERM, _raise_interrupt)
        try:
            specs = deployment_specs(home, cron)  # after PREFECT_API_URL is set: this imports Prefect
            from prefect import serve as prefect_serve

            from flows.deployments import build_deployments

            for spec in specs:
                click.echo(f"serving {spec.full_name} on cron {spec.cron!r} ({spec.timezone})", err=True)
            prefect_serve(*build_deployments(specs), print_starting_message=False)
        except KeyboardInterrupt:
            click.echo("stopping", err=True)
        finally:
            signal.signal(signal.SIGTERM, previous)
            if started is not None:
                home_server.remove_record(home.prefect, started.pid)
                stop_server(started)
    if as_json:
        emit({"stopped": True, "deployments": [s.full_name for s in specs]}, as_json)
