"""``homerisk ingest``: one JSON object, human output, one-sentence errors with exit 1."""
from __future__ import annotations

import json

from click.testing import CliRunner

from flows.cli import cli
from tests.warehouse_helpers import neiss_row, write_rows


def run(*args):
    return CliRunner().invoke(cli, [*map(str, args)], catch_exceptions=False)


def test_ingest_json_and_reingest(tmp_path):
    path = write_rows(tmp_path / "neiss2019.csv", [neiss_row("1"), neiss_row("2", date="99/99/2019")])
    home = tmp_path / "home"
    result = run("ingest", path, "--profile", "neiss", "--home", home, "--json")
    assert result.exit_code == 0, result.output
    payload = json.loads(result.stdout)
    [batch] = payload["batches"]
    assert {k: batch[k] for k in ("rows_read", "rows_loaded", "rows_rejected", "rows_duplicate")} == {
        "rows_read": 2, "rows_loaded": 1, "rows_rejected": 1, "rows_duplicate": 0}
    assert (home / "warehouse.duckdb").exists()
    again = run("ingest", path, "--profile", "neiss", "--home", home)
    assert again.exit_code == 0 and "skipped" in again.stdout and "already loaded" in again.stdout


def test_human_output(tmp_path):
    path = write_rows(tmp_path / "a.csv", [neiss_row("1")])
    result = run("ingest", path, "--profile", "neiss", "--home", tmp_path / "home")
    assert result.exit_code == 0 and "1 read = 1 loaded + 0 rejected + 0 duplicate" in result.stdout


def test_errors_are_one_sentence(tmp_path):
    empty = tmp_path / "empty.csv"
    empty.write_text("")
    for args, needle in [((empty, "--profile", "neiss"), "is empty"),
                         ((empty, "--profile", "no-such-profile"), "Unknown profile"),
                         ((tmp_path / "missing.csv", "--profile", "neiss"), "does not exist")]:
        result = run("ingest", *args, "--home", tmp_path / "home", "--json")
        assert result.exit_code == 1
        assert needle in result.stderr and "Traceback" not in result.stderr
        assert result.stdout == "" and len(result.stderr.strip().splitlines()) == 1
