"""Take the README's screenshot of the annotation app: the demo's first room (towel beside a stove),
the towel's hazard polygon drawn with the mouse and "fire" marked, in headless chromium.

    .venv/bin/python docs/images/screenshot_annotate.py      # → docs/images/annotate.png

Needs chromium + chromedriver (as tests/test_annotation_browser.py, whose helpers it uses)."""
from __future__ import annotations

import io
import sys
import tempfile
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))

from annotation.app import create_app  # noqa: E402
from annotation.scenes import scenes_from_source  # noqa: E402
from annotation.server import running_server  # noqa: E402
from annotation.store import AnnotationStore  # noqa: E402
from demo_data.scenes import demo_hazards, demo_scenes  # noqa: E402
from test_annotation_browser import chromium, click_image_point, open_and_start, wait_for  # noqa: E402

OUT = Path(__file__).with_name("annotate.png")


def main() -> None:
    scenes = scenes_from_source(demo_scenes())
    towel = next(o for h in demo_hazards("0001")["hazards"] for o in h["objects"] if o["role"] == "hazard")
    with tempfile.TemporaryDirectory() as tmp:
        store = AnnotationStore(Path(tmp) / "demo", scenes.types)
        driver = chromium(Path(tmp) / "profile")
        try:
            driver.set_window_size(1010, 720)
            with running_server(create_app(scenes, store, set_name="demo")) as url:
                open_and_start(driver, url, "Ana")
                wait_for(driver, lambda d: d.find_element("id", "progress").text.startswith("1 of"))
                canvas = driver.find_element("id", "canvas")
                polygon = towel["polygons"][0]
                for x, y in [*polygon, polygon[0]]:
                    click_image_point(driver, canvas, x, y)
                driver.find_element("id", "type-fire").click()
                png = driver.get_screenshot_as_png()
        finally:
            driver.quit()
    image = Image.open(io.BytesIO(png)).convert("RGB").quantize(colors=128)    # a palette PNG stays small
    image.save(OUT, optimize=True)
    print(f"{OUT} ({OUT.stat().st_size // 1024} KiB, {image.width}×{image.height})")


if __name__ == "__main__":
    main()
