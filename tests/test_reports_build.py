"""Reports: a version alone, a version with a run and its evaluation, the Markdown twin, errors."""
from __future__ import annotations

import re

import pytest

from evaluation.evaluate import evaluate_run
from evaluation_fakes import FAKE_REPORTS, publish_fake_prior, standard_case
from reports.build import write_report
from warehouse.errors import UserError


def fake_quality(version, laplace=0.61, base=0.69):
    """Figures shaped as ``homerisk priors evaluate V --json`` prints them."""
    per = lambda x: {"overall": x, "cut": x + 0.01, "fire": x - 0.01, "fall": x}
    bins = [{"bin": [0.0, 0.1], "cases": 9, "mean_predicted": 0.05, "observed": 0.06},
            {"bin": [0.5, 0.6], "cases": 4, "mean_predicted": 0.55, "observed": 0.5}]
    return {"version": version, "folds": 5, "seed": 0, "params": {"k": 1.0, "types": ["cut", "fire", "fall"]},
            "reports": 23, "cases": 30, "pair_cases": 0,
            "log_loss": {"laplace": per(laplace), "base_rate": per(base)},
            "brier": {"laplace": per(laplace / 3), "base_rate": per(base / 3)},
            "pairs": {"log_loss": {"laplace": None}, "brier": {"laplace": None}, "calibration": {}},
            "calibration": {"laplace": bins, "base_rate": bins[:1]}}


def _pictures_in_md(md_path):
    return re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md_path.read_text())


def test_report_of_a_version_alone(tmp_path):
    priors = tmp_path / "priors"
    version = publish_fake_prior(priors, FAKE_REPORTS)
    path = write_report(priors, "latest", tmp_path / "reports")
    assert path == tmp_path / "reports" / version / "index.html"
    html = path.read_text()
    assert "Synthetic data." in html and "first published version" in html
    assert html.count("data:image/png;base64,") == 2          # top objects + top pairs
    assert "<td>knife</td>" in html and "stove + towel" in html
    assert "pillow" in html and "min_share" in html            # excluded, with its reason
    md = path.with_name("index.md")
    links = _pictures_in_md(md)
    assert links and all((path.parent / link).is_file() for link in links)
    assert "| knife |" in md.read_text()


def test_report_with_run_evaluation_and_diff(tmp_path):
    priors = tmp_path / "priors"
    first = publish_fake_prior(priors, FAKE_REPORTS, file="neiss_2019.csv", tag="a")
    second = publish_fake_prior(priors, FAKE_REPORTS + [(["knife"], {"cut"})] * 3, file="neiss_2020.csv", tag="b")
    run_dir, annotations = standard_case(tmp_path)
    evaluate_run(run_dir, annotations)
    path = write_report(priors, second, tmp_path / "reports", run_dir=run_dir,
                        prior_quality=fake_quality(second))
    html = path.read_text()
    assert "Synthetic data." not in html                       # real-looking inputs, real-looking run
    assert f"Compared with <b>{first}</b>" in html and "count 7 → 10" in html
    assert "Scene s1" in html and "Scene s3" in html and "Evaluation against human annotation" in html
    assert "laplace (this version)" in html and "0.6100" in html and "0.2300" in html and "0.6900" in html
    # PNG: 2 prior charts + calibration + the confusion figure + ROC; JPEG: the 3 scenes
    assert html.count("data:image/png;base64,") == 2 + 1 + 1 + 1 and html.count("data:image/jpeg;base64,") == 3
    assert "stove (+0.200)" in html                            # the fake fire edge: stove raised the towel
    md = path.with_name("index.md").read_text()
    assert "## Evaluation against human annotation" in md and "| paper |" in md
    assert all((path.parent / link).is_file() for link in _pictures_in_md(path.with_name("index.md")))
    # rewriting replaces the folder as a whole
    again = write_report(priors, second, tmp_path / "reports", synthetic=True)
    assert "Synthetic data." in again.read_text() and not list((tmp_path / "reports").glob(".*"))


def test_unknown_version_is_a_user_error(tmp_path):
    publish_fake_prior(tmp_path / "priors", FAKE_REPORTS)
    with pytest.raises(UserError, match="No prior version 'v404'"):
        write_report(tmp_path / "priors", "v404", tmp_path / "reports")


def test_long_runs_show_twelve_scenes_and_name_a_foreign_prior(tmp_path):
    from evaluation_fakes import write_fake_run

    priors = tmp_path / "priors"
    publish_fake_prior(priors, FAKE_REPORTS)
    box = {"label": "knife", "box": (5, 5, 20, 20), "initial": {"cut": 0.5, "fire": 0.0, "fall": 0.0},
           "final": {"cut": 0.6, "fire": 0.0, "fall": 0.0}}
    run_dir = write_fake_run(tmp_path / "scores", {f"k{i:02d}": {"shape": (30, 40), "objects": [box]} for i in range(14)},
                             modes=("paper",), prior_version="v-other")
    html = write_report(priors, "latest", tmp_path / "reports", run_dir=run_dir).read_text()
    assert "14 (12 shown)" in html and "Scene k11" in html and "Scene k12" not in html
    assert "not this report&#39;s version" in html or "not this report's version" in html
    assert "shown without the RGB" in html                     # the fake run's source cannot be reloaded


def test_report_shows_roles_and_cross_validated_accuracy_never_in_sample(tmp_path):
    import json

    import pandas as pd

    priors = tmp_path / "priors"
    version = publish_fake_prior(priors, FAKE_REPORTS)
    run_dir, annotations = standard_case(tmp_path)
    objects = pd.read_parquet(run_dir / "objects.parquet")
    objects["role"] = ["surface" if label == "towel" else "object" for label in objects["label"]]
    objects.to_parquet(run_dir / "objects.parquet", index=False)
    fitted = evaluate_run(run_dir, annotations, fit_thresholds=True)["thresholds_fit"]
    meta = json.loads((run_dir / "run.json").read_text())       # score the run "with" the fitted file
    meta["params"].update(thresholds=fitted["thresholds"], threshold=None, threshold_rule="file", surfaces="context",
                          thresholds_file={"path": fitted["path"], "annotations": fitted["annotations"],
                                           "cross_validated": fitted["cross_validated"]})
    (run_dir / "run.json").write_text(json.dumps(meta))
    ev = evaluate_run(run_dir, annotations)
    assert ev["thresholds_fit"]["in_sample"]
    md = write_report(priors, version, tmp_path / "reports", run_dir=run_dir).with_name("index.md").read_text()
    cv = fitted["cross_validated"]["accuracy"]
    assert f"cross-validated binary accuracy {cv:.3f}" in md and "in-sample and left out" in md
    row = next(line for line in md.splitlines() if line.startswith("| paper |"))
    assert row.split("|")[2].strip() == "–"                     # the in-sample accuracy is not printed
    assert "towel (surface)" in md and "surfaces: context" in md and "(file)" in md
