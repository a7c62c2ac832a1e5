"""Issue 27: the attacks that got no answer or the wrong one — a killed save's temp file left forever,
a deeply nested body answered 500, a misspelt profile key accepted silently, a damaged ``latest.json``
resolved silently to the newest version — each replayed here."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from fastapi.testclient import TestClient

from annotation.app import MAX_DEPTH, create_app
from annotation.scenes import scenes_from_source
from annotation.store import AnnotationStore
from annotation_fakes import write_scene_json
from evaluation_fakes import FAKE_REPORTS, publish_fake_prior
from flows.cli import cli
from priors.build import build_priors
from priors.store import PriorStore
from priors_fakes import make_warehouse, write_vocabulary
from warehouse.errors import UserError
from warehouse.profiles import PROFILE_DIR, load_profile

HOMERISK = [sys.executable, "-c", "from flows.cli import main; main()"]


# ---- item 5: a killed save's temp file ------------------------------------------------------------
def test_a_killed_saves_temp_file_is_removed_when_the_set_is_served_again(tmp_path):
    """The attack: kill -9 during saves leaves ``.annotations.jsonl.<random>.tmp`` in the set, forever."""
    source = write_scene_json(tmp_path / "scenes")
    folder = tmp_path / "home" / "annotations" / "scenes"
    store = AnnotationStore(folder, ("cut", "fire", "fall"))
    store.save({"scene_id": "0001", "annotator": "ana", "risk": False, "type": "none", "regions": []})
    stale = [folder / ".annotations.jsonl.k3x9q_1.tmp", folder / ".set.json.abc123.tmp"]
    for path in stale:
        path.write_text('{"scene_id": "0001", "annotator": "half a li')
    keep = folder / "notes.tmp"                     # not ours: left alone
    keep.write_text("mine")
    proc = subprocess.Popen([*HOMERISK, "annotate", str(source), "--home", str(tmp_path / "home"), "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        first = json.loads(proc.stdout.readline())
        assert first["lines"] == 1
        assert not any(p.exists() for p in stale) and keep.exists()
        assert len(store.rows()) == 1
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(30)


def test_leftovers_are_removed_under_the_sets_lock(tmp_path):
    store = AnnotationStore(tmp_path / "set", ("cut", "fire", "fall"), lock_timeout=0.2)
    (tmp_path / "set").mkdir()
    (tmp_path / "set" / ".annotations.jsonl.x.tmp").write_text("")
    with store._lock:                               # a save in progress elsewhere holds it: nothing is touched
        from filelock import FileLock
        other = AnnotationStore(tmp_path / "set", ("cut",), lock_timeout=0.2)
        other._lock = FileLock(str(store.path) + ".lock", timeout=0.2, thread_local=False, is_singleton=False)
        with pytest.raises(UserError, match="stayed locked"):
            other.remove_leftovers()
        assert (tmp_path / "set" / ".annotations.jsonl.x.tmp").exists()
    assert [p.name for p in store.remove_leftovers()] == [".annotations.jsonl.x.tmp"]


# ---- item 6: a deeply nested body ----------------------------------------------------------------
@pytest.fixture(scope="module")
def client(tmp_path_factory):
    folder = tmp_path_factory.mktemp("nested")
    scenes = scenes_from_source(write_scene_json(folder / "scenes"))
    return TestClient(create_app(scenes, AnnotationStore(folder / "set", scenes.types), set_name="set"))


@pytest.mark.parametrize("depth", [MAX_DEPTH + 1, 900, 100_000])
@pytest.mark.parametrize("path", ["/api/annotations", "/api/brush"])
def test_a_deeply_nested_body_is_a_400_sentence_naming_the_limit(client, path, depth):
    body = "[" * depth + "]" * depth
    response = client.post(path, content=body, headers={"content-type": "application/json"})
    assert response.status_code == 400, response.text
    assert response.json() == {"error": f"The body is nested deeper than the limit of {MAX_DEPTH} levels of arrays and objects."}


def test_an_ordinary_line_is_not_too_deep(client):
    row = {"scene_id": "0001", "annotator": "ana", "risk": True, "type": "fire", "regions": [[[10, 10], [90, 12], [50, 80]]]}
    assert client.post("/api/annotations", json=row).status_code == 200


# ---- item 7: profiles against their schema -------------------------------------------------------
@pytest.mark.parametrize("old, new, message", [
    ('delimiter = "auto"', 'delimter = "auto"', "unknown key 'delimter' (did you mean 'delimiter'?)"),
    ("[fields.age_years]", "[fields.agee]", "fields.agee is not a report field (did you mean 'fields.age_years'?"),
    ('column = "age"', 'colum = "age"', "unknown key 'fields.age_years.colum' (did you mean 'fields.age_years.column'?)"),
    ("date_formats =", "date_format =", "unknown key 'report.date_format' (did you mean 'report.date_formats'?)"),
    ('codes = ["product_1"', 'code = ["product_1"', "unknown key 'products.code' (did you mean 'products.codes'?)"),
    ('in = ["50", "59", "63"]', 'in = ["50", "59", "63"]\ncase_sensitiv = true', "unknown key 'rules[1].case_sensitiv' (did you mean 'rules[1].case_sensitive'?)"),
])
def test_a_profile_with_an_unknown_key_is_refused_with_the_nearest_known_key(tmp_path, old, new, message):
    text = (PROFILE_DIR / "neiss.toml").read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "typo.toml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(UserError) as err:
        load_profile(path)
    assert message in str(err.value) and str(path) in str(err.value) and "\n" not in str(err.value)


def test_the_shipped_profiles_pass_their_schema():
    for name in ("neiss", "neiss-decoded", "nite", "jikojoho"):
        assert load_profile(name).name == name


# ---- item 12: a damaged latest.json --------------------------------------------------------------
@pytest.fixture
def two_versions(tmp_path):
    priors = tmp_path / "home" / "priors"
    first = publish_fake_prior(priors, FAKE_REPORTS, tag="a")
    second = publish_fake_prior(priors, FAKE_REPORTS[:-1], tag="b")
    from priors.store import mark_latest
    mark_latest(priors, first)                     # the last build gave the older one
    return priors, first, second


@pytest.mark.parametrize("damage", ["garbage", "empty", "no id", "unknown version", "folder"])
def test_a_damaged_latest_json_is_one_sentence_and_latest_never_moves(two_versions, damage):
    priors, first, second = two_versions
    record = priors / "latest.json"
    record.unlink()
    if damage == "folder":
        record.mkdir()
    else:
        record.write_text({"garbage": "{\x00ver", "empty": "", "no id": '{"since": "x"}',
                           "unknown version": '{"version": "v0000000000000000"}'}[damage])
    with pytest.raises(UserError, match=r"The record of the latest prior version, .*latest\.json, is damaged|names v0+, which is not in the store"):
        PriorStore(priors).resolve("latest")
    assert PriorStore(priors).resolve(second) == second          # named versions still work
    result = CliRunner().invoke(cli, ["priors", "show", "latest", "--home", str(priors.parent), "--json"])
    assert result.exit_code == 1 and result.stdout == ""
    line = result.stderr.strip()
    assert line.count("\n") == 0 and "latest.json" in line and "homerisk priors build" in line and "Traceback" not in line


def test_a_folder_where_latest_json_was_is_refused_by_build_without_leaving_its_temp_file(tmp_path):
    """The attack: ``latest.json`` turned into a folder; ``priors build`` named its own temp file and left it."""
    db = tmp_path / "w.duckdb"
    make_warehouse(db, [{"id": "a", "products": [464], "types": ["cut"]}])
    vocab = write_vocabulary(tmp_path / "vocab.csv", [("knife", "product_code", "464")])
    (tmp_path / "priors").mkdir()
    (tmp_path / "priors" / "latest.json").mkdir()
    with pytest.raises(UserError, match=r"latest\.json is a folder, not the record of the latest prior version; move it aside"):
        build_priors(db, tmp_path / "priors", vocabulary=vocab)
    assert not list((tmp_path / "priors").glob(".latest.json.*"))
    (tmp_path / "priors" / "latest.json").rmdir()
    built = build_priors(db, tmp_path / "priors", vocabulary=vocab)
    assert PriorStore(tmp_path / "priors").resolve("latest") == built["version"]


def test_a_store_without_a_record_still_means_the_newest(tmp_path):
    priors = tmp_path / "priors"
    publish_fake_prior(priors, FAKE_REPORTS, tag="a")
    second = publish_fake_prior(priors, FAKE_REPORTS[:-1], tag="b")
    (priors / "latest.json").unlink(missing_ok=True)
    assert PriorStore(priors).resolve("latest") == second
