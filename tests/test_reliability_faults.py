"""Fault injection (issue 17): ``kill -9`` at each publishing point of every work command, a write
cap (RLIMIT_FSIZE), a read-only home and a damaged warehouse. After every fault the state is whole
(all or nothing, readers see only published data); running the command again completes it, with
nothing lost and no traceback.

The kills use the ``HOMERISK_FAULT`` points of :mod:`warehouse.faults`, in a subprocess that calls
the core (the CLI adds only its Prefect flow around the same calls)."""
from __future__ import annotations

import json
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import duckdb
import pytest

from estimator.run_folders import list_runs
from estimator.runs import read_run
from priors.build import build_priors
from priors.store import PriorStore
from test_priors_store import VOCAB, reports
from priors_fakes import make_warehouse, write_vocabulary
from tests.warehouse_helpers import identity_holds, neiss_row, query, write_rows
from warehouse.errors import UserError
from warehouse.ingest import ingest_files

ROOT = Path(__file__).resolve().parent.parent
WORKER = """
import json, sys
sys.path[:0] = [{root!r}, {tests!r}]
op, a = sys.argv[1], json.loads(sys.argv[2])
if a.get("no_exchange"):
    import warehouse.atomic
    warehouse.atomic.exchange = lambda x, y: False
if op == "ingest":
    from warehouse.ingest import ingest_files
    out = ingest_files(a["db"], a["files"], "neiss")
elif op == "drop":
    from warehouse.batches import drop_batch
    out = drop_batch(a["db"], a["batch"])
elif op == "build":
    from priors.build import build_priors
    out = build_priors(a["db"], a["priors"], vocabulary=a["vocab"], k=a["k"])
elif op == "score":
    from estimator.runs import write_run
    from estimator.scoring import Scorer
    from estimator.sources import load_scenes
    from priors.store import PriorStore
    scorer = Scorer(PriorStore(a["priors"]).load("latest"))
    out = str(write_run(a["scores"], (scorer.score(s) for s in load_scenes(a["source"])),
                        prior_version=scorer.prior.version if hasattr(scorer, "prior") else "latest",
                        params={{}}, source=a["source"]))
elif op == "report":
    from reports.build import write_report
    out = str(write_report(a["priors"], "latest", a["reports"], run_dir=a.get("run")))
elif op == "evaluate":
    from evaluation.evaluate import evaluate_run
    out = evaluate_run(a["run"], a["annotations"])["binary_accuracy"]
print(json.dumps(out, default=str))
"""


def run(op: str, args: dict, fault: str | None = None, preexec=None) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "HOMERISK_FAULT"}
    if fault:
        env["HOMERISK_FAULT"] = fault
    code = WORKER.format(root=str(ROOT), tests=str(ROOT / "tests"))
    return subprocess.run([sys.executable, "-c", code, op, json.dumps(args, default=str)], capture_output=True,
                          text=True, env=env, cwd=ROOT, timeout=300, preexec_fn=preexec)


def killed(proc: subprocess.CompletedProcess) -> None:
    assert proc.returncode == -signal.SIGKILL, (proc.returncode, proc.stderr[-2000:])


def clean(proc: subprocess.CompletedProcess):
    assert proc.returncode == 0 and "Traceback" not in proc.stderr, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def store_is_whole(priors: Path) -> list[str]:
    """Every listed version verifies, and a plain glob reader sees exactly the listed versions."""
    store = PriorStore(priors)
    listed = [v["version"] for v in store.list()]
    assert all(store.verify(v)["ok"] for v in listed)
    seen = set()
    if (priors / "object_risk").is_dir():
        glob = str(priors / "object_risk" / "*" / "*.parquet")
        if any((priors / "object_risk").glob("*/*.parquet")):
            seen = {v for (v,) in duckdb.sql(f"select distinct version from read_parquet('{glob}', "
                                             "hive_partitioning = true)").fetchall()}
    assert seen == set(listed)
    return listed


@pytest.fixture
def csv_file(tmp_path):
    return write_rows(tmp_path / "n.csv", [neiss_row(str(i), narrative=f"PT FELL {i}") for i in range(1, 201)])


