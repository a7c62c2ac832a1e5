"""``homerisk annotate``: serving from the command line (started, used, stopped with Ctrl-C), ``--status``,
one-sentence errors; and the report drawing its human maps from a set's annotations."""
from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
from pathlib import Path

import httpx
import pytest
from click.testing import CliRunner

from annotation.store import AnnotationStore
from annotation_fakes import BOXES, write_run_of, write_scene_json
from flows.cli import cli

HOMERISK = [sys.executable, "-c", "from flows.cli import main; main()"]


def _lines(stream) -> queue.Queue:
    q: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [q.put(x) for x in iter(stream.readline, "")], daemon=True).start()
    return q


def _serve(args, home: Path):
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([*HOMERISK, "annotate", *args, "--home", str(home), "--json"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)
    out = _lines(proc.stdout)
    try:
        first = json.loads(out.get(timeout=120))
    except queue.Empty:
        proc.kill()
        pytest.fail(f"annotate did not start: {proc.stderr.read()}")
    return proc, out, first


def _stop(proc, out, sig=signal.SIGINT) -> dict:
    proc.send_signal(sig)                               # SIGINT: what Ctrl-C sends
    assert proc.wait(30) == 0
    last = json.loads(out.get(timeout=5))
    assert "Traceback" not in proc.stderr.read()
    return last


def test_serves_on_loopback_and_stops_cleanly_on_ctrl_c(tmp_path):
    source = write_scene_json(tmp_path / "scenes")
    proc, out, first = _serve([str(source)], tmp_path / "home")
    assert first["url"].startswith("http://127.0.0.1:") and first["token"] is None and first["set"] == "scenes"
    assert first["scenes"] == 4 and first["annotations"] == str(tmp_path / "home" / "annotations" / "scenes" / "annotations.jsonl")
    url = first["url"]
    listed = httpx.get(url + "api/scenes", timeout=10).json()
    assert [s["scene_id"] for s in listed["scenes"]] == list(BOXES)
    saved = httpx.post(url + "api/annotations", timeout=10, json={"scene_id": "0002", "annotator": "ana", "risk": False,
                                                                  "type": "none", "regions": []})
    assert saved.status_code == 200
    last = _stop(proc, out)
    assert last == {"annotations": first["annotations"], "set": "scenes", "lines": 1, "annotators": 1}
    meta = json.loads((Path(first["annotations"]).parent / "set.json").read_text())
    assert meta["scene_ids"] == list(BOXES) and meta["types"] == ["cut", "fire", "fall"]


def test_a_non_loopback_host_prints_a_generated_token_and_refuses_requests_without_it(tmp_path):
    source = write_scene_json(tmp_path / "scenes")
    proc, out, first = _serve([str(source), "--host", "0.0.0.0", "--set", "lab"], tmp_path / "home")
    try:
        token = first["token"]
        assert token and first["url"].endswith(f"/?token={token}")
        base = first["url"].split("?")[0].replace("0.0.0.0", "127.0.0.1")
        refused = httpx.get(base + "api/scenes", timeout=10)
        assert refused.status_code == 401 and "token" in refused.json()["error"]
        assert httpx.get(base + "api/scenes", headers={"Authorization": f"Bearer {token}"}, timeout=10).status_code == 200
    finally:
        last = _stop(proc, out, signal.SIGTERM)         # a service manager's stop ends as cleanly
    assert last["lines"] == 0 and last["set"] == "lab"


def test_status_shows_annotators_scenes_and_kappa(tmp_path):
    folder = tmp_path / "annotations" / "kitchen"
    store = AnnotationStore(folder, ("cut", "fire", "fall"))
    store.write_meta({"set": "kitchen", "scene_ids": ["a", "b", "c"], "types": ["cut", "fire", "fall"]})
    for who, votes in (("ana", (1, 1)), ("ben", (1, 0))):
        for sid, risky in zip("ab", votes):
            store.save({"scene_id": sid, "annotator": who, "risk": bool(risky), "type": "fire" if risky else "none",
                        "regions": []})
    result = CliRunner().invoke(cli, ["annotate", "--set", "kitchen", "--status", "--json", "--home", str(tmp_path)])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert out["scenes"] == 3 and out["lines"] == 4 and out["scenes_annotated"] == 2
    assert out["annotators"] == [{"name": "ana", "scenes": 2}, {"name": "ben", "scenes": 2}]
    # scene a: 2 yes; scene b: 1 yes 1 no → P̄ = (1 + 0)/2, p = (1/4, 3/4), κ = (0.5 − 0.625)/(1 − 0.625)
    assert out["agreement"]["fleiss_kappa_risk"] == pytest.approx((0.5 - 0.625) / 0.375)
    human = CliRunner().invoke(cli, ["annotate", "--set", "kitchen", "--status", "--home", str(tmp_path)])
    assert human.exit_code == 0 and "2 of 3 scenes annotated" in human.stdout and "ana: 2 of 3 scenes" in human.stdout


@pytest.mark.parametrize("args,message", [
    ([], "Give the scenes to annotate"),
    (["SRC", "--run", "latest"], "either SOURCE or --run"),
    (["SRC", "--show-model"], "--show-model needs --run"),
    (["--run", "run-1", "--frames", "1-2"], "--frames applies to a SOURCE"),
    (["SRC", "--set", "../up"], "Annotation set name '../up'"),
    (["--set", "nothing", "--status"], "There is no annotation set 'nothing'"),
    (["SRC", "--host", "0.0.0.0", "--token", "short"], "--token must be at least 8"),
    (["missing.json"], "does not exist"),
])
def test_mistakes_are_one_sentence(tmp_path, args, message):
    source = write_scene_json(tmp_path / "scenes")
    write_run_of(source, tmp_path / "scores")
    args = [str(source) if a == "SRC" else a for a in args]
    result = CliRunner().invoke(cli, ["annotate", *args, "--home", str(tmp_path)])
    assert result.exit_code == 1, result.output
    assert message in result.stderr and "Traceback" not in result.output and result.stderr.count("\n") == 1


def test_the_report_draws_human_maps_from_a_sets_annotations(tmp_path):
    from evaluation_fakes import FAKE_REPORTS, publish_fake_prior
    from flows.cli.report import _annotations
    from priors.store import PriorStore
    from reports.build import write_report
    from test_reports_build import fake_quality
    from warehouse.home import Home

    home = Home.resolve(tmp_path)
    source = write_scene_json(tmp_path / "scenes")
    run_dir = write_run_of(source, home.scores)
    store = AnnotationStore(home.annotations / "run-1", ("cut", "fire", "fall"))
    x0, y0, x1, y1 = BOXES["0002"]
    for who in ("ana", "ben"):
        store.save({"scene_id": "0002", "annotator": who, "risk": True, "type": "fire",
                    "regions": [[[x0, y0], [x1, y0], [x1, y1]]]})
    found = _annotations(home, run_dir, None)                 # a run not yet evaluated: its own set
    assert found == store.path
    assert _annotations(home, run_dir, "run-1") == store.path  # --annotations SET
    publish_fake_prior(home.priors, FAKE_REPORTS)
    version = PriorStore(home.priors).resolve("latest")
    path = write_report(home.priors, version, home.reports, run_dir=run_dir, annotations=found,
                        prior_quality=fake_quality(version))
    html = path.read_text()
    assert "Human reference: <b>fire</b> (2 of 2 annotators saw a risk)" in html
    assert html.index("Scene 0002") < html.index("Scene 0001")   # annotated scenes first


def test_evaluate_takes_a_set_name(tmp_path):
    source = write_scene_json(tmp_path / "scenes")
    write_run_of(source, tmp_path / "scores")
    store = AnnotationStore(tmp_path / "annotations" / "run-1", ("cut", "fire", "fall"))
    for who in ("ana", "ben"):
        store.save({"scene_id": "0001", "annotator": who, "risk": True, "type": "fire", "regions": []})
    result = CliRunner().invoke(cli, ["evaluate", "--run", "run-1", "--annotations", "run-1", "--home", str(tmp_path), "--json"])
    assert result.exit_code == 0, result.output
    out = json.loads(result.stdout)
    assert out["scenes"] == 1 and out["agreement"]["annotators"] == 2
    missing = CliRunner().invoke(cli, ["evaluate", "--run", "run-1", "--annotations", "no-such-set", "--home", str(tmp_path)])
    assert missing.exit_code == 1 and "Annotation file no-such-set does not exist" in missing.stderr
    assert "no annotation set 'no-such-set' under" in missing.stderr and "its sets: run-1" in missing.stderr
    assert len(missing.stderr.strip().splitlines()) == 1
