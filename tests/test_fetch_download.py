"""warehouse.fetch against a local HTTP server on 127.0.0.1 (drops, 404, 5xx, stalls, ranges)."""
from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest

from warehouse.errors import UserError
from warehouse.fetch import FetchPolicy, fetch_one, resolve_source, target_name

BODY = bytes(range(256)) * 4096  # 1 MiB
FAST = FetchPolicy(attempts=4, backoff_s=0.01, backoff_max_s=0.02, timeout_s=0.5, connect_timeout_s=1.0)


class Server:
    """A tiny file server whose behaviour per path the test scripts (``plan``) and records (``log``)."""

    def __init__(self):
        self.files: dict[str, bytes] = {"/exports/neiss2023.csv": BODY}
        self.plan: list[str] = []  # one behaviour per request, popped in order: drop, stall, 503
        self.ranges = True
        self.etag = '"v1"'
        self.log: list[dict] = []
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, *args):
                pass

            def do_GET(self):
                server.log.append({"path": self.path, "range": self.headers.get("Range"),
                                   "if_none_match": self.headers.get("If-None-Match")})
                body = server.files.get(self.path)
                behaviour = server.plan.pop(0) if server.plan else "ok"
                if body is None:
                    return self._send(404, b"not found")
                if behaviour == "503":
                    return self._send(503, b"busy")
                if self.headers.get("If-None-Match") == server.etag:
                    self.send_response(304)
                    self.send_header("ETag", server.etag)
                    self.send_header("Content-Length", "0")
                    return self.end_headers()
                start = 0
                rng = self.headers.get("Range")
                if rng and server.ranges and self.headers.get("If-Range", server.etag) == server.etag:
                    start = int(rng.split("=")[1].split("-")[0])
                    self.send_response(206)
                    self.send_header("Content-Range", f"bytes {start}-{len(body) - 1}/{len(body)}")
                else:
                    self.send_response(200)
                self.send_header("ETag", server.etag)
                self.send_header("Content-Length", str(len(body) - start))
                self.end_headers()
                chunk = body[start:]
                if behaviour == "drop":  # half the body, then the connection goes away
                    self.wfile.write(chunk[: len(chunk) // 2])
                    self.wfile.flush()
                    self.close_connection = True
                    return
                if behaviour == "stall":  # a quarter, then silence longer than the client's time-out
                    self.wfile.write(chunk[: len(chunk) // 4])
                    self.wfile.flush()
                    time.sleep(1.0)
                    self.close_connection = True
                    return
                self.wfile.write(chunk)

            def _send(self, code, payload):
                self.send_response(code)
                self.send_header("Content-Length", str(len(payload)))
                self.end_headers()
                self.wfile.write(payload)

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}"
        self.thread = threading.Thread(target=self.httpd.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True)

    def gets(self, path="/exports/neiss2023.csv"):
        return [entry for entry in self.log if entry["path"] == path]


@pytest.fixture
def server():
    srv = Server()
    srv.thread.start()
    yield srv
    srv.httpd.shutdown()
    srv.httpd.server_close()


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def test_plain_download_is_checksummed_and_recorded(server, tmp_path):
    out = fetch_one(f"{server.url}/exports/neiss2023.csv", tmp_path, policy=FAST)
    path = Path(out["path"])
    assert path == tmp_path / "neiss2023.csv" and path.read_bytes() == BODY
    assert out["sha256"] == _sha(BODY) and out["bytes"] == len(BODY) and out["skipped"] is False
    record = json.loads((tmp_path / ".fetched.json").read_text())["neiss2023.csv"]
    assert record["sha256"] == _sha(BODY) and record["etag"] == '"v1"'
    assert sorted(p.name for p in tmp_path.iterdir()) == [".fetched.json", ".fetched.json.lock", ".neiss2023.csv.lock",
                                                         "neiss2023.csv"]


def test_dropped_connection_resumes_with_range(server, tmp_path):
    server.plan = ["drop"]
    out = fetch_one(f"{server.url}/exports/neiss2023.csv", tmp_path, policy=FAST, sleep=lambda s: None)
    assert Path(out["path"]).read_bytes() == BODY and out["sha256"] == _sha(BODY)
    first, second = server.gets()
    assert first["range"] is None and second["range"] == f"bytes={len(BODY) // 2}-"
    assert out["attempts"] == 2


def test_server_ignoring_range_restarts_from_zero(server, tmp_path):
    server.plan, server.ranges = ["drop"], False
    out = fetch_one(f"{server.url}/exports/neiss2023.csv", tmp_path, policy=FAST, sleep=lambda s: None)
    assert Path(out["path"]).read_bytes() == BODY and out["sha256"] == _sha(BODY)


def test_interrupted_process_leaves_only_a_part_file_and_the_next_run_resumes(server, tmp_path):
    server.plan = ["drop", "drop"]
    one_try = FetchPolicy(attempts=1, timeout_s=0.5)
    with pytest.raises(UserError, match="run the fetch again to resume"):
        fetch_one(f"{server.url}/exports/neiss2023.csv", tmp_path, policy=one_try)
    assert not (tmp_path / "neiss2023.csv").exists()
    part = tmp_path / ".neiss2023.csv.part"
    assert part.stat().st_size == len(BODY) // 2
    with pytest.raises(UserError):
        fetch_one(f"{server.url}/exports/neiss2023.csv", tmp_path, policy=one_try)
    assert part.stat().st_size == len(BODY) // 2 + len(BODY) // 4  # the second drop came on a resumed range
    out = fetch_one(f"{server.url}/exports/neiss2023.csv", tmp_path, policy=one_try)
    assert Path(out["path"]).read_bytes() == BODY and not part.exists()
    assert [g["range"] for g in server.gets()] == [None, f"bytes={len(BODY) // 2}-", f"bytes={3 * len(BODY) // 4}-"]


def test_same_file_is_skipped_by_its_validator(server, tmp_path):
    url = f"{server.url}/exports/neiss2023.csv"
    fetch_one(url, tmp_path, policy=FAST)
    before = (tmp_path / "neiss2023.csv").stat().st_mtime_ns
    again = fetch_one(url, tmp_path, policy=FAST)
    assert again["skipped"] is True and again["sha256"] == _sha(BODY)
    assert server.gets()[-1]["if_none_match"] == '"v1"'
    assert (tmp_path / "neiss2023.csv").stat().st_mtime_ns == before


def test_same_bytes_without_validator_match_are_skipped_and_new_bytes_replace(server, tmp_path):
    url = f"{server.url}/exports/neiss2023.csv"
    fetch_one(url, tmp_path, policy=FAST)
    server.etag = '"v2"'  # the validator changed but the bytes did not
    assert fetch_one(url, tmp_path, policy=FAST)["skipped"] is True
    server.etag, server.files["/exports/neiss2023.csv"] = '"v3"', BODY[::-1]
    out = fetch_one(url, tmp_path, policy=FAST)
    assert out["skipped"] is False and (tmp_path / "neiss2023.csv").read_bytes() == BODY[::-1]


def test_404_is_a_user_error_at_once(server, tmp_path):
    with pytest.raises(UserError, match="HTTP 404"):
        fetch_one(f"{server.url}/exports/missing.csv", tmp_path, policy=FAST)
    assert len(server.gets("/exports/missing.csv")) == 1  # not retried
    assert not any(tmp_path.iterdir()) or not (tmp_path / "missing.csv").exists()


def test_transient_503_is_retried_with_backoff(server, tmp_path):
    server.plan = ["503", "503"]
    waits = []
    out = fetch_one(f"{server.url}/exports/neiss2023.csv", tmp_path, policy=FAST, sleep=waits.append)
    assert out["attempts"] == 3 and waits == [0.01, 0.02]


def test_stalled_server_times_out_and_resumes(server, tmp_path):
    server.plan = ["stall"]
    started = time.monotonic()
    out = fetch_one(f"{server.url}/exports/neiss2023.csv", tmp_path,
                    policy=FetchPolicy(attempts=3, backoff_s=0.01, timeout_s=0.2), sleep=lambda s: None)
    assert Path(out["path"]).read_bytes() == BODY
    assert server.gets()[1]["range"] == f"bytes={len(BODY) // 4}-"
    assert time.monotonic() - started < 5


def test_unreachable_server_gives_up_with_one_sentence(tmp_path):
    with pytest.raises(UserError, match="failed after 2 attempts"):
        fetch_one("http://127.0.0.1:9/x.csv", tmp_path,
                  policy=FetchPolicy(attempts=2, backoff_s=0.0, timeout_s=0.2, connect_timeout_s=0.2))


def test_neiss_year_resolves_to_the_cpsc_file_and_is_overridable(monkeypatch):
    assert resolve_source("neiss:2023") == \
        "https://www.cpsc.gov/cgibin/NEISSQuery/Data/Archived%20Data/2023/neiss2023.xlsx"
    assert resolve_source("neiss:2019", "http://mirror/{year}.tsv") == "http://mirror/2019.tsv"
    monkeypatch.setenv("HOMERISK_NEISS_URL", "http://env/neiss{year}.tsv")
    assert resolve_source("neiss:2020") == "http://env/neiss2020.tsv"
    assert target_name(resolve_source("neiss:2020")) == "neiss2020.tsv"
    for bad in ("neiss:20x", "ftp://host/x", "file.csv"):
        with pytest.raises(UserError):
            resolve_source(bad)


def test_cli_fetch_json_and_errors(server, tmp_path):
    home = tmp_path / "home"
    cli = [str(Path(sys.executable).with_name("homerisk"))]
    url = f"{server.url}/exports/neiss2023.csv"
    proc = subprocess.run([*cli, "fetch", url, "--home", str(home), "--json"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    payload = json.loads(proc.stdout)
    assert payload["files"][0]["path"] == str(home / "inbox" / "neiss2023.csv")
    assert payload["files"][0]["sha256"] == _sha(BODY) and payload["files"][0]["bytes"] == len(BODY)
    proc = subprocess.run([*cli, "fetch", f"{server.url}/nope.csv", "--home", str(home), "--json"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1 and proc.stdout == "" and "HTTP 404" in proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_two_fetches_of_one_file_at_once_take_turns(server, tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    url = f"{server.url}/exports/neiss2023.csv"
    with ThreadPoolExecutor(2) as pool:
        outs = list(pool.map(lambda _: fetch_one(url, tmp_path, policy=FAST), range(2)))
    assert all(o["sha256"] == _sha(BODY) for o in outs) and sorted(o["skipped"] for o in outs) == [False, True]
    assert (tmp_path / "neiss2023.csv").read_bytes() == BODY