@pytest.mark.parametrize("point", ["ingest:commit", "ingest:committed"])
def test_kill_during_ingest(tmp_path, csv_file, point):
    db = tmp_path / "home" / "warehouse.duckdb"
    killed(run("ingest", {"db": db, "files": [csv_file]}, point))
    batches = query(db, "select rows_loaded from batches") if db.exists() else []
    assert batches in ([], [(200,)])                              # all or nothing
    [out] = clean(run("ingest", {"db": db, "files": [csv_file]}))
    assert out["skipped"] is (point == "ingest:committed") and identity_holds(out)
    assert query(db, "select count(*) from reports") == [(200,)]   # nothing lost, nothing twice


def test_kill_during_drop_batch(tmp_path, csv_file):
    db = tmp_path / "home" / "warehouse.duckdb"
    ingest_files(db, [csv_file], "neiss")
    other = write_rows(tmp_path / "m.csv", [neiss_row(str(i)) for i in range(500, 520)])
    ingest_files(db, [other], "neiss")
    killed(run("drop", {"db": db, "batch": 2}, "drop:commit"))
    assert query(db, "select count(*) from reports") == [(220,)]   # rolled back whole
    assert clean(run("drop", {"db": db, "batch": 2}))["dropped"]
    assert query(db, "select count(*) from reports") == [(200,)]


@pytest.fixture
def built(tmp_path):
    db = tmp_path / "warehouse.duckdb"
    make_warehouse(db, reports())
    vocab = write_vocabulary(tmp_path / "vocab.csv", VOCAB)
    priors = tmp_path / "priors"
    first = build_priors(db, priors, vocabulary=vocab)["version"]
    return db, priors, vocab, first


@pytest.mark.parametrize("point", ["publish:staged", "publish:generation", "publish:swapped"])
def test_kill_during_publish(built, point):
    db, priors, vocab, first = built
    args = {"db": db, "priors": priors, "vocab": vocab, "k": 2.0}
    killed(run("build", args, point))
    listed = store_is_whole(priors)
    assert listed[-1] == first and len(listed) == (2 if point == "publish:swapped" else 1)
    assert PriorStore(priors).resolve("latest") == first           # `latest` moves only with a finished build
    out = clean(run("build", args))
    assert out["published"] is (point != "publish:swapped")
    assert store_is_whole(priors) == [out["version"], first] and PriorStore(priors).resolve("latest") == out["version"]
    assert not (priors / ".staging").exists() and len(list((priors / ".generations").iterdir())) <= 2


def _scene_json(path: Path) -> Path:
    scenes = [{"scene_id": f"s{i}", "width": 40, "height": 30, "objects": [
        {"id": 1, "label": "stove", "bbox": [2, 2, 20, 20], "centroid_m": [0.0, 0.0, 2.0]},
        {"id": 2, "label": "towel", "bbox": [18, 5, 30, 25], "centroid_m": [0.3, 0.0, 2.0]}]} for i in range(3)]
    path.write_text(json.dumps({"scenes": scenes}))
    return path


@pytest.mark.parametrize("point", ["run:maps", "run:staged"])
def test_kill_during_score(built, tmp_path, point):
    _, priors, _, _ = built
    args = {"priors": priors, "scores": tmp_path / "scores", "source": _scene_json(tmp_path / "scenes.json")}
    killed(run("score", args, point))
    assert list_runs(tmp_path / "scores") == []                    # no half run is visible
    path = Path(clean(run("score", args)))
    assert list_runs(tmp_path / "scores") == [path]
    r = read_run(path)
    assert r.meta["scenes"] == 3 and all(r.heatmaps(f"s{i}") for i in range(3))


@pytest.mark.parametrize("point, no_exchange", [("report:swap", False), ("report:renamed", True)])
def test_kill_during_report(built, tmp_path, point, no_exchange):
    _, priors, _, version = built
    from reports.build import write_report

    args = {"priors": priors, "reports": tmp_path / "reports", "no_exchange": no_exchange}
    first = write_report(priors, "latest", tmp_path / "reports")      # the report that was there
    before = first.read_text()
    killed(run("report", args, point))
    if point == "report:swap":                                     # the old report stays whole
        assert first.read_text() == before
    else:                                                          # the rename window of the fallback
        assert (first.parent.parent / f".{version}.old" / "index.html").is_file()
    again = Path(clean(run("report", args)))
    assert again == first and again.is_file()
    assert sorted(p.name for p in again.parent.parent.iterdir() if not p.name.startswith(f".{version}.")) == [version]
    assert not (again.parent.parent / f".{version}.old").exists()


