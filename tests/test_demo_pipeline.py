"""``homerisk demo`` end to end in a temp home: generated data (always) and the real samples
(when ../shared/data exists)."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd
from click.testing import CliRunner

from flows.cli import cli
from flows.cli.demo import render


def _run(args):
    result = CliRunner().invoke(cli, ["demo", *args, "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)


def test_demo_on_generated_data(home):
    out = _run(["--home", str(home)])
    assert set(out) >= {"version", "run", "report"} and all(out["synthetic"].values())
    batch = out["batches"][0]
    assert batch["rows_read"] == batch["rows_loaded"] + batch["rows_rejected"] + batch["rows_duplicate"]
    assert batch["rows_rejected"] > 0                       # the export's malformed rows end in quarantine
    run_dir = home / "scores" / out["run"]
    assert (run_dir / "annotations.jsonl").is_file() and (run_dir / "evaluation.json").is_file()
    scenes = pd.read_parquet(run_dir / "evaluation_scenes.parquet")
    assert set(scenes["mode"]) == {"paper", "damped"} and scenes["scene_id"].nunique() == out["scenes"] == 6
    assert 0.0 <= out["evaluation"]["binary_accuracy"] <= 1.0
    report = Path(out["report"])
    assert report == home / "reports" / out["version"] / "index.html"
    html = report.read_text()
    assert "Synthetic data." in html and "Evaluation against human annotation" in html
    banner = html[html.index('id="synthetic"'):html.index("</div>", html.index('id="synthetic"'))]
    assert "synthetic_neiss_3000_seed7.csv" in banner and "scored scenes are generated" in banner
    assert "simulated annotators (sim1, sim2, sim3, sim4, sim5)" in banner
    assert json.loads((home / "priors" / "manifests" / f"{out['version']}.json").read_text())["inputs"][0]["synthetic"]
    # 2 prior charts + calibration + confusion + ROC; the 6 scenes, and each beside the household's maps
    assert html.count("data:image/png;base64,") == 2 + 1 + 1 + 1 and html.count("data:image/jpeg;base64,") == 6 + 6
    household = json.loads((home / "scores" / out["household_run"] / "run.json").read_text())
    assert [(r["name"], r["population"]) for r in out["household"]] == [("Mia", "home-under-5"),
                                                                        ("Grandpa", "home-65-plus")]
    assert household["household"] == out["household"] and household["baseline"]["population"] == "all"
    assert "Household against population all" in html and "for Mia (2)" in html
    assert 'id="quality"' in html and "laplace (this version)" in html and (report.parent / "quality.json").is_file()
    primary = json.loads((run_dir / "run.json").read_text())["modes"][0]
    assert out["primary_mode"] == primary == out["evaluation"]["primary_mode"]
    assert list(out["evaluation"]["per_mode"])[0] == primary
    assert f"(pictures and tables below: <b>{primary}</b>)" in html and f"<td><b>{primary}</b> (primary)</td>" in html
    assert "towel" in html and "stove" in html and "shown without the RGB" not in html
    text = render(out)
    assert text.startswith("Note: this demo runs on SYNTHETIC data")
    assert text.splitlines()[-1] == f"Report: {report}"
    assert f"primary {primary})" in text and f"simulated annotators: {primary} " in text and "(primary)" in text
    assert "prior quality (5-fold cross-validation" in text
    assert "scored them for the household: run " in text and "Mia (2) → home-under-5" in text
    for mode in out["modes"]:                                 # each mode: its confusion counts and its AUC
        line = next(x for x in text.splitlines() if x.startswith(f"  {mode}: "))
        assert re.search(r"\(TP \d+, FN \d+, FP \d+, TN \d+\)", line) and "ROC AUC" in line
    paper = next(x for x in text.splitlines() if x.startswith("  paper: "))
    assert paper.startswith("  paper: calls every scene risky") and "only the share of risky scenes" in paper
    assert "calls every scene risky: its accuracy is only the share of such scenes" in html
    kitchen = [c for c in out["evaluation"]["held_out_calls"] if c["scene"] == "0001"]   # the stove and towel
    assert [(c["type"], c["votes"]) for c in kitchen] == [("fire", 5)]
    assert kitchen[0]["fold_max"] < kitchen[0]["activation"] < kitchen[0]["prior_threshold"]
    assert "scene 0001 (fire for 5 of 5 annotators): fire 0.71 is below the prior-rule threshold" in text


def test_the_demo_headlines_the_held_out_fitted_thresholds_and_its_kitchen_is_fire(home):
    """Where a run has annotations, the headline decision is the held-out fitted thresholds' (no scene's
    own labels set its threshold); the prior rule's stays beside it. The stove-and-towel kitchen is fire."""
    from flows.demo import HELD_OUT

    out = _run(["--home", str(home)])
    ev = out["evaluation"]
    assert ev["decided_by"] == HELD_OUT and set(ev["decisions_held_out"]) == set(out["modes"])
    kitchen = next(c for c in ev["scene_calls"] if c["scene"] == "0001")
    assert kitchen["human_type"] == "fire" and kitchen["type"] == "fire"
    assert "fire" in [r["type"] for r in kitchen["risky_for"]] and "fire" not in kitchen["prior_rule_risky_for"]
    assert all(r["activation"] > r["threshold"] for r in kitchen["risky_for"])
    damped = ev["decisions_held_out"][out["primary_mode"]]
    assert damped["tp"] + damped["fn"] == 5 and damped["accuracy"] >= ev["decisions"][out["primary_mode"]]["accuracy"]
    lines = render(out).splitlines()
    head = next(i for i, x in enumerate(lines) if x.startswith("decided by per-type thresholds fitted to the simulated "
                                                               "annotators, held out (leave-one-scene-out"))
    beside = next(i for i, x in enumerate(lines) if x.startswith("beside it, the prior rule"))
    assert head < beside and lines[head + 1].startswith(f"  {out['primary_mode']}, held out: accuracy ")
    assert any(x.startswith("  scene 0001 (fire for 5 of 5 annotators): risky for ") and x.endswith(
        ": fire (the largest margin over its own threshold, calibrated); by the prior rule risky for cut")
        for x in lines[head:beside])
    html = Path(out["report"]).read_text()
    assert ("Scene decisions</b>, decided by <b>thresholds fitted to the annotations, held out (leave-one-scene-out)</b> "
            "(each scene by the thresholds fitted on the other scenes") in html
    assert "→ <b>fire</b> (the largest margin over its own threshold)" in html


