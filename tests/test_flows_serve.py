"""``homerisk serve`` end to end: its own Prefect server on 127.0.0.1, a triggered rebuild, a clean stop."""
from __future__ import annotations

import importlib.util
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import SHARED_DATA
from flows.runtime import healthy

pytestmark = [pytest.mark.slow, pytest.mark.prefect]
CLI = str(Path(sys.executable).with_name("homerisk"))
CORE = all(importlib.util.find_spec(m) for m in ("warehouse.ingest", "priors.build", "priors.store", "reports.build"))
SAMPLE = SHARED_DATA / "neiss" / "neiss_2014_2023_sample_100.csv"


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_serve_list_prints_the_schedule_without_starting_anything(tmp_path):
    home = tmp_path / "home"
    out = subprocess.run([CLI, "serve", "--list", "--json", "--cron", "15 2 * * *", "--home", str(home)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    (deployment,) = json.loads(out.stdout)["deployments"]
    assert deployment["full_name"] == "rebuild/rebuild"
    assert deployment["schedule"] == {"cron": "15 2 * * *", "timezone": "UTC"}
    assert deployment["parameters"]["home"] == str(home.resolve())
    assert not (home / "prefect" / "server.json").exists()
    bad = subprocess.run([CLI, "serve", "--list", "--cron", "every day", "--home", str(home)],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 1 and "cron" in bad.stderr and "Traceback" not in bad.stderr


def test_serve_runs_the_rebuild_deployment_and_stops_cleanly(tmp_path):
    home = tmp_path / "home"
    (home / "inbox").mkdir(parents=True)
    publishes = CORE and SAMPLE.exists()
    if publishes:  # real packages and data: the rebuild must publish a version and its report
        shutil.copy(SAMPLE, home / "inbox" / "sample.csv")
        (home / "inbox" / "sample.csv.profile").write_text("neiss-decoded\n")
    port = _free_port()
    env = dict(os.environ, PREFECT_RUNNER_POLL_FREQUENCY="1", PREFECT_SERVER_ANALYTICS_ENABLED="false")
    for key in ("PREFECT_API_URL", "PREFECT_HOME"):
        env.pop(key, None)
    serve = subprocess.Popen([CLI, "serve", "--home", str(home), "--port", str(port)], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    api = f"http://127.0.0.1:{port}/api"
    try:
        from prefect.client.orchestration import get_client
        from prefect.deployments import run_deployment
        from prefect.settings import PREFECT_API_URL, temporary_settings

        deadline = time.monotonic() + 150
        with temporary_settings(updates={PREFECT_API_URL: api}):
            deployment = None
            while deployment is None:
                assert serve.poll() is None, serve.stderr.read()
                assert time.monotonic() < deadline, "serve did not register its deployment in time"
                if healthy(api):
                    with get_client(sync_client=True) as client:
                        try:
                            deployment = client.read_deployment_by_name("rebuild/rebuild")
                        except Exception:
                            time.sleep(0.5)
                else:
                    time.sleep(0.5)
            assert json.loads((home / "prefect" / "server.json").read_text())["api_url"] == api
            assert deployment.schedules and deployment.schedules[0].schedule.cron == "0 3 * * *"
            run = run_deployment("rebuild/rebuild", timeout=150, poll_interval=1)
        assert run.state.is_completed(), run.state
        versions = list((home / "priors" / "manifests").glob("*.json")) if (home / "priors").exists() else []
        assert len(versions) == (1 if publishes else 0)
        if publishes:
            assert (home / "reports" / versions[0].stem / "index.html").exists()
    finally:
        os.killpg(serve.pid, signal.SIGTERM)
        try:
            serve.wait(timeout=40)
        except subprocess.TimeoutExpired:
            os.killpg(serve.pid, signal.SIGKILL)
            raise
    assert serve.returncode == 0, serve.stderr.read()
    assert not (home / "prefect" / "server.json").exists()
    assert not healthy(api)
