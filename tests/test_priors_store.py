"""The versioned store: layout, plain readers, immutability, atomic publish, concurrency, verify, reader."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import duckdb
import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from priors.build import build_priors
from priors.store import PriorStore, read_key_metadata
from priors_fakes import make_warehouse, write_vocabulary
from warehouse.errors import UserError

ROOT = Path(__file__).resolve().parent.parent
VOCAB = [("towel", "product_code", "666"), ("stove", "product_code", "279"), ("knife", "product_code", "464"),
         ("ladder", "product_code", "618"), ("rug", "product_code", "676")]


def reports(n: int = 60) -> list[dict]:
    out = []
    for i in range(n):
        products = [[464], [666, 279], [618, 676], [666, 279, 464]][i % 4]
        types = [["cut"], ["fire"], ["fall"], ["fire", "cut"]][i % 4] if i % 5 else []
        out.append({"id": f"r{i}", "products": products, "types": types})
    return out


@pytest.fixture
def setup(tmp_path):
    db = tmp_path / "warehouse.duckdb"
    make_warehouse(db, reports())
    vocab = write_vocabulary(tmp_path / "vocab.csv", VOCAB)
    return db, tmp_path / "priors", vocab


def test_layout_columns_manifest_and_metadata(setup):
    db, priors, vocab = setup
    out = build_priors(db, priors, vocabulary=vocab)
    v = out["version"]
    assert out["published"] and out["objects"] == 5 and out["pairs"] == 4
    obj = priors / "object_risk" / f"version={v}" / "data.parquet"
    pair = priors / "pair_risk" / f"version={v}" / "data.parquet"
    manifest = json.loads((priors / "manifests" / f"{v}.json").read_text())
    assert {"version", "created_at", "params", "inputs", "vocabulary", "tables", "code_version"} <= set(manifest)
    assert manifest["created_at"].endswith("Z")
    assert manifest["params"] == {"k": 1.0, "min_share": 0.0005, "types": ["cut", "fire", "fall"],
                                  "smoothing": "laplace", "pair_smoothing": "laplace",
                                  "populations": [{"name": "all", "locations": None, "age_min": None, "age_max": None,
                                                   "sexes": None}]}
    assert manifest["inputs"][0]["rows_loaded"] == 60 and len(manifest["inputs"][0]["sha256"]) == 64
    assert manifest["tables"]["object_risk"] == {"path": f"object_risk/version={v}/data.parquet",
                                                 "sha256": manifest["tables"]["object_risk"]["sha256"], "rows": 15}
    schema = pq.read_schema(obj)
    national = ["population", "national_estimate", "national_estimate_cv", "national_total", "national_total_cv",
                "share_weighted", "share_weighted_se", "unstable", "unstable_reason"]
    assert schema.names == ["object", "accident_type", "count", "total", "share", "risk_raw", "risk", "excluded",
                            "exclusion_reason"] + national
    assert [str(t) for t in schema.types] == ["string", "string", "int64", "int64", "double", "double", "double", "bool",
                                              "string", "string"] + ["double"] * 6 + ["bool", "string"]
    assert pq.read_schema(pair).names == ["object_a", "object_b", "accident_type", "count", "total", "phi"] + national
    meta = read_key_metadata(obj)
    assert meta["version"] == v and meta["table"] == "object_risk"
    assert json.loads(meta["params"])["k"] == 1.0 and meta["vocabulary_sha256"] == manifest["vocabulary"]["sha256"]
    assert (priors / "vocabularies" / f"{manifest['vocabulary']['sha256']}.csv").read_bytes() == vocab.read_bytes()
    frame = pq.read_table(pair).to_pandas()
    assert (frame["object_a"] < frame["object_b"]).all()


def test_plain_duckdb_pandas_and_arrow_read_every_version(setup):
    db, priors, vocab = setup
    a = build_priors(db, priors, vocabulary=vocab)["version"]
    b = build_priors(db, priors, vocabulary=vocab, k=2.0)["version"]
    con = duckdb.connect(config={"autoinstall_known_extensions": False})
    glob = str(priors / "object_risk" / "*" / "*.parquet")
    got = con.execute(f"select version, count(*) from read_parquet('{glob}', hive_partitioning = true) "
                      "where object = 'knife' group by version order by version").fetchall()
    assert sorted(got) == sorted([(a, 3), (b, 3)])
    types = dict(con.execute(f"select column_name, column_type from (describe select * from read_parquet('{glob}', hive_partitioning = true))").fetchall())
    assert types["version"] == "VARCHAR" and types["count"] == "BIGINT"
    frame = pd.read_parquet(priors / "object_risk")          # pandas/pyarrow hive discovery
    assert set(frame["version"].astype(str)) == {a, b}
    import pyarrow.dataset as ds
    table = ds.dataset(priors / "pair_risk", format="parquet", partitioning="hive").to_table()
    assert set(table.column("version").to_pylist()) == {a, b}


def test_same_build_publishes_once_and_never_rewrites(setup):
    db, priors, vocab = setup
    first = build_priors(db, priors, vocabulary=vocab)
    files = sorted(p for p in priors.rglob("*") if p.is_file() and ".publish.lock" not in p.name)
    before = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in files}
    again = build_priors(db, priors, vocabulary=vocab)
    assert again["version"] == first["version"] and again["published"] is False
    assert {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in files} == before
    other = build_priors(db, priors, vocabulary=vocab, min_share=0.2)
    assert other["version"] != first["version"] and other["published"]


def test_list_latest_show_and_diff(setup):
    db, priors, vocab = setup
    a = build_priors(db, priors, vocabulary=vocab)["version"]
    b = build_priors(db, priors, vocabulary=vocab, k=3.0)["version"]
    store = PriorStore(priors)
    assert [v["version"] for v in store.list()] == [b, a]
    assert store.resolve("latest") == b
    with pytest.raises(UserError, match="No prior version 'nope'"):
        store.resolve("nope")
    d = store.diff(a, b)
    assert d["params"] == {"k": {"a": 1.0, "b": 3.0}}
    changed = {(r["table"], r.get("object"), r["accident_type"]): r for r in d["changed"]}
    knife = changed[("object_risk", "knife", "cut")]
    assert knife["a"]["risk"] == pytest.approx(store.load(a).risk("knife", "cut"))
    assert knife["b"]["risk"] == pytest.approx(store.load(b).risk("knife", "cut"))
    assert store.diff(a, a)["changed"] == []
    with pytest.raises(UserError, match="No prior version"):
        PriorStore(priors / "empty").resolve("latest")


def test_verify_names_tampered_files(setup):
    db, priors, vocab = setup
    v = build_priors(db, priors, vocabulary=vocab)["version"]
    store = PriorStore(priors)
    assert store.verify(v) == {"version": v, "ok": True, "problems": []}
    path = priors / "pair_risk" / f"version={v}" / "data.parquet"
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    out = store.verify(v)
    assert not out["ok"] and len(out["problems"]) == 1 and f"pair_risk/version={v}/data.parquet has sha256" in out["problems"][0]
    with pytest.raises(UserError, match="does not match its manifest"):
        store.load(v)
    (priors / "object_risk" / f"version={v}" / "stray.parquet").write_bytes(b"x")
    assert any("unexpected file" in p for p in store.verify(v)["problems"])
    (priors / "object_risk" / f"version={v}" / "data.parquet").unlink()
    assert any(p.endswith("data.parquet is missing") for p in store.verify(v)["problems"])


def test_reader_api_is_vectorised_and_consistent(setup):
    db, priors, vocab = setup
    prior = PriorStore(priors).load(build_priors(db, priors, vocabulary=vocab, min_share=0.0)["version"])
    labels = ["knife", "towel", "stove", "sofa", "towel"]
    m = prior.risk_matrix(labels)
    assert m.shape == (5, 3) and np.isnan(m[3]).all()
    assert m[0, 0] == pytest.approx(prior.risk("knife", "cut"))
    t = prior.phi_tensor(labels)
    assert t.shape == (3, 5, 5) and np.allclose(t, t.transpose(0, 2, 1))
    for i, a in enumerate(labels):
        for j, b in enumerate(labels):
            for ti, ty in enumerate(prior.types):
                expected = prior.missing_phi(ty) if (a == b or "sofa" in (a, b)) else prior.phi(a, b, ty)
                assert t[ti, i, j] == pytest.approx(expected)
    assert prior.phi("knife", "ladder", "cut") == prior.missing_phi("cut") == pytest.approx(1 / 3)
    assert prior.phi("stove", "towel", "fire") != prior.missing_phi("fire")
    with pytest.raises(UserError, match="not in prior version"):
        prior.risk("knife", "poison")


PUBLISHER = textwrap.dedent("""
    import os, sys, time
    sys.path.insert(0, {root!r})
    import priors.store as store
    step = os.environ["KILL_AT"]
    real_rename, real_write = os.rename, store.pq.write_table
    def pause(tag):
        print(tag, flush=True); time.sleep(60)
    def rename(a, b):
        real_rename(a, b)
        if step == "rename":
            pause("RENAMED")
    def write_table(table, where, **kw):
        real_write(table, where, **kw)
        if step == "write":
            pause("WROTE")
    os.rename = rename
    store.pq.write_table = write_table
    from priors.build import build_priors
    print(build_priors(sys.argv[1], sys.argv[2], vocabulary=sys.argv[3]), flush=True)
