"""The flows under Prefect (one session test server), on small stand-ins for the core packages."""
from __future__ import annotations

import json

import pytest

import flows_fakes as fakes
from warehouse.errors import UserError
from warehouse.home import Home

pytestmark = pytest.mark.prefect


@pytest.fixture
def fake_core(monkeypatch, prefect_harness):
    fakes.install(monkeypatch)


def _artifacts(key: str) -> list:
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import ArtifactFilter, ArtifactFilterKey

    with get_client(sync_client=True) as client:
        return client.read_artifacts(artifact_filter=ArtifactFilter(key=ArtifactFilterKey(any_=[key])))


def _inbox(home) -> Home:
    h = Home.resolve(home)
    h.inbox.mkdir(parents=True)
    (h.inbox / "neiss2023.csv").write_text("a,b\n1,2\n3,4\n")
    (h.inbox / "sample.csv").write_text("a,b\n5,6\n")
    (h.inbox / "sample.csv.profile").write_text("neiss-decoded\n")
    (h.inbox / "notes.csv").write_text("x\n")
    return h


def test_rebuild_ingests_builds_reports_and_then_publishes_nothing(fake_core, home):
    from flows.rebuild_flow import rebuild_flow

    h = _inbox(home)
    before = len(_artifacts("prior-version"))
    first = rebuild_flow(home=str(home), fetch=False)
    assert first["published"] is True and first["version"]
    assert sorted((b["profile"], b["rows_loaded"]) for b in first["batches"]) == [("neiss", 2), ("neiss-decoded", 1)]
    assert first["unassigned"] == [str(h.inbox / "notes.csv")]
    assert (h.reports / first["version"] / "index.html").exists() and first["report"].endswith("index.html")
    markdowns = _artifacts("prior-version")
    assert len(markdowns) == before + 1
    latest = max(markdowns, key=lambda a: a.created)
    assert first["version"] in latest.data and "knife" in latest.data and "neiss2023.csv" in latest.data
    assert "file://" in latest.data  # the link to the report
    table = max(_artifacts("prior-top-risks"), key=lambda a: a.created)
    rows = json.loads(table.data) if isinstance(table.data, str) else table.data
    assert rows[0]["object"] == "knife" and rows[0]["accident_type"] == "cut"

    second = rebuild_flow(home=str(home), fetch=False)
    assert second["version"] == first["version"] and second["published"] is False and second["report"] is None
    assert all(b["rows_loaded"] == 0 for b in second["batches"])
    assert len(_artifacts("prior-version")) == before + 1


def test_rebuild_with_an_empty_home_publishes_nothing(fake_core, home):
    from flows.rebuild_flow import rebuild_flow

    result = rebuild_flow(home=str(home), fetch=False)
    assert result["published"] is False and result["version"] is None and result["batches"] == []


def test_failing_build_fails_the_flow_with_its_cause_and_leaves_no_version(fake_core, home):
    from flows.rebuild_flow import rebuild_flow

    h = _inbox(home)
    fakes.FAIL_BUILD["on"] = True
    state = rebuild_flow(home=str(home), fetch=False, return_state=True)
    assert state.is_failed() and "disk full" in state.message
    assert not (h.priors / "manifests").exists() and not h.reports.exists()


def test_failing_report_fails_the_flow_and_the_next_rebuild_completes_it(fake_core, home):
    from flows.rebuild_flow import rebuild_flow

    h = _inbox(home)
    fakes.FAIL_REPORT["on"] = True
    state = rebuild_flow(home=str(home), fetch=False, return_state=True)
    assert state.is_failed() and "template missing" in state.message
    fakes.FAIL_REPORT["on"] = False
    again = rebuild_flow(home=str(home), fetch=False)
    assert again["published"] is False and again["report"] and (h.reports / again["version"] / "index.html").exists()


def test_user_error_inside_a_flow_comes_out_as_itself(fake_core, home):
    from flows.commands import ingest

    bad = home / "bad.csv"
    bad.write_text("BROKEN\n")
    with pytest.raises(UserError, match=r"bad.csv has a broken header"):
        ingest(Home.resolve(home), [bad], "neiss-decoded")


def test_build_flow_publishes_artifacts_only_for_a_new_version(fake_core, home):
    from flows.commands import build_priors as run_build
    from flows.commands import ingest as run_ingest
    from flows.commands import report as run_report

    h = Home.resolve(home)
    export = home / "x.csv"
    export.write_text("a\n1\n")
    ticks = []
    assert run_ingest(h, [export], "neiss-decoded", progress=ticks.append)[0]["rows_loaded"] == 1
    assert ticks == [1]
    before = len(_artifacts("prior-version"))
    built = run_build(h, k=2.0)
    assert built["published"] is True
    assert run_build(h, k=2.0)["published"] is False
    assert len(_artifacts("prior-version")) == before + 1
    assert run_report(h, "latest") == h.reports / built["version"] / "index.html"


@pytest.fixture
def file_server(home):
    """A plain static server on 127.0.0.1 over ``home/served``; yields (folder, base URL)."""
    import threading
    from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer

    served = home / "served"
    served.mkdir()

    class Quiet(SimpleHTTPRequestHandler):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, directory=str(served), **kwargs)

        def log_message(self, *args):
            pass

    httpd = ThreadingHTTPServer(("127.0.0.1", 0), Quiet)
    thread = threading.Thread(target=httpd.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True)
    thread.start()
    yield served, f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()
    httpd.server_close()


def test_fetch_flow_downloads_and_does_not_retry_a_404(fake_core, home, file_server):
    import time

    from flows.commands import fetch

    served, base = file_server
    (served / "neiss2021.tsv").write_text("x\ty\n")
    (got,) = fetch(Home.resolve(home), [f"{base}/neiss2021.tsv"])
    assert got["path"] == str(home / "inbox" / "neiss2021.tsv") and got["bytes"] == 4
    started = time.monotonic()
    with pytest.raises(UserError, match="HTTP 404"):
        fetch(Home.resolve(home), [f"{base}/missing.tsv"])
    assert time.monotonic() - started < 20  # Prefect's retries (30 s apart) are for broken transfers only


def test_rebuild_fetches_the_configured_sources_first(fake_core, home, file_server):
    from flows.rebuild_flow import rebuild_flow

    served, base = file_server
    (served / "export_2024.csv").write_text("a,b\n1,2\n3,4\n5,6\n")
    url = f"{base}/export_2024.csv"
    (home / "homerisk.toml").write_text(f'[rebuild]\nsources = ["{url}"]\n'
                                        '[rebuild.profiles]\n"export_*.csv" = "nite"\n')
    first = rebuild_flow(home=str(home))
    assert [f["path"] for f in first["fetched"]] == [str(home / "inbox" / "export_2024.csv")]
    assert [(b["profile"], b["rows_loaded"]) for b in first["batches"]] == [("nite", 3)]
    assert first["published"] is True
    again = rebuild_flow(home=str(home))
    assert again["fetched"][0]["skipped"] is True and again["published"] is False
