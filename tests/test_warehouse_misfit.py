"""A file that does not fit its profile is refused and recorded nowhere; a batch can be dropped."""
from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from flows.cli import cli
from tests.warehouse_helpers import identity_holds, neiss_row, query, snapshot, write_rows
from warehouse import batches as batches_module
from warehouse.batches import drop_batch
from warehouse.errors import UserError
from warehouse.ingest import ingest_files

LABELS = ("KNIVES, NOT ELSEWHERE CLASSIFIED", "STAIRS OR STEPS", "0")


def decoded_row(case, products=LABELS, **kw):
    """A NEISS record as the decoded samples have it: labels, ISO dates."""
    return neiss_row(case, date="2019-01-15", diagnosis="LACERATION", products=products, **kw)


@pytest.fixture
def db(tmp_path):
    return tmp_path / "home" / "warehouse.duckdb"


@pytest.fixture
def loaded(tmp_path, db):
    """A warehouse that already holds one batch, to see that a refusal leaves it exactly as it was."""
    ingest_files(db, [write_rows(tmp_path / "earlier.csv", [neiss_row("900"), neiss_row("901")])], "neiss")
    return snapshot(db)


def test_decoded_file_with_yearly_profile_is_refused_then_loads(tmp_path, db, loaded):
    path = write_rows(tmp_path / "decoded.csv", [decoded_row(str(i)) for i in range(1, 6)])
    with pytest.raises(UserError) as err:
        ingest_files(db, [path], "neiss")
    message = str(err.value)
    assert message.startswith(f"File {path} does not fit profile 'neiss'") and "--profile neiss-decoded" in message
    assert "all 5 data rows were rejected" in message and "is not a number" in message
    assert snapshot(db) == loaded                                     # nothing recorded
    [batch] = ingest_files(db, [path], "neiss-decoded")               # so the right profile loads it next
    assert batch["skipped"] is False and batch["rows_loaded"] == 5 and identity_holds(batch)


def test_yearly_file_with_decoded_profile_is_refused_then_loads(tmp_path, db, loaded):
    rows = [neiss_row(str(i), products=("1807", "464", "0")) for i in range(1, 20)]
    rows.append(neiss_row("20", products=("KNIFE", "0", "0")))        # one stray label does not hide the misfit
    path = write_rows(tmp_path / "neiss2019.csv", rows)
    with pytest.raises(UserError, match=r"does not fit profile 'neiss-decoded': 38 of its 39 product names are "
                                        r"numbers .*try --profile neiss\.$"):
        ingest_files(db, [path], "neiss-decoded")
    assert snapshot(db) == loaded
    [batch] = ingest_files(db, [path], "neiss")
    assert (batch["rows_loaded"], batch["rows_rejected"]) == (19, 1)
    assert query(db, "select count(*) from report_products where product_name = '1807'")[0][0] == 0


def test_a_few_bad_rows_still_load(tmp_path, db):
    rows = [neiss_row("1"), neiss_row("2"), neiss_row("3", products=("KNIFE", "0", "0")), neiss_row("", narrative="X")]
    [batch] = ingest_files(db, [write_rows(tmp_path / "a.csv", rows)], "neiss")
    assert (batch["rows_loaded"], batch["rows_rejected"]) == (2, 2)


def test_file_of_only_duplicates_is_not_a_misfit(tmp_path, db):
    ingest_files(db, [write_rows(tmp_path / "a.csv", [neiss_row("1")])], "neiss")
    [batch] = ingest_files(db, [write_rows(tmp_path / "b.csv", [neiss_row("1"), neiss_row("1", narrative="AGAIN")])], "neiss")
    assert (batch["rows_loaded"], batch["rows_duplicate"], batch["skipped"]) == (0, 2, False)


def test_profile_without_a_sibling_suggests_checking_it(tmp_path, db):
    header = ["管理番号", "品名", "品目", "被害の種類", "事故通知内容", "事故原因", "事故原因区分", "再発防止措置"]
    path = tmp_path / "nite.csv"
    path.write_bytes(("\n".join([",".join(header), "1,123,456,火災,x,x,x,x"]) + "\n").encode("cp932"))
    try:
        ingest_files(db, [path], "nite")
    except UserError as err:                                   # numeric product names: refused, no sibling profile
        assert "does not fit profile 'nite'" in str(err) and "--profile my.toml" in str(err)
    else:
        raise AssertionError("numeric NITE product names must be refused")