""")


@pytest.mark.parametrize("kill_at", ["write", "rename"])
def test_a_build_killed_mid_publish_leaves_no_version(setup, tmp_path, kill_at):
    db, priors, vocab = setup
    script = tmp_path / "publisher.py"
    script.write_text(PUBLISHER.format(root=str(ROOT)))
    proc = subprocess.Popen([sys.executable, str(script), str(db), str(priors), str(vocab)], stdout=subprocess.PIPE,
                            text=True, env=dict(os.environ, KILL_AT=kill_at), cwd=ROOT)
    try:
        line = proc.stdout.readline().strip()
        assert line in ("WROTE", "RENAMED"), line
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    store = PriorStore(priors)
    assert store.list() == []                                       # no manifest, no version
    for f in priors.rglob("*.parquet"):                              # anything on disk is a whole file
        pq.read_table(f)
    other = build_priors(db, priors, vocabulary=vocab, k=2.0)       # any next publish clears the leftovers
    for table in ("object_risk", "pair_risk"):
        assert sorted(p.name for p in (priors / table).iterdir()) == [f"version={other['version']}"]
    assert not (priors / ".staging").exists()
    out = build_priors(db, priors, vocabulary=vocab)                 # and the killed build completes cleanly
    assert out["published"] and store.verify(out["version"])["ok"]
    assert [v["version"] for v in store.list()] == [out["version"], other["version"]]


def test_two_builds_at_once_publish_once(setup, tmp_path):
    db, priors, vocab = setup
    code = (f"import sys, json; sys.path.insert(0, {str(ROOT)!r}); from priors.build import build_priors; "
            f"print(json.dumps(build_priors({str(db)!r}, {str(priors)!r}, vocabulary={str(vocab)!r})))")
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
             for _ in range(2)]
    outs = []
    for p in procs:
        stdout, stderr = p.communicate(timeout=120)
        assert p.returncode == 0, stderr
        outs.append(json.loads(stdout.strip().splitlines()[-1]))
    assert outs[0]["version"] == outs[1]["version"]
    assert sorted(o["published"] for o in outs) == [False, True]
    assert PriorStore(priors).verify(outs[0]["version"])["ok"]


def test_diff_keeps_int64_counts_and_nulls_for_absent_rows(setup, tmp_path):
    """An outer merge must not turn counts into floats: both sides keep ints, absent values are None."""
    db, priors, vocab = setup
    a = build_priors(db, priors, vocabulary=vocab, min_share=0.0)["version"]
    more = write_vocabulary(tmp_path / "more.csv", VOCAB + [("bed", "product_code", "4076")])
    b = build_priors(db, priors, vocabulary=more, min_share=0.0, k=2.0)["version"]
    d = PriorStore(priors).diff(a, b)
    assert {(r["table"], r["object"]) for r in d["added"]} == {("object_risk", "bed")} and d["removed"] == []
    assert d["changed"]
    for row in d["changed"]:
        for side in ("a", "b"):
            assert type(row[side]["count"]) is int and type(row[side]["total"]) is int, row
            value = "risk" if row["table"] == "object_risk" else "phi"
            assert type(row[side][value]) is float
            if row["table"] == "object_risk":
                assert type(row[side]["excluded"]) is bool
    json.dumps(d)   # plain JSON types only


def test_store_hashes_files_with_the_warehouse_helper():
    import priors.store
    import warehouse.files

    assert priors.store.sha256_file is warehouse.files.sha256_file
