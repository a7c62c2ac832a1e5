"""``priors evaluate --oracle``: the bounds below the held-out priors (priors.oracle)."""
from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner

from flows.cli import cli
from priors import oracle
from priors.evaluate import evaluate_priors
from test_priors_evaluate import synthetic
from priors_fakes import make_warehouse, write_vocabulary


def test_bounds_by_hand():
    """Object 0: 1 of 4 cases hit, object 1: 0 of 2. Raw in-sample = each object's own rate;
    Miller–Madow adds ½ per (object, type) with both outcomes, over cases × types (6 × 1)."""
    keys = np.array([0, 0, 0, 0, 1, 1])
    y = np.array([[1.0], [0.0], [0.0], [0.0], [0.0], [0.0]])
    out = oracle.bounds(keys, y, 2, reference=0.5)
    raw = -(np.log(0.25) + 3 * np.log(0.75)) / 6          # object 1's zeros cost -log(1 - 1e-6) ≈ 0
    assert out["in_sample"]["raw"] == pytest.approx(raw, abs=1e-5)
    assert out["true_rates"] == pytest.approx(raw + 0.5 / 6, abs=1e-5)
    assert out["room_percent"]["in_sample"] == pytest.approx(100 * (1 - out["in_sample"]["raw"] / 0.5))
    assert out["in_sample"]["raw"] <= out["in_sample"]["empirical-bayes"]
    assert "hierarchical" not in out


def test_oracle_sits_between_the_truth_and_the_held_out_priors(tmp_path):
    """On reports drawn from known rates: raw in-sample < the true-rate estimate < held-out priors,
    and the in-sample fits of the smoothing modes sit above the raw rates."""
    reports, vocab = synthetic(n_reports=4000, seed=3)
    db = tmp_path / "w.duckdb"
    make_warehouse(db, reports)
    out = evaluate_priors(db, vocabulary=write_vocabulary(tmp_path / "v.csv", vocab), folds=4, oracle=True)
    o = out["oracle"]["objects"]
    held_out = out["log_loss"]["empirical-bayes"]["overall"]
    assert o["reference"] == held_out and "pairs" in out["oracle"] and "population" not in out["oracle"]
    assert o["in_sample"]["raw"] < o["true_rates"] < held_out
    assert o["in_sample"]["raw"] < o["in_sample"]["hierarchical"]
    assert 0 < o["room_percent"]["true_rates"] < o["room_percent"]["in_sample"]
    # by support: the bins hold every case and add up to the held-out and the true-rate losses
    bins = o["by_support"]
    assert sum(b["cases"] for b in bins) == out["cases"]
    assert sum(b["empirical-bayes"] for b in bins) == pytest.approx(held_out)
    assert sum(b["hierarchical"] for b in bins) == pytest.approx(out["log_loss"]["hierarchical"]["overall"])
    assert sum(b["true_rates"] for b in bins) == pytest.approx(o["true_rates"])
    assert all(b["true_rates"] < b["empirical-bayes"] for b in bins if b["cases"])


def test_cli_prints_the_oracle_lines_and_json(tmp_path):
    reports, vocab = synthetic(n_reports=600, n_objects=30, seed=5)
    home = tmp_path / "home"
    home.mkdir()
    make_warehouse(home / "warehouse.duckdb", reports)
    v = write_vocabulary(tmp_path / "v.csv", vocab)
    args = ["priors", "evaluate", "--home", str(home), "--vocabulary", str(v), "--folds", "3", "--oracle"]
    text = CliRunner().invoke(cli, args + ["--population", "all"])
    assert text.exit_code == 0, text.output
    assert "oracle objects: held-out reference" in text.output and "oracle population:" in text.output
    assert "objects of training total 0–20:" in text.output
    as_json = CliRunner().invoke(cli, args + ["--json"])
    assert as_json.exit_code == 0, as_json.output
    assert set(json.loads(as_json.output)["oracle"]) == {"objects", "pairs"}
    plain = CliRunner().invoke(cli, args[:-1] + ["--json"])
    assert "oracle" not in json.loads(plain.output)