def test_reingest_with_another_profile_points_to_drop_batch(tmp_path, db):
    rows = [neiss_row("1"), neiss_row("2", products=("BOX", "0", "0"))]   # half fits either way
    path = write_rows(tmp_path / "mixed.csv", rows)
    first = ingest_files(db, [path], "neiss")[0]
    again = ingest_files(db, [path], "neiss-decoded")[0]
    assert again["skipped"] is True and f"--drop-batch {first['batch_id']}" in again["message"]
    assert "with profile 'neiss'" in again["message"]
    assert query(db, "select count(*) from reports")[0][0] == 1        # nothing loaded twice


def test_drop_batch_removes_everything_of_that_batch_only(tmp_path, db):
    a = write_rows(tmp_path / "a.csv", [neiss_row("1", narrative="PT FELL"), neiss_row("2", date="99/99/2019")])
    ingest_files(db, [write_rows(tmp_path / "b.csv", [neiss_row("5", narrative="PT FELL")])], "neiss")
    only_b = snapshot(db)
    [batch] = ingest_files(db, [a], "neiss")
    assert query(db, "select count(*) from quarantine")[0][0] == 1
    dropped = drop_batch(db, batch["batch_id"])
    assert dropped["file"] == str(a) and dropped["removed"] == {
        "reports": 1, "report_products": 1, "report_types": 1, "quarantine": 1}
    assert snapshot(db) == only_b
    [again] = ingest_files(db, [a], "neiss")                           # the file can be loaded again
    assert again["skipped"] is False and again["rows_loaded"] == 1


def test_drop_batch_is_one_transaction(tmp_path, db, monkeypatch):
    [batch] = ingest_files(db, [write_rows(tmp_path / "a.csv", [neiss_row("1", narrative="PT FELL")])], "neiss")
    before = snapshot(db)
    real = batches_module.read_sql
    monkeypatch.setattr(batches_module, "read_sql",
                        lambda name: real(name) + "\nselect no_such_column from batches;" if name.endswith("drop_batch.sql")
                        else real(name))
    with pytest.raises(Exception):
        drop_batch(db, batch["batch_id"])
    assert snapshot(db) == before


def test_drop_unknown_batch_or_missing_warehouse(tmp_path, db):
    with pytest.raises(UserError, match="no warehouse"):
        drop_batch(db, 1)
    ingest_files(db, [write_rows(tmp_path / "a.csv", [neiss_row("1")])], "neiss")
    with pytest.raises(UserError, match="has no batch 7"):
        drop_batch(db, 7)


def run(*args):
    return CliRunner().invoke(cli, [*map(str, args)], catch_exceptions=False)


def test_cli_refuses_a_misfit_and_drops_a_batch(tmp_path):
    home = tmp_path / "home"
    path = write_rows(tmp_path / "decoded.csv", [decoded_row("1"), decoded_row("2")])
    wrong = run("ingest", path, "--profile", "neiss", "--home", home, "--json")
    assert wrong.exit_code == 1 and wrong.stdout == "" and "--profile neiss-decoded" in wrong.stderr
    right = run("ingest", path, "--profile", "neiss-decoded", "--home", home, "--json")
    assert right.exit_code == 0 and json.loads(right.stdout)["batches"][0]["rows_loaded"] == 2
    dropped = run("ingest", "--drop-batch", "1", "--home", home, "--json")
    assert dropped.exit_code == 0, dropped.output
    assert json.loads(dropped.stdout)["removed"]["reports"] == 2
    human = run("ingest", "--drop-batch", "1", "--home", home)
    assert human.exit_code == 1 and "has no batch 1" in human.stderr
    for args, needle in [(("--drop-batch", "1", path), "takes no FILE"), ((path,), "--profile"), ((), "FILE")]:
        result = run("ingest", *args, "--home", home)
        assert result.exit_code == 1 and needle in result.stderr and "Traceback" not in result.output


def test_real_decoded_sample_with_yearly_profile_is_refused(tmp_path, neiss_100):
    db = tmp_path / "w.duckdb"
    with pytest.raises(UserError, match=r"all 100 data rows were rejected .*try --profile neiss-decoded"):
        ingest_files(db, [neiss_100], "neiss")
    assert not db.exists()
    assert ingest_files(db, [neiss_100], "neiss-decoded")[0]["rows_loaded"] == 100