def test_the_summary_names_a_constant_call():
    from flows.demo import decision_quality

    always = decision_quality({"accuracy": 5 / 6, "roc_auc": 0.5, "confusion": {"tp": 5, "fp": 1, "fn": 0, "tn": 0}})
    skilled = decision_quality({"accuracy": 4 / 6, "roc_auc": 1.0, "confusion": {"tp": 3, "fp": 0, "fn": 2, "tn": 1}})
    assert always["constant"] == "risky" and skilled["constant"] is None
    out = {"synthetic": {"neiss": True, "scenes": True, "annotations": True}, "version": "v1", "published": True,
           "batches": [{"rows_loaded": 10, "rows_rejected": 1}], "scenes": 6, "run": "r1", "report": "/x/index.html",
           "modes": ["damped", "paper"], "primary_mode": "damped",
           "evaluation": {"primary_mode": "damped", "per_mode": {"paper": 5 / 6, "damped": 4 / 6},
                          "decisions": {"paper": always, "damped": skilled}}}
    lines = render(out).splitlines()
    assert lines[5] == ("  damped: accuracy 0.67: found 3 of 5 risky scenes, cleared 1 of 1 safe scenes "
                        "(TP 3, FN 2, FP 0, TN 1); ROC AUC 1.00")
    assert lines[6] == ("  paper: calls every scene risky (TP 5, FN 0, FP 1, TN 0): its accuracy 0.83 is only the share "
                        "of risky scenes (5 of 6), no skill (ROC AUC 0.50)")


def test_demo_summary_names_the_runs_primary_mode():
    """The summary follows run.json's ``modes[0]``, not the order of the evaluation's figures."""
    out = {"synthetic": {"neiss": True, "scenes": True, "annotations": True}, "version": "v1", "published": True,
           "batches": [{"rows_loaded": 10, "rows_rejected": 1}], "scenes": 6, "run": "r1", "report": "/x/index.html",
           "modes": ["damped", "paper"], "primary_mode": "damped",
           "evaluation": {"primary_mode": "damped", "per_mode": {"paper": 0.5, "damped": 0.83}}}
    lines = render(out).splitlines()
    assert lines[3] == "scored 6 scenes: run r1 (modes damped, paper; primary damped)"
    assert lines[4] == "binary accuracy against the simulated annotators: damped 0.83 (primary), paper 0.50"
    assert lines[-1] == "Report: /x/index.html"
    real = render({**out, "synthetic": {"neiss": False, "scenes": False, "annotations": False}, "evaluation": None})
    assert "collect them with `homerisk annotate --run r1`" in real


def test_demo_on_real_samples(home, neiss_1000, neiss_100, neiss_codes, nyu_frames):
    out = _run(["--home", str(home), "--neiss", str(neiss_1000), "--neiss", str(neiss_100),
                "--codes", str(neiss_codes), "--frames", str(nyu_frames)])
    assert out["synthetic"] == {"neiss": False, "scenes": False, "annotations": False}
    assert sum(b["rows_loaded"] for b in out["batches"]) == 1100 and out["scenes"] == 2
    assert out.get("evaluation") is None                    # real frames come without annotations
    html = Path(out["report"]).read_text()
    assert "Synthetic data." not in html and "Scene 0001" in html and "Scene 1407" in html
    assert "shown without the RGB" not in html and "could not be reloaded" not in html


def test_demo_has_a_home_of_its_own(tmp_path, monkeypatch):
    """``homerisk demo`` writes into ./var/demo, never into $HOMERISK_HOME (real work's home)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("HOMERISK_HOME", str(tmp_path / "real"))
    result = CliRunner().invoke(cli, ["demo", "--neiss", str(tmp_path / "absent.csv")])
    assert result.exit_code == 1 and "absent.csv" in result.stderr
    assert (tmp_path / "var" / "demo").is_dir() and not (tmp_path / "real").exists()
    assert "./var/demo" in CliRunner().invoke(cli, ["demo", "--help"]).output


def test_demo_refuses_a_missing_file(home):
    result = CliRunner().invoke(cli, ["demo", "--home", str(home), "--neiss", str(home / "absent.csv")])
    assert result.exit_code == 1 and "absent.csv" in result.stderr and "Traceback" not in result.output
