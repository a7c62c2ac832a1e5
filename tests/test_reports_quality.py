"""Prior quality in the report: computed from the warehouse through ``priors.evaluate``, cached beside
the report, a table per mode and a calibration chart; figures of another version refused; excluded
objects shown among the top objects, marked."""
from __future__ import annotations

import json
import re

import pytest

from evaluation_fakes import FAKE_REPORTS, publish_fake_prior, standard_case
from priors.build import build_priors
from priors.evaluate import evaluate_priors
from reports.build import write_report
from reports.prior_section import top_objects
from warehouse.errors import UserError


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """A real warehouse (400 synthetic NEISS reports) and a version built from it."""
    from warehouse.ingest import ingest_files
    from demo_data.neiss import write_neiss_export

    root = tmp_path_factory.mktemp("quality")
    export = root / "synthetic_neiss_400.csv"
    write_neiss_export(export, 400, 3, style="yearly")
    ingest_files(root / "warehouse.duckdb", [export], "neiss")
    version = build_priors(root / "warehouse.duckdb", root / "priors", smoothing="empirical-bayes",
                           pair_smoothing="shrunk")["version"]
    return root, version


def test_report_computes_prior_quality_and_caches_it(built, tmp_path):
    root, version = built
    path = write_report(root / "priors", version, tmp_path / "reports", warehouse=root / "warehouse.duckdb")
    html = path.read_text()
    expected = evaluate_priors(root / "warehouse.duckdb", priors_dir=root / "priors", version=version)
    assert 'id="quality"' in html and "Calibration of the held-out predictions" in html
    # the table carries the figures of every mode and baseline, the version's own modes marked
    for mode in ("laplace", "empirical-bayes", "raw", "base_rate"):
        assert f"{expected['log_loss'][mode]['overall']:.4f}" in html and f"{expected['brier'][mode]['fire']:.4f}" in html
    assert "empirical-bayes (this version)" in html and "shrunk/empirical-bayes (this version)" in html
    assert html.count("data:image/png;base64,") == 2 + 1         # top objects, top pairs, calibration
    cached = json.loads(path.with_name("quality.json").read_text())
    assert cached["version"] == version and cached["log_loss"] == expected["log_loss"]
    md = path.with_name("index.md").read_text()
    assert "## Prior quality" in md and "(this version)" in md and (path.parent / "pictures" / "calibration.png").is_file()
    # a second report of the version reuses the cached figures: it needs no warehouse any more
    again = write_report(root / "priors", version, tmp_path / "reports", warehouse=tmp_path / "gone.duckdb")
    assert f"{expected['log_loss']['laplace']['overall']:.4f}" in again.read_text()


def test_calibration_chart_has_one_line_per_mode_and_the_diagonal(built):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    from reports import charts

    root, version = built
    figures = evaluate_priors(root / "warehouse.duckdb", priors_dir=root / "priors", version=version)
    calls = []
    original = plt.Axes.plot
    plt.Axes.plot = lambda self, *a, **k: calls.append(k.get("label")) or original(self, *a, **k)
    try:
        data = charts.calibration_chart({"single objects": figures["calibration"]}, {"single objects": "laplace"},
                                        baselines={"raw", "base_rate"})
    finally:
        plt.Axes.plot = original
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert calls == ["perfect calibration", "laplace (this version)", "empirical-bayes", "hierarchical",
                     "raw (baseline)", "base_rate (baseline)"]


def test_quality_figures_of_another_version_are_refused(tmp_path):
    priors = tmp_path / "priors"
    version = publish_fake_prior(priors, FAKE_REPORTS)
    with pytest.raises(UserError, match=f"of version v-other, not of the report's version {version}"):
        write_report(priors, version, tmp_path / "reports", prior_quality={"version": "v-other", "log_loss": {}})
    with pytest.raises(UserError, match="of no prior version"):
        write_report(priors, version, tmp_path / "reports", prior_quality={"log_loss": {"laplace": {"overall": 0.5}}})
    assert not (tmp_path / "reports" / version).exists()


def test_report_without_a_usable_warehouse_says_why(tmp_path):
    priors = tmp_path / "priors"
    version = publish_fake_prior(priors, FAKE_REPORTS)
    html = write_report(priors, version, tmp_path / "reports", warehouse=tmp_path / "absent.duckdb").read_text()
    assert "Not shown: no warehouse at" in html and "absent.duckdb" in html
    assert not (tmp_path / "reports" / version / "quality.json").exists()


def test_top_objects_include_excluded_ones_marked(tmp_path):
    from priors.store import PriorStore

    priors = tmp_path / "priors"
    publish_fake_prior(priors, FAKE_REPORTS)          # min_share 0.2: the towel (4 of 23 reports) is excluded
    prior = PriorStore(priors).load("latest")
    fire = top_objects(prior.object_risk, prior.types)["fire"]
    towel = next(r for r in fire if r["object"] == "towel")
    assert towel["excluded"] and "min_share" in towel["exclusion_reason"]
    assert [r["object"] for r in fire][:2] == ["stove", "towel"]       # by risk, excluded or not
    assert all(r["total"] > 0 for rows in top_objects(prior.object_risk, prior.types).values() for r in rows)
    html = write_report(priors, "latest", tmp_path / "reports").read_text()
    section = html[html.index('id="objects"'):html.index('id="pairs"')]
    assert re.search(r'<tr class="excluded"><td>towel</td>', section)
    assert re.search(r"Excluded, so not propagated: .*<b>towel</b> \(share 0\.174 &lt; min_share 0\.2\)", section)
    md = (tmp_path / "reports" / prior.version / "index.md").read_text()
    assert "| towel (excluded) |" in md


def test_report_follows_the_runs_primary_mode(tmp_path):
    """run.json ``modes[0]`` is the primary mode, whatever it is: here damped before paper."""
    from evaluation.evaluate import evaluate_run
    from evaluation_fakes import write_fake_run

    priors = tmp_path / "priors"
    publish_fake_prior(priors, FAKE_REPORTS)
    _, annotations = standard_case(tmp_path)             # annotations of scenes s1–s3 (60 × 80)
    knife = {"label": "knife", "box": (50, 40, 70, 50), "initial": {"cut": 0.9, "fire": 0.0, "fall": 0.0},
             "final": {"cut": 0.95, "fire": 0.0, "fall": 0.05}}
    run_dir = write_fake_run(tmp_path / "scores2", {s: {"shape": (60, 80), "objects": [knife]} for s in ("s1", "s2", "s3")},
                             modes=("damped", "paper"))
    evaluate_run(run_dir, annotations)
    html = write_report(priors, "latest", tmp_path / "reports", run_dir=run_dir).read_text()
    assert "(pictures and tables below: <b>damped</b>)" in html
    assert "<th>after damped</th><th>after paper</th>" in html
    assert "<td><b>damped</b> (primary)</td>" in html
    assert html.index("<td><b>damped</b> (primary)</td>") < html.index("<td><b>paper</b></td>")
