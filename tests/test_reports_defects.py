"""The report as a person sees it: no Python reprs, parameters as given, nothing over the margin,
names on the RGB picture that neither overlap nor leave it, no rows for options not given, and
calibration legends beside the lines."""
from __future__ import annotations

import json
import re

from evaluation_fakes import FAKE_REPORTS, publish_fake_prior, standard_case
from reports import charts
from reports.build import write_report

POPULATIONS = [{"name": "all", "locations": None, "age_min": None, "age_max": None, "sexes": None},
               {"name": "home", "locations": ["home"], "age_min": None, "age_max": None, "sexes": None}]


def _two_versions(tmp_path):
    priors = tmp_path / "priors"
    publish_fake_prior(priors, FAKE_REPORTS, file="neiss_2019.csv", tag="a", min_share=0.001)
    second = publish_fake_prior(priors, FAKE_REPORTS + [(["knife"], {"cut"})] * 3, file="neiss_2020.csv", tag="b",
                                min_share=0.0005, params={"populations": POPULATIONS})
    return priors, second


def _cell(html, name):
    return re.findall(rf"<tr><td>{re.escape(name)}</td><td>([^<]*)</td>", html)


def test_changes_and_parameters_read_as_given(tmp_path):
    priors, second = _two_versions(tmp_path)
    run_dir, _ = standard_case(tmp_path)
    meta = json.loads((run_dir / "run.json").read_text())
    meta["params"].update(frames=None, depth=None, classes=None, k_neighbours=0.0005)     # options not given: null
    (run_dir / "run.json").write_text(json.dumps(meta))
    html = write_report(priors, second, tmp_path / "reports", run_dir=run_dir).read_text()
    md = (tmp_path / "reports" / second / "index.md").read_text()
    for text in (html, md):
        assert "{'" not in text and "{&#39;" not in text and "'name'" not in text and "&#39;name&#39;" not in text
    assert _cell(html[html.index('id="lineage"'):html.index('id="changes"')], "min_share") == ["0.0005"]  # exactly
    changes = html[html.index('id="changes"'):html.index('id="objects"')]
    assert "<td>min_share</td><td>0.001</td><td>0.0005</td>" in changes
    assert "<td>populations</td><td>–</td><td>all, home</td>" in changes
    assert "| min_share | 0.0005 |" in md and "| populations | – | all, home |" in md
    run = html[html.index('id="run"'):html.index('id="scenes"')]
    assert "<th>frames</th>" not in run and "<th>depth</th>" not in run and "<th>classes</th>" not in run
    assert "<th>k_neighbours</th><td>0.0005</td>" in run


def test_names_on_the_picture_stay_inside_and_apart():
    size = (320, 240)
    boxes = [("refrigerator", (600, 100, 640, 300)), ("picture", (0, 0, 30, 30)),      # at the right and top-left edges
             ("cabinet", (100, 200, 140, 260)), ("counter", (100, 200, 140, 262)),     # the same place
             ("towel", (104, 204, 136, 258)), ("stove", (0, 470, 40, 480))]
    places = charts.label_places(boxes, (0.5, 0.5), size)
    assert [label for label, _ in places] == [b[0] for b in boxes]
    for label, (x0, y0, x1, y1) in places:
        assert 0 <= x0 < x1 <= size[0] and 0 <= y0 < y1 <= size[1], label
        (tw, _), _ = charts.cv2.getTextSize(label, charts.FONT, charts.LABEL_SCALE, 1)
        assert x1 - x0 >= tw, label                                              # the whole name fits
    for i, (_, a) in enumerate(places):
        for _, b in places[i + 1:]:
            assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]), (a, b)


def test_calibration_legends_are_beside_the_lines():
    bins = [{"mean_predicted": x / 10 + 0.05, "observed": x / 10, "cases": 5} for x in range(10)]
    modes = {m: bins for m in ("laplace", "empirical-bayes", "raw", "base_rate", "singles")}
    fig = charts.calibration_figure({"single objects": modes, "object pairs": modes}, {"single objects": "laplace"},
                                    baselines=("raw", "base_rate", "singles"))
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    width, height = fig.canvas.get_width_height()
    for ax in fig.axes:
        legend = ax.get_legend().get_window_extent(renderer)
        frame = ax.get_window_extent(renderer)
        assert not legend.overlaps(frame), (legend, frame)
        assert legend.x1 <= width and legend.y0 >= 0                              # not cut off either
    charts.plt.close(fig)


def test_the_lineage_tables_stay_within_the_page(tmp_path):
    """In a browser 1000 px wide nothing of the lineage goes past the right margin."""
    from test_annotation_browser import chromium

    priors, second = _two_versions(tmp_path)
    html = write_report(priors, second, tmp_path / "reports")
    driver = chromium(tmp_path / "chromium-profile")
    try:
        driver.set_window_size(1000, 900)
        driver.get(html.as_uri())
        overflow = driver.execute_script("""
            const main = document.querySelector('main').getBoundingClientRect();
            const lineage = document.getElementById('lineage').nextElementSibling;
            return [...lineage.querySelectorAll('table')].map(t => t.getBoundingClientRect().right - main.right);""")
        assert overflow and max(overflow) <= 0, overflow
        assert driver.execute_script("return document.documentElement.scrollWidth <= window.innerWidth")
    finally:
        driver.quit()


def test_the_top_down_panels_have_a_scale_bar_in_metres():
    """The report's top-down panels carry the costmap preview's scale bar, at the panel's own pixels per metre."""
    import cv2
    import numpy as np

    from estimator.scale_bar import STRIP_PX, bar_length
    from navigation_scenes import box_scene
    from reports.run_section import topdown_maps

    scene = box_scene()
    heat = np.where(scene.instance_map == 1, 0.8, 0.0).astype(np.float32)
    pictures, px_per_m = topdown_maps(scene, {"fire": heat}, ["fire"], {"fire": 0.5})
    picture = pictures["fire"]
    w, h = charts.PANEL
    fitted = min(w / picture.shape[1], (h - STRIP_PX) / picture.shape[0])
    metres, length = bar_length(px_per_m * fitted)
    assert abs(length - metres * px_per_m * fitted) <= 0.5 and length >= 20
    panel = charts.topdown_panel(picture, px_per_m)
    assert panel.shape == (h, w, 3)
    xs = np.flatnonzero(panel[h - STRIP_PX + 12].max(axis=1) < 60)
    assert xs.size and xs[0] == 8 and xs[-1] - xs[0] + 1 >= length           # the bar (then its label's dark pixels)
    assert (panel[h - STRIP_PX + 12, 8:8 + length].max(axis=1) < 60).all()
    # the scene grid draws it in the top-down cell (below the RGB/human column, the before and after rows)
    jpeg = charts.scene_grid("box", None, {"fire": heat}, {"damped": {"fire": heat}}, ["fire"], topdown=pictures,
                             topdown_px_per_m=px_per_m)
    grid = cv2.cvtColor(cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    top = 2 * (h + charts.TITLE_PX) + charts.TITLE_PX
    cell = grid[top:top + h, w + 6:2 * w + 6]
    assert np.abs(cell.astype(int) - panel.astype(int)).mean() < 6
    assert (cell[h - STRIP_PX + 12, 8:8 + length].max(axis=1) < 90).all()
