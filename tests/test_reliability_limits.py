"""Issue 27 item 15: refusals that leaked internals now name the problem and its limit, in one line.
Each attack is replayed: 10,000 populations, ``--resolution 1e308``, nested JSON and TOML, a warehouse
with flipped blocks (``latest.json`` as a folder is in test_reliability_refusals)."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from flows.cli import cli
from flows.cli.common import describe_error
from priors.populations import MAX_POPULATIONS, load_populations
from test_navigation_cli import run_home  # noqa: F401 (fixture)
from priors_fakes import make_warehouse, write_vocabulary
from warehouse.errors import UserError
from warehouse.home import Home

NESTED = "[" * 100_000 + "]" * 100_000


def one_line(result):
    assert result.exit_code == 1 and result.stderr.count("\n") == 1, result.output
    assert "Traceback" not in result.output and "Unexpected error" not in result.stderr
    return result.stderr


def test_ten_thousand_populations_are_refused_naming_the_limit(tmp_path):
    path = tmp_path / "many.toml"
    path.write_text("".join(f'[[population]]\nname = "p{i}"\nage_min = {i % 90}\n\n' for i in range(10_000)))
    with pytest.raises(UserError, match=f"declares 10,000 populations, more than the {MAX_POPULATIONS} one build may hold"):
        load_populations(file=path)
    home = tmp_path / "home"
    home.mkdir()
    make_warehouse(home / "warehouse.duckdb", [{"id": "a", "products": [464], "types": ["cut"]}])
    message = one_line(CliRunner().invoke(cli, ["priors", "build", "--populations", str(path), "--home", str(home)]))
    assert "more than the 64 one build may hold" in message and "Parser Error" not in message


def test_a_costmap_resolution_of_1e308_is_refused_naming_the_range(run_home, tmp_path):
    home, _ = run_home
    for value in ("1e308", "1e-300", "11"):
        message = one_line(CliRunner().invoke(cli, ["export", "costmap", "--run", "latest", "--resolution", value,
                                                    "--out", str(tmp_path / "out"), "--home", str(home)]))
        assert "must be a positive number of metres per cell, from 0.001 to 10" in message and "Overflow" not in message
    message = one_line(CliRunner().invoke(cli, ["export", "costmap", "--run", "latest", "--max-height", "1e308",
                                                "--out", str(tmp_path / "out"), "--home", str(home)]))
    assert "at most 20" in message


@pytest.mark.parametrize("kind", ["scene json", "thresholds", "annotations", "profile", "populations", "settings"])
def test_nested_json_or_toml_is_one_sentence_naming_the_file(tmp_path, kind):
    home = tmp_path / "home"
    home.mkdir()
    toml = f"x = {NESTED}\n"
    if kind == "thresholds":
        from evaluation_fakes import FAKE_REPORTS, publish_fake_prior
        publish_fake_prior(home / "priors", FAKE_REPORTS)
    if kind == "scene json":                       # the core loader: the CLI's score goes through a flow first
        from estimator.scene_json import read_scene_json
        path = tmp_path / "scenes.json"
        path.write_text(NESTED)
        with pytest.raises(UserError, match="Scene JSON .*scenes.json nests arrays or objects too deeply to read"):
            read_scene_json(path)
        return
    elif kind == "thresholds":
        path = tmp_path / "thresholds.json"
        path.write_text(NESTED)
        (tmp_path / "s.json").write_text(json.dumps({"scenes": [{"scene_id": "a", "width": 4, "height": 4, "objects": []}]}))
        args = ["score", str(tmp_path / "s.json"), "--prior", "latest", "--thresholds", str(path)]
    elif kind == "annotations":
        from annotation_fakes import write_run_of, write_scene_json
        run_dir = write_run_of(write_scene_json(tmp_path / "scenes"), home / "scores")
        path = tmp_path / "a.jsonl"
        path.write_text(NESTED + "\n")
        args = ["evaluate", "--run", str(run_dir), "--annotations", str(path)]
    elif kind == "profile":
        path = tmp_path / "p.toml"
        path.write_text(toml)
        (tmp_path / "x.csv").write_text("a,b\n1,2\n")
        args = ["ingest", str(tmp_path / "x.csv"), "--profile", str(path)]
    elif kind == "populations":
        path = tmp_path / "pop.toml"
        path.write_text(toml)
        make_warehouse(home / "warehouse.duckdb", [{"id": "a", "products": [464], "types": ["cut"]}])
        args = ["priors", "build", "--populations", str(path)]
    else:
        from flows.settings import load_settings
        path = home / "homerisk.toml"
        path.write_text(toml)
        with pytest.raises(UserError, match="homerisk.toml nests arrays or tables too deeply to read"):
            load_settings(Home.resolve(str(home)))
        return
    message = one_line(CliRunner().invoke(cli, [*args, "--home", str(home)]))
    assert "too deeply to read" in message and path.name in message and "RecursionError" not in message


def test_any_other_recursion_is_named_as_such():
    assert "deeper than Python's limit" in describe_error(RecursionError("maximum recursion depth exceeded"))


def test_a_warehouse_with_flipped_blocks_says_damaged_and_move_it_aside(tmp_path):
    home = tmp_path / "home"
    home.mkdir()
    db = home / "warehouse.duckdb"
    make_warehouse(db, [{"id": f"r{i}", "products": [464 if i % 2 else 279], "types": ["cut" if i % 3 else "fire"],
                         "narrative": "x" * 50} for i in range(20_000)])
    data = bytearray(db.read_bytes())
    for block in range(12288 + 262144, len(data), 262144):      # every data block after the first metadata block
        data[block + 1000] ^= 0xFF
    db.write_bytes(bytes(data))
    vocab = write_vocabulary(tmp_path / "v.csv", [("knife", "product_code", "464")])
    message = one_line(CliRunner().invoke(cli, ["priors", "build", "--vocabulary", str(vocab), "--home", str(home)]))
    assert f"The warehouse {db} is damaged" in message and "move it aside" in message
    assert "The database query failed" not in message
    assert describe_error(_corrupt(), Home.resolve(str(home))).startswith(f"The warehouse {db} is damaged")


def _corrupt():
    import duckdb
    return duckdb.IOException("Corrupt database file: computed checksum 1 does not match stored checksum 2 in block at location 274432")


@pytest.mark.parametrize("ending", ["\n", "\r\n"])
def test_a_record_over_the_limit_refuses_the_file_naming_its_line_length_and_the_limit(tmp_path, monkeypatch, ending):
    """The 2 GB line whose quotes balance (it was quarantined as "broken quoting", at line 11), at a
    limit of 4 KiB: one sentence with the line, its length and the limit, and nothing loaded."""
    import duckdb

    from tests.warehouse_helpers import neiss_row, write_rows
    from warehouse import ingest

    monkeypatch.setattr(ingest, "MAX_RECORD_BYTES", 4096)
    rows = [neiss_row(str(i + 1)) for i in range(10)]
    fits = neiss_row("50", narrative="Y" * 4000)
    long_line = ",".join(f'"{v}"' if v.startswith("X") else v for v in neiss_row("99", narrative="X" * 5000))
    rows += [fits, long_line, *(neiss_row(str(100 + i)) for i in range(3))]
    path = write_rows(tmp_path / "long.csv", rows, newline=ending)
    db = tmp_path / "home" / "warehouse.duckdb"
    with pytest.raises(UserError) as refused:
        ingest.ingest_files(db, [path], "neiss")
    assert str(refused.value) == (f"File {path}: line 13 is {len(long_line) + len(ending) - 1:,} bytes long; "
                                  f"records are limited to 4,096 bytes (is a quote left open?).")
    if db.exists():
        with duckdb.connect(str(db), read_only=True) as con:
            assert con.execute("select count(*) from batches").fetchone() == (0,)
    del rows[11]                                             # the record of 4,000 bytes and more fits
    [batch] = ingest.ingest_files(db, [write_rows(tmp_path / "fits.csv", rows, newline=ending)], "neiss")
    assert (batch["rows_loaded"], batch["rows_rejected"]) == (14, 0)


def test_the_scan_says_so_as_soon_as_an_unfinished_record_passes_the_limit(tmp_path, monkeypatch):
    """So that the read beside it stops early; the length comes once the record ends."""
    from warehouse import files

    monkeypatch.setattr(files, "CHUNK", 16)
    path = tmp_path / "f.csv"
    path.write_bytes(b"a,b\n1,2\n" + b'3,"' + b"x" * 100 + b'"\n4,5\n')
    events = []
    with pytest.raises(files.RecordTooLong) as err:
        files.scan_records(path, '"', lambda offsets, lines: events.append(("records", len(offsets))),
                           max_record_bytes=40, past_limit=lambda: events.append(("past", None)))
    assert (err.value.line, err.value.length) == (3, 104)
    assert ("past", None) in events and events.count(("past", None)) == 1
    assert sum(n for e, n in events if e == "records") == 1        # line 2 only
    assert files.scan_records(path, '"', lambda o, l: None, max_record_bytes=104) == 3