def test_kill_during_evaluate(tmp_path):
    from evaluation_fakes import FAKE_REPORTS, publish_fake_prior, standard_case

    priors = tmp_path / "priors"
    publish_fake_prior(priors, FAKE_REPORTS)
    run_dir, annotations = standard_case(tmp_path)
    args = {"run": run_dir, "annotations": annotations}
    killed(run("evaluate", args, "evaluate:renamed"))
    assert not (run_dir / "evaluation.json").exists()             # readers open the json: not there yet
    from reports.build import write_report

    html = write_report(priors, "latest", tmp_path / "reports", run_dir=run_dir).read_text()
    assert "Evaluation against human annotation" not in html                # a report still renders, without it
    accuracy = clean(run("evaluate", args))
    assert json.loads((run_dir / "evaluation.json").read_text())["binary_accuracy"] == accuracy
    html = write_report(priors, "latest", tmp_path / "reports", run_dir=run_dir).read_text()
    assert "Evaluation against human annotation" in html


def _cap(limit: int):
    def apply():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)              # a write past the cap fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    return apply


def test_a_write_cap_leaves_the_state_whole(built, tmp_path, csv_file):
    db, priors, vocab, first = built
    proc = run("build", {"db": db, "priors": priors, "vocab": vocab, "k": 3.0}, preexec=_cap(2000))
    assert proc.returncode == 1 and ("EFBIG" in proc.stderr or "File too large" in proc.stderr), proc.stderr[-1500:]
    assert store_is_whole(priors) == [first] and not (priors / ".staging").exists()
    home_db = tmp_path / "capped" / "warehouse.duckdb"
    proc = run("ingest", {"db": home_db, "files": [csv_file]}, preexec=_cap(20_000))
    assert proc.returncode == 1 and "File too large" in proc.stderr, proc.stderr[-1500:]
    assert not home_db.exists() or query(home_db, "select count(*) from batches") == [(0,)]
    assert clean(run("build", {"db": db, "priors": priors, "vocab": vocab, "k": 3.0}))["published"]


def _set_read_only(folders: list[Path], on: bool) -> None:
    """Make folders unwritable: ``chmod`` for a user; root ignores permissions, so ``chattr +i`` (ext4)."""
    for folder in folders:
        if os.geteuid() == 0:
            subprocess.run(["chattr", "+i" if on else "-i", str(folder)], check=True, capture_output=True)
        else:
            folder.chmod(0o555 if on else 0o755)


def test_a_read_only_home_leaves_the_state_whole(built, tmp_path):
    db, priors, vocab, first = built
    folders = [tmp_path] + [p for p in tmp_path.rglob("*") if p.is_dir() and not p.is_symlink()]
    try:
        _set_read_only(folders, True)
    except (OSError, subprocess.CalledProcessError):
        _set_read_only(folders, False)
        pytest.skip("cannot make folders read-only here (chattr needs ext4 and root)")
    try:
        proc = run("build", {"db": db, "priors": priors, "vocab": vocab, "k": 3.0})
        assert proc.returncode == 1 and any(m in proc.stderr for m in ("Permission denied", "Operation not permitted",
                                                                       "Read-only")), proc.stderr[-1500:]
    finally:
        _set_read_only(folders, False)
    assert store_is_whole(priors) == [first]
    assert clean(run("build", {"db": db, "priors": priors, "vocab": vocab, "k": 3.0}))["published"]


def test_a_damaged_warehouse_is_one_sentence_naming_the_file_and_the_way_back(tmp_path, csv_file):
    db = tmp_path / "home" / "warehouse.duckdb"
    ingest_files(db, [csv_file], "neiss")
    data = bytearray(db.read_bytes())
    for i in range(4096, len(data), 7):
        data[i] ^= 0xFF
    db.write_bytes(bytes(data))
    for call in (lambda: ingest_files(db, [csv_file], "neiss"),
                 lambda: build_priors(db, tmp_path / "priors")):
        with pytest.raises(UserError, match=f"The warehouse {db} is damaged .*mv {db} {db}.broken.*homerisk ingest"):
            call()
    assert db.read_bytes() == bytes(data)                          # the damaged file is left as it was
    assert not (tmp_path / "priors").exists() or not list((tmp_path / "priors").glob("manifests/*.json"))
