"""Store integrity (issue 17): damaged manifests, what `latest` means, non-finite results, repair,
edited manifests, and a publish that readers see all at once or not at all."""
from __future__ import annotations

import json
import os

import duckdb
import pyarrow as pa
import pytest

from priors.build import build_priors
from priors.store import PriorStore, publish
from test_priors_store import VOCAB, reports
from priors_fakes import make_warehouse, write_vocabulary
from warehouse.batches import drop_batch
from warehouse.errors import UserError


@pytest.fixture
def setup(tmp_path):
    db = tmp_path / "warehouse.duckdb"
    make_warehouse(db, reports())
    return db, tmp_path / "priors", write_vocabulary(tmp_path / "vocab.csv", VOCAB)


@pytest.mark.parametrize("content", ["{ broken", "[1, 2]", "{}", '{"version": "x"}'])
def test_a_damaged_manifest_is_listed_refused_and_repaired_by_a_rebuild(setup, content):
    db, priors, vocab = setup
    old = build_priors(db, priors, vocabulary=vocab)["version"]
    new = build_priors(db, priors, vocabulary=vocab, k=2.0)["version"]
    path = priors / "manifests" / f"{new}.json"
    path.unlink()                              # (a hard link: writing in place would also change the .damaged copy)
    path.write_text(content)
    store = PriorStore(priors)
    listed = store.list()
    assert [v["version"] for v in listed] == [old, new] and "damaged" in listed[1]["problem"]
    for call in (lambda: store.resolve("latest"), lambda: store.load("latest"), lambda: store.manifest(new),
                 lambda: store.load(new)):
        with pytest.raises(UserError, match=f"Prior version {new} is damaged.*homerisk priors build"):
            call()                             # never silently the older version
    assert store.verify(new)["ok"] is False
    again = build_priors(db, priors, vocabulary=vocab, k=2.0)
    assert again["version"] == new and again["published"] and again["repaired"]
    assert store.verify(new)["ok"] and store.resolve("latest") == new
    assert list((priors / ".damaged").glob(f"{new}-*/manifests/{new}.json"))


def test_latest_without_a_record_refuses_to_skip_a_damaged_version(setup):
    db, priors, vocab = setup
    build_priors(db, priors, vocabulary=vocab)
    new = build_priors(db, priors, vocabulary=vocab, k=2.0)["version"]
    (priors / "latest.json").unlink()          # a store from before latest.json
    assert PriorStore(priors).resolve("latest") == new
    (priors / "manifests" / f"{new}.json").unlink()
    (priors / "manifests" / f"{new}.json").write_text("[1, 2]")
    with pytest.raises(UserError, match="Cannot tell which prior version is 'latest'"):
        PriorStore(priors).resolve("latest")


def test_latest_is_the_last_build_of_this_warehouse_state(setup, tmp_path):
    db, priors, vocab = setup
    v1 = build_priors(db, priors, vocabulary=vocab)["version"]
    second = make_warehouse(db, reports(20), file="second.csv", append=True)
    v2 = build_priors(db, priors, vocabulary=vocab)["version"]
    assert v2 != v1 and PriorStore(priors).resolve("latest") == v2
    drop_batch(db, second)
    again = build_priors(db, priors, vocabulary=vocab)
    assert again["version"] == v1 and again["published"] is False
    assert PriorStore(priors).resolve("latest") == v1      # not v2, which holds the dropped batch
    assert [v["version"] for v in PriorStore(priors).list()] == [v2, v1]   # list stays by creation time


def test_non_finite_results_are_refused(setup):
    db, priors, vocab = setup
    with pytest.raises(UserError, match="--k 1e\\+308 is too large"):
        build_priors(db, priors, vocabulary=vocab, k=1e308)
    manifest = {"version": "vbad", "params": {"k": 1.0, "types": ["cut"]}, "smoothing": {}, "inputs": [],
                "reports": 1, "vocabulary": {"sha256": "a" * 64}, "code_version": "t"}
    objects = pa.table({"object": ["knife"], "accident_type": ["cut"], "count": [1], "total": [1], "share": [1.0],
                        "risk_raw": [1.0], "risk": [float("nan")], "excluded": [False], "exclusion_reason": [None]})
    pairs = pa.table({"object_a": ["a"], "object_b": ["b"], "accident_type": ["cut"], "count": [1], "total": [1],
                      "phi": [0.5]})
    with pytest.raises(UserError, match="non-finite risk .* nothing was published"):
        publish(priors, manifest, {"object_risk": objects, "pair_risk": pairs}, b"v")
    assert PriorStore(priors).list() == []


def test_a_deleted_table_file_is_republished_by_the_same_build(setup):
    db, priors, vocab = setup
    first = build_priors(db, priors, vocabulary=vocab)
    v = first["version"]
    (priors / "object_risk" / f"version={v}" / "data.parquet").unlink()
    with pytest.raises(UserError, match="lacks its file.*homerisk priors build"):
        PriorStore(priors).load(v)
    again = build_priors(db, priors, vocabulary=vocab)
    assert again["published"] and any("data.parquet is missing" in p for p in again["repaired"])
    assert PriorStore(priors).verify(v)["ok"] and len(PriorStore(priors).load(v).object_risk) == 15


