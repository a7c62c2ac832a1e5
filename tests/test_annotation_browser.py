"""The annotation app in a real browser (headless Debian chromium through selenium): a person types a
name, draws a polygon with the mouse, marks "fire", goes on; the line is in annotations.jsonl with the
drawn corners (within 2 px); after a reload the annotation is back. Skips without chromium/chromedriver."""
from __future__ import annotations

import json
import shutil

import pytest

from annotation.app import create_app
from annotation.scenes import scenes_from_source
from annotation.server import running_server
from annotation.store import AnnotationStore
from annotation_fakes import write_scene_json

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
FLAGS = ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--window-size=1300,900")
DRAWN = [(60.0, 40.0), (220.0, 70.0), (130.0, 190.0)]      # image pixels of the polygon's corners


def chromium(profile_dir):
    """A headless chromium with a fresh profile, or a skip when it is not installed."""
    if not CHROMIUM or not CHROMEDRIVER:
        pytest.skip("headless chromium/chromedriver not installed (apt-get install chromium chromium-driver)")
    webdriver = pytest.importorskip("selenium.webdriver")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in (*FLAGS, f"--user-data-dir={profile_dir}"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=webdriver.ChromeService(executable_path=CHROMEDRIVER), options=options)


@pytest.fixture
def browser(tmp_path):
    driver = chromium(tmp_path / "chromium-profile")
    try:
        yield driver
    finally:
        driver.quit()


def wait_for(driver, condition, timeout=20):
    from selenium.webdriver.support.ui import WebDriverWait

    return WebDriverWait(driver, timeout).until(lambda d: condition(d))


def text_of(driver, element_id):
    return driver.find_element("id", element_id).text


def open_and_start(driver, url, name=None):
    driver.get(url)
    wait_for(driver, lambda d: d.execute_script("return document.body.dataset.ready === 'true'"))
    field = driver.find_element("id", "annotator")
    if name is not None:
        field.clear()
        field.send_keys(name)
    driver.find_element("id", "start").click()
    wait_for(driver, lambda d: d.find_element("id", "work").is_displayed())


def click_image_point(driver, canvas, x, y):
    """Click the canvas where image pixel (x, y) is shown (selenium offsets are from the element's centre)."""
    from selenium.webdriver.common.action_chains import ActionChains

    w, h, css_w, css_h = driver.execute_script(
        "const c = arguments[0], r = c.getBoundingClientRect(); return [c.width, c.height, r.width, r.height];", canvas)
    ActionChains(driver).move_to_element_with_offset(canvas, x * css_w / w - css_w / 2, y * css_h / h - css_h / 2).click().perform()


def test_draw_mark_fire_go_on_and_find_it_again(tmp_path, browser):
    source = write_scene_json(tmp_path / "scenes")
    scenes = scenes_from_source(source)
    store = AnnotationStore(tmp_path / "annotations" / "scenes", scenes.types)
    with running_server(create_app(scenes, store, set_name="scenes")) as url:
        open_and_start(browser, url, "Ana Lima")
        wait_for(browser, lambda d: text_of(d, "progress").startswith("1 of 4"))
        canvas = browser.find_element("id", "canvas")
        for x, y in [*DRAWN, DRAWN[0]]:                     # the last click, on the first corner, closes it
            click_image_point(browser, canvas, x, y)
        assert text_of(browser, "region-count") == "1 region"
        browser.find_element("id", "type-fire").click()
        assert browser.find_element("id", "type-fire").get_attribute("aria-pressed") == "true"
        browser.find_element("id", "next").click()
        wait_for(browser, lambda d: text_of(d, "progress").startswith("2 of 4"))

        rows = [json.loads(x) for x in store.path.read_text(encoding="utf-8").splitlines()]
        assert len(rows) == 1
        row = rows[0]
        assert (row["scene_id"], row["annotator"], row["risk"], row["type"]) == ("0001", "Ana Lima", True, "fire")
        assert len(row["regions"]) == 1 and len(row["regions"][0]) == 3
        error = max(max(abs(x - gx), abs(y - gy)) for (x, y), (gx, gy) in zip(DRAWN, row["regions"][0]))
        print(f"largest corner error {error:.2f} px")
        assert error <= 2, (row["regions"][0], DRAWN)

        browser.find_element("id", "tool-brush").click()    # a brush stroke becomes polygons on the server
        from selenium.webdriver.common.action_chains import ActionChains
        canvas = browser.find_element("id", "canvas")
        ActionChains(browser).move_to_element_with_offset(canvas, -60, 0).click_and_hold().move_by_offset(40, 10) \
            .move_by_offset(40, 10).release().perform()
        wait_for(browser, lambda d: text_of(d, "region-count") == "1 region")
        browser.find_element("id", "undo").click()
        assert text_of(browser, "region-count") == "0 regions"

        browser.refresh()                                   # the name is remembered; the person resumes
        open_and_start(browser, url)
        assert browser.find_element("id", "annotator").get_attribute("value") == "Ana Lima"
        wait_for(browser, lambda d: text_of(d, "progress").startswith("2 of 4"))
        browser.find_element("id", "canvas").send_keys("\ue012")      # ArrowLeft: previous scene
        wait_for(browser, lambda d: text_of(d, "progress").startswith("1 of 4"))
        assert browser.find_element("id", "type-fire").get_attribute("aria-pressed") == "true"
        assert browser.find_element("id", "risk-yes").get_attribute("aria-pressed") == "true"
        assert text_of(browser, "region-count") == "1 region"
        errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
        assert not errors, errors
    assert len(store.rows()) == 1                           # going back without changes saved nothing new


def test_model_maps_are_hidden_unless_asked_and_then_overlay_the_picture(tmp_path, browser):
    from annotation.scenes import scenes_from_run
    from annotation_fakes import BOXES, write_run_of

    run_dir = write_run_of(write_scene_json(tmp_path / "scenes"), tmp_path / "scores")
    scenes = scenes_from_run(run_dir)
    store = AnnotationStore(tmp_path / "annotations" / "run-1", scenes.types)
    x0, y0, x1, y1 = BOXES["0001"]
    probe = f"return Array.from(document.getElementById('canvas').getContext('2d').getImageData({(x0 + x1) // 2}, {(y0 + y1) // 2}, 1, 1).data);"
    with running_server(create_app(scenes, store, set_name="run-1")) as url:
        open_and_start(browser, url, "Ben")
        wait_for(browser, lambda d: text_of(d, "progress").startswith("1 of 4"))
        assert not browser.find_element("id", "model-box").is_displayed()
    with running_server(create_app(scenes, store, set_name="run-1", show_model=True)) as url:
        open_and_start(browser, url, "Ben")
        wait_for(browser, lambda d: text_of(d, "progress").startswith("1 of 4"))
        before = browser.execute_script(probe)
        browser.find_element("id", "model-fire").click()      # the stove's fire map (0.8) over the picture
        wait_for(browser, lambda d: d.execute_script(probe) != before)
        assert browser.execute_script(probe)[:3] != before[:3]
