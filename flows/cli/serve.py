"""``homerisk serve [--cron "0 3 * * *"] [--port 4200] [--list]``: serve the scheduled deployments.

Without ``PREFECT_API_URL`` it starts a Prefect server (API + UI) on 127.0.0.1 with its database in
``$HOME/prefect``, records it in ``$HOME/prefect/server.json`` (so that CLI commands run meanwhile
use it instead of starting their own), serves the deployments until Ctrl-C or SIGTERM, then stops
the server it started and removes the record. With ``PREFECT_API_URL`` it serves against that server.
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request

import click

from flows.cli.common import command_options, emit
from warehouse.errors import UserError


def _port_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        return sock.connect_ex(("127.0.0.1", port)) != 0


def healthy(api_url: str) -> bool:
    """Whether a Prefect API answers its health check."""
    try:
        with urllib.request.urlopen(f"{api_url}/health", timeout=1) as response:
            return response.status == 200
    except OSError:
        return False


def start_server(prefect_home, port: int, timeout_s: float = 120.0) -> tuple[subprocess.Popen, str]:
    """``prefect server start`` on 127.0.0.1:``port``; returns the process and its API URL once healthy."""
    if not _port_free(port):
        raise UserError(f"Port {port} on 127.0.0.1 is already in use; pass --port with a free one.")
    env = dict(os.environ, PREFECT_HOME=str(prefect_home), PREFECT_SERVER_ANALYTICS_ENABLED="false", DO_NOT_TRACK="1")
    for key in ("PREFECT_API_URL", "PREFECT_API_BLOCKS_REGISTER_ON_START"):  # the UI's server registers blocks
        env.pop(key, None)
    process = subprocess.Popen([sys.executable, "-m", "prefect", "server", "start", "--host", "127.0.0.1",
                                "--port", str(port)], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                               start_new_session=True)
    api_url = f"http://127.0.0.1:{port}/api"
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise UserError(f"The Prefect server on port {port} exited at start (code {process.returncode}): "
                            f"{(process.stderr.read() or b'').decode(errors='replace').strip()[-300:]}")
        if healthy(api_url):
            return process, api_url
        time.sleep(0.25)
    stop_server(process)
    raise UserError(f"The Prefect server on port {port} did not answer within {timeout_s:.0f} seconds.")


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
@click.option("--port", type=int, default=4200, show_default=True, help="Port of the Prefect server it starts.")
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
        started, api_url = start_server(home.prefect, port)
        os.environ["PREFECT_API_URL"] = api_url
        runtime.write_server_record(home.prefect, api_url, started.pid)
        click.echo(f"Prefect server and UI at {api_url[:-4]} (database in {home.prefect})", err=True)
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
            (home.prefect / runtime.SERVER_RECORD).unlink(missing_ok=True)
            stop_server(started)
    if as_json:
        emit({"stopped": True, "deployments": [s.full_name for s in specs]}, as_json)
