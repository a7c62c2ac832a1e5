"""Issue 27: hostile data. Names and types from data never become HTML or script in a browser, never
control a terminal; accident types are short identifiers. Each test replays the attack that found it."""
from __future__ import annotations

import dataclasses
import json
import re

import pytest
from click.testing import CliRunner
from fastapi.testclient import TestClient

from annotation.app import create_app
from annotation.scenes import SceneSet, scenes_from_source
from annotation.server import running_server
from annotation.store import AnnotationStore, set_name
from annotation_fakes import write_scene_json
from flows.cli import cli
from priors.build import parse_types
from warehouse.errors import UserError

SCRIPT = "<img src=x onerror=\"document.title='XSS-{}'\">"
CONTROL_NAMES = ["a\x9bb[2J", "\u202eevil", "a\x7fb", "a\x1b[2Jb", "tab\there", "line\nbreak", "iso\u2066late"]


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    return scenes_from_source(write_scene_json(tmp_path_factory.mktemp("scenes")))


def test_the_page_is_served_with_a_policy_that_forbids_inline_script(scenes, tmp_path):
    client = TestClient(create_app(scenes, AnnotationStore(tmp_path / "set", scenes.types), set_name="set"))
    for path in ("/", "/static/app.js", "/api/scenes"):
        policy = client.get(path).headers["content-security-policy"]
        directives = dict(d.strip().split(" ", 1) for d in policy.split(";"))
        assert directives["script-src"] == "'self'" and "unsafe" not in policy, policy
        assert directives["object-src"] == "'none'" and directives["base-uri"] == "'none'"
    page = client.get("/").text
    assert re.findall(r"<script[^>]*>", page) == ['<script src="/static/app.js">']          # no inline script
    assert not re.search(r"\son[a-z]+\s*=", page)                  # no inline event handler either


@pytest.mark.parametrize("types", ["cut,<img src=x onerror=alert(1)>", "Cut", "fire type", "a" * 33, "1fire", "fire\u202e"])
def test_priors_build_refuses_a_type_that_is_not_a_short_identifier(types):
    with pytest.raises(UserError, match="is not a type name: use 1–32 lowercase letters") as err:
        parse_types(types)
    assert "\n" not in str(err.value)


def test_ordinary_type_names_still_pass():
    assert parse_types("cut,fire,fall,poison,hot_water,sharp-edge") == ("cut", "fire", "fall", "poison", "hot_water", "sharp-edge")


@pytest.mark.parametrize("name", CONTROL_NAMES, ids=repr)
def test_annotator_names_with_terminal_controls_are_refused_with_a_400(scenes, tmp_path, name):
    store = AnnotationStore(tmp_path / "set", scenes.types)
    client = TestClient(create_app(scenes, store, set_name="set"))
    row = {"scene_id": "0001", "annotator": name, "risk": False, "type": "none", "regions": []}
    for response in (client.post("/api/annotations", json=row), client.get("/api/annotations", params={"annotator": name})):
        assert response.status_code == 400, response.text
        error = response.json()["error"]
        assert error.startswith("annotator must not contain control") and error.count(".") == 1 and error.isprintable()
    assert not store.path.exists()
    ok = client.post("/api/annotations", json={**row, "annotator": "Zoë 包丁"})
    assert ok.status_code == 200


@pytest.mark.parametrize("name", ["kitchen\n", "a\x9bb", "\u202ekitchen"], ids=repr)
def test_set_names_with_controls_are_refused(name):
    with pytest.raises(UserError, match="Annotation set name"):
        set_name(name)


def test_annotate_status_prints_names_from_the_file_without_their_controls(tmp_path):
    """The attack: names stored before this check (or written by hand) reach the terminal raw."""
    folder = tmp_path / "annotations" / "kitchen"
    store = AnnotationStore(folder, ("cut", "fire", "fall"))
    store.write_meta({"set": "kitchen", "scene_ids": ["a"], "types": ["cut", "fire", "fall"]})
    names = ["a\x9bb[2J", "\u202eevil", "a\x7fb", "a\x1b[2Jb"]
    for who in names:
        store.save({"scene_id": "a", "annotator": who, "risk": False, "type": "none", "regions": []})
    for args in ([], ["--json"]):
        result = CliRunner().invoke(cli, ["annotate", "--set", "kitchen", "--status", *args, "--home", str(tmp_path)])
        assert result.exit_code == 0, result.output
        for bad in "\x9b\u202e\x7f\x1b":
            assert bad not in result.stdout, (bad, result.stdout)
    assert r"a\x9bb[2J: 1 of 1 scenes" in CliRunner().invoke(
        cli, ["annotate", "--set", "kitchen", "--status", "--home", str(tmp_path)]).stdout
    out = json.loads(result.stdout)                       # the --json one: the same names to a JSON reader
    assert sorted(a["name"] for a in out["annotators"]) == sorted(names)


def test_the_page_shows_hostile_types_names_and_ids_as_text(scenes, tmp_path):
    """A run carrying a type ``<img src=x onerror=…>`` (from a version built before types were checked, or
    by another tool): the page must show it as text, and no script from data runs."""
    from test_annotation_browser import chromium, open_and_start, wait_for

    hostile = SceneSet([dataclasses.replace(s, scene_id=s.scene_id + SCRIPT.format(1)) for s in scenes.scenes],
                       types=("cut", SCRIPT.format(0), "fall"), run_dir=tmp_path)
    store = AnnotationStore(tmp_path / "set", hostile.types)
    driver = chromium(tmp_path / "profile")
    try:
        with running_server(create_app(hostile, store, set_name="set" + SCRIPT.format(2), show_model=True)) as url:
            open_and_start(driver, url, "Ana" + SCRIPT.format(3))
            wait_for(driver, lambda d: d.find_element("id", "scene-id").text.startswith("scene 0001<img"))
            assert driver.title == "homerisk annotate"
            assert driver.execute_script("return document.querySelectorAll('img').length") == 0
            buttons = driver.execute_script("return [...document.querySelectorAll('#types button')].map(b => b.textContent)")
            assert buttons == ["cut 1", SCRIPT.format(0) + " 2", "fall 3", "none 0"]
            boxes = driver.execute_script("return [...document.querySelectorAll('#model-types input')].map(b => b.value)")
            assert boxes == ["cut", SCRIPT.format(0), "fall"]
            assert driver.find_element("id", "set-name").text == "set" + SCRIPT.format(2)
            assert "Ana<img" in driver.find_element("id", "message").text
    finally:
        driver.quit()


def test_the_report_shows_names_and_file_names_from_data_as_text(tmp_path):
    """Object names (a vocabulary is a user's file) and input file names reach the report's HTML: escaped.
    The Markdown twin also escapes them, since Markdown viewers render raw HTML."""
    from evaluation_fakes import FAKE_REPORTS, publish_fake_prior
    from reports.build import write_report

    label, file = "<script>document.title='XSS-4'</script>", "<img src=x onerror=alert(5)>.csv"
    reports = [([label if o == "knife" else o for o in objs], kinds) for objs, kinds in FAKE_REPORTS]
    publish_fake_prior(tmp_path / "priors", reports, file=file)
    path = write_report(tmp_path / "priors", "latest", tmp_path / "reports")
    for text in (path.read_text(encoding="utf-8"), path.with_name("index.md").read_text(encoding="utf-8")):
        assert "<script>document" not in text and "<img src=x" not in text
        assert "&lt;script" in text and "document.title=" in text
