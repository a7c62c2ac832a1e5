"""The annotation page driven as a new person drives it (headless chromium through selenium): nothing
to click before a name is typed, mistakes named in words and cleared once fixed, a 2-corner polygon
refused, the last scene saved without "next", the picture as large as the window allows.
Skips without chromium/chromedriver."""
from __future__ import annotations

import json

import pytest

from annotation.app import create_app
from annotation.scenes import scenes_from_source
from annotation.server import running_server
from annotation.store import AnnotationStore
from annotation_fakes import write_scene_json
from test_annotation_browser import chromium, click_image_point, open_and_start, text_of, wait_for


@pytest.fixture
def page(tmp_path):
    source = write_scene_json(tmp_path / "scenes")
    scenes = scenes_from_source(source)
    store = AnnotationStore(tmp_path / "annotations" / "scenes", scenes.types)
    driver = chromium(tmp_path / "chromium-profile")
    try:
        with running_server(create_app(scenes, store, set_name="scenes")) as url:
            yield driver, url, store
    finally:
        driver.quit()


def _rows(store):
    return [json.loads(x) for x in store.path.read_text(encoding="utf-8").splitlines()] if store.path.exists() else []


def _message(driver):
    m = driver.find_element("id", "message")
    return m.text, m.get_attribute("class")


def _severe(driver):
    return [e for e in driver.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]


def test_nothing_to_do_before_a_name_and_no_raw_errors(page):
    driver, url, store = page
    driver.get(url)
    wait_for(driver, lambda d: d.execute_script("return document.body.dataset.ready === 'true'"))
    assert not driver.find_element("id", "work").is_displayed()
    assert driver.find_element("id", "login").is_displayed()
    for button in ("risk-yes", "type-fire", "next", "save", "undo"):        # even a script's click does nothing
        driver.execute_script(f"document.getElementById('{button}').click()")
    driver.find_element("id", "annotator").send_keys("y")                  # typing in the name field is typing
    assert _message(driver) == ("", "") and text_of(driver, "progress") == "4 scenes"
    assert not _rows(store) and not _severe(driver)


def test_mistakes_are_named_and_cleared_and_the_last_scene_saves_in_place(page):
    driver, url, store = page
    driver.set_window_size(1400, 1000)
    open_and_start(driver, url, "Ana Lima")
    wait_for(driver, lambda d: text_of(d, "progress").startswith("1 of 4"))
    driver.find_element("id", "risk-yes").click()
    driver.find_element("id", "next").click()
    wait_for(driver, lambda d: "Choose the accident type" in _message(d)[0])
    assert _message(driver)[1] == "error"
    driver.find_element("id", "type-fire").click()                         # fixed: the message goes
    assert _message(driver) == ("", "")

    canvas = driver.find_element("id", "canvas")
    for x, y in [(40, 40), (120, 60)]:                                     # two corners only
        click_image_point(driver, canvas, x, y)
    driver.find_element("id", "next").click()
    wait_for(driver, lambda d: "at least 3 corners" in _message(d)[0])
    assert text_of(driver, "progress").startswith("1 of 4") and not _rows(store)
    click_image_point(driver, canvas, 80, 150)                             # a third corner, closed with Enter
    canvas.send_keys("\ue007")
    assert text_of(driver, "region-count") == "1 region" and _message(driver) == ("", "")
    driver.find_element("id", "next").click()
    wait_for(driver, lambda d: text_of(d, "progress").startswith("2 of 4"))

    for _ in range(2):                                                     # no risk in scenes 2 and 3
        driver.find_element("id", "risk-no").click()
        before = text_of(driver, "progress")
        driver.find_element("id", "next").click()
        wait_for(driver, lambda d: text_of(d, "progress") != before)
    assert text_of(driver, "progress").startswith("4 of 4 · 3 saved")
    driver.find_element("id", "type-cut").click()
    click_image_point(driver, canvas, 10, 10)
    click_image_point(driver, canvas, 100, 10)
    click_image_point(driver, canvas, 50, 90)
    driver.find_element("id", "save").click()                              # the last scene, saved where it is
    wait_for(driver, lambda d: text_of(d, "progress") == "4 of 4 · 4 saved")
    assert "All 4 scenes saved" in _message(driver)[0]
    rows = _rows(store)
    assert [(r["scene_id"], r["type"], len(r["regions"])) for r in rows][-1][1:] == ("cut", 1)
    assert [r["type"] for r in rows] == ["fire", "none", "none", "cut"]
    assert not _severe(driver)


def test_the_picture_fills_the_window(page):
    driver, url, _ = page
    driver.set_window_size(1400, 1000)
    open_and_start(driver, url, "Ana Lima")
    wait_for(driver, lambda d: text_of(d, "progress").startswith("1 of 4"))
    width, height, inner_w, inner_h = driver.execute_script(
        "const r = document.getElementById('canvas').getBoundingClientRect();"
        "return [r.width, r.height, window.innerWidth, window.innerHeight];")
    assert width > 2 * 320 and height <= inner_h and width <= inner_w     # the 320×240 scene, scaled up, all in view
    assert abs(width / height - 320 / 240) < 0.02                         # not distorted
    driver.set_window_size(900, 1000)                                      # a narrower window: it shrinks with it
    narrow = driver.execute_script("return document.getElementById('canvas').getBoundingClientRect().width")
    assert narrow < width