@pytest.mark.parametrize("edit", [lambda m: m["params"].update(k=99), lambda m: m.update(reports=1),
                                  lambda m: m["inputs"][0].update(rows_loaded=7), lambda m: m.update(created_at="2000-01-01T00:00:00Z")])
def test_an_edited_manifest_fails_verify(setup, edit):
    db, priors, vocab = setup
    v = build_priors(db, priors, vocabulary=vocab)["version"]
    path = priors / "manifests" / f"{v}.json"
    manifest = json.loads(path.read_text())
    edit(manifest)
    path.unlink()
    path.write_text(json.dumps(manifest))
    out = PriorStore(priors).verify(v)
    assert not out["ok"] and any("does not match what" in p and "manifest_sha256" in p for p in out["problems"])


def test_readers_see_a_publish_at_once(setup):
    """The public folders are links into one generation; publishing renames one link."""
    db, priors, vocab = setup
    a = build_priors(db, priors, vocabulary=vocab)["version"]
    live = os.readlink(priors / ".live")
    b = build_priors(db, priors, vocabulary=vocab, k=2.0)["version"]
    assert os.readlink(priors / ".live") != live
    build_priors(db, priors, vocabulary=vocab, k=2.0)                # nothing new: tidies the previous generation
    assert not (priors / live).exists() and len(list((priors / ".generations").iterdir())) == 1
    for name in ("object_risk", "pair_risk", "manifests"):
        assert os.readlink(priors / name) == f".live/{name}"
    glob = str(priors / "object_risk" / "*" / "*.parquet")
    got = duckdb.sql(f"select distinct version from read_parquet('{glob}', hive_partitioning = true)").fetchall()
    assert sorted(v for (v,) in got) == sorted([a, b])
    # a store of the old layout (real folders) becomes links on its next publish, keeping its versions
    for name in ("object_risk", "pair_risk", "manifests"):
        target = priors / name
        real = priors / ".live" / name
        os.unlink(target)
        os.rename(real, target)
    os.unlink(priors / ".live")
    c = build_priors(db, priors, vocabulary=vocab, k=3.0)["version"]
    assert os.path.islink(priors / "object_risk")
    assert {v["version"] for v in PriorStore(priors).list()} == {a, b, c}
    assert all(PriorStore(priors).verify(v)["ok"] for v in (a, b, c))


def test_more_folds_than_reports_is_refused(setup):
    from priors.evaluate import evaluate_priors

    db, _, vocab = setup
    with pytest.raises(UserError, match="--folds 100000 is more than the 60 reports"):
        evaluate_priors(db, folds=100000, vocabulary=vocab)


def test_readers_during_publishes_see_only_whole_versions(setup):
    """While builds publish, every version a glob reader sees has its manifest, and none vanishes."""
    import threading

    db, priors, vocab = setup
    build_priors(db, priors, vocabulary=vocab)
    errors: list[BaseException] = []

    def publisher():
        try:
            for k in (2.0, 3.0, 4.0, 5.0, 6.0):
                build_priors(db, priors, vocabulary=vocab, k=k)
        except BaseException as err:      # reported below
            errors.append(err)

    thread = threading.Thread(target=publisher)
    thread.start()
    glob = str(priors / "object_risk" / "*" / "*.parquet")
    seen_before: set[str] = set()
    reads = 0
    while thread.is_alive() or reads < 5:
        seen = {v for (v,) in duckdb.sql(f"select distinct version from read_parquet('{glob}', "
                                         "hive_partitioning = true)").fetchall()}
        assert all((priors / "manifests" / f"{v}.json").exists() for v in seen)
        listed = {v["version"] for v in PriorStore(priors).list()}
        assert seen_before <= listed and seen <= listed
        seen_before = listed
        reads += 1
    thread.join()
    assert not errors and len(PriorStore(priors).list()) == 6 and reads >= 5


def test_the_cli_lists_a_damaged_version_with_a_warning_and_refuses_it_in_one_sentence(setup, tmp_path):
    from click.testing import CliRunner

    from flows.cli import cli

    db, _, vocab = setup
    home = tmp_path / "home"
    priors = home / "priors"
    old = build_priors(db, priors, vocabulary=vocab)["version"]
    new = build_priors(db, priors, vocabulary=vocab, k=2.0)["version"]
    (priors / "manifests" / f"{new}.json").unlink()
    (priors / "manifests" / f"{new}.json").write_text("{ broken")
    listed = CliRunner().invoke(cli, ["priors", "list", "--home", str(home), "--json"], catch_exceptions=False)
    assert listed.exit_code == 0 and f"warning: Prior version {new} is damaged" in listed.stderr
    versions = json.loads(listed.stdout)["versions"]
    assert [v["version"] for v in versions] == [old, new] and versions[1]["problem"]
    assert "DAMAGED" in CliRunner().invoke(cli, ["priors", "list", "--home", str(home)]).stdout
    for args in (["show", "latest"], ["show", new], ["verify", "latest"]):
        out = CliRunner().invoke(cli, ["priors", *args, "--home", str(home)], catch_exceptions=False)
        assert out.exit_code == 1 and "Traceback" not in out.output
        assert out.stderr.count("\n") == 1 and f"Prior version {new} is damaged" in out.stderr
