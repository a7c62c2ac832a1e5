"""The report as a user sees it: headless Debian chromium loads it without console errors and every
picture decodes (non-zero natural size). Skips cleanly when chromium or chromedriver is absent."""
from __future__ import annotations

import os
import shutil

import pytest

from evaluation.evaluate import evaluate_run
from evaluation_fakes import FAKE_REPORTS, publish_fake_prior, standard_case
from reports.build import write_report

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")


@pytest.fixture
def browser():
    if not CHROMIUM or not CHROMEDRIVER:
        pytest.skip("headless chromium/chromedriver not installed (apt-get install chromium chromium-driver)")
    webdriver = pytest.importorskip("selenium.webdriver")
    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1400,1000"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=webdriver.ChromeService(executable_path=CHROMEDRIVER), options=options)
    try:
        yield driver
    finally:
        driver.quit()


def test_report_renders_in_headless_chromium(tmp_path, browser):
    priors = tmp_path / "priors"
    publish_fake_prior(priors, FAKE_REPORTS)
    run_dir, annotations = standard_case(tmp_path)
    evaluate_run(run_dir, annotations)
    from priors.store import PriorStore
    from test_reports_build import fake_quality

    version = PriorStore(priors).resolve("latest")
    path = write_report(priors, version, tmp_path / "reports", run_dir=run_dir, prior_quality=fake_quality(version))

    browser.get(path.as_uri())
    assert browser.execute_script("return document.readyState") == "complete"
    assert "Household risk priors" in browser.title or "homerisk" in browser.title
    sizes = browser.execute_script(
        "return Array.from(document.images).map(i => [i.complete, i.naturalWidth, i.naturalHeight, i.alt]);")
    assert len(sizes) == 2 + 1 + 1 + 1 + 3      # prior charts, calibration, confusion, ROC, three scenes
    broken = [alt for complete, w, h, alt in sizes if not (complete and w > 0 and h > 0)]
    assert not broken, f"pictures that did not load: {broken}"
    errors = [e for e in browser.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
    assert not errors, errors
    shot = os.environ.get("HOMERISK_REPORT_SCREENSHOT")   # set it to look at the page yourself
    if shot:
        browser.set_window_size(1400, browser.execute_script("return document.body.scrollHeight"))
        browser.save_screenshot(shot)
