"""The whole pipeline in one plain-Python sequence (what ``homerisk demo`` runs).

Embedded default (everything generated, and said so): a synthetic NEISS-style export → ingest →
priors → synthetic scenes written in the NYU labeled-file layout → score → annotations by
simulated people from the scenes' ground-truth hazards → evaluate → report. With real inputs
(``neiss``, ``nyu``, ``frames``) the same steps run on them; real scenes have no annotations, so
evaluation runs only when an annotation file is given. Prefect-free: the flows wrap these calls.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Callable, Sequence

import pandas as pd

from demo_data.annotators import simulate_annotators
from demo_data.household import write_demo_household
from demo_data.neiss import write_neiss_export
from demo_data.scenes import demo_hazards, write_demo_mat
from estimator.household import HOUSEHOLD_POPULATIONS, HouseholdPrior, read_household, with_baselines
from estimator.runs import write_run
from estimator.scoring import Scorer
from estimator.sources import load_scenes
from evaluation.annotations import aggregate, read_annotations, write_annotations
from evaluation.evaluate import evaluate_run
from evaluation.metrics import constant_call
from priors.build import build_priors
from priors.store import PriorStore
from reports.build import write_report
from warehouse.errors import UserError
from warehouse.home import Home
from warehouse.ingest import ingest_files

STAGES = ("export", "ingest", "priors", "scenes", "score", "annotations", "evaluate", "report")
DEMO_REPORTS = 3000          # synthetic NEISS reports: a few thousand, seconds to build
DEMO_SEED = 7
DEMO_ANNOTATORS = 5


def run_demo(home: Home, *, neiss: Sequence[str | Path] = (), nyu: str | Path | None = None,
             frames: str | Path | None = None, annotations: str | Path | None = None,
             profile: str | None = None, codes: str | Path | None = None, n_reports: int = DEMO_REPORTS,
             seed: int = DEMO_SEED, stage: Callable[[str], None] | None = None) -> dict:
    """Run every stage into ``home``; returns ``version``, ``run``, ``report`` and what each stage did."""
    stage = stage or (lambda name: None)
    synthetic_neiss = not neiss
    synthetic_scenes = nyu is None and frames is None
    out: dict = {"synthetic": {"neiss": synthetic_neiss, "scenes": synthetic_scenes,
                               "annotations": synthetic_scenes and annotations is None}}
    home.root.mkdir(parents=True, exist_ok=True)

    stage("export")
    if synthetic_neiss:
        home.inbox.mkdir(parents=True, exist_ok=True)
        export = home.inbox / f"synthetic_neiss_{n_reports}_seed{seed}.csv"
        write_neiss_export(export, n_reports, seed, style="yearly")   # numeric codes, as CPSC publishes
        neiss = [export]
        profile = profile or "neiss"
    files = [Path(f) for f in neiss]
    for f in files:
        if not f.is_file():
            raise UserError(f"NEISS file {f} does not exist.")

    stage("ingest")

    batches = ingest_files(home.warehouse, files, profile or "neiss-decoded", codes=codes)
    out["batches"] = [{k: b.get(k) for k in ("file", "rows_read", "rows_loaded", "rows_rejected", "rows_duplicate",
                                             "skipped")} for b in batches]

    stage("priors")

    built = build_priors(home.warehouse, home.priors, populations=HOUSEHOLD_POPULATIONS,   # for the household
                         batches=[b["batch_id"] for b in batches])                      # what it ingested, only
    version = built["version"]
    prior = PriorStore(home.priors).load(version)
    out.update(version=version, published=built["published"], objects=built.get("objects"), pairs=built.get("pairs"))

    stage("scenes")

    sources: list[Path] = []
    if synthetic_scenes:
        home.inbox.mkdir(parents=True, exist_ok=True)
        sources.append(write_demo_mat(home.inbox / "synthetic_nyu_depth_v2_labeled.mat"))
    else:
        sources.extend(Path(p) for p in (nyu, frames) if p is not None)
    scenes = [scene for source in sources for scene in load_scenes(source)]
    if not scenes:
        raise UserError(f"No scene was found in {', '.join(map(str, sources))}.")

    stage("score")

    scorer = Scorer(prior)
    results = [scorer.score(scene) for scene in scenes]
    source_text = str(sources[0]) if len(sources) == 1 else ", ".join(map(str, sources))
    run_dir = Path(write_run(home.scores, results, prior_version=version,
                             params={"types": list(prior.types), "demo": True, "synthetic_scenes": synthetic_scenes},
                             source=source_text))
    modes = list(json.loads((run_dir / "run.json").read_text(encoding="utf-8"))["modes"])
    out.update(run=run_dir.name, run_dir=str(run_dir), scenes=len(scenes), modes=modes, primary_mode=modes[0])
    household_dir = _score_household(home, prior, scenes, version, source_text, synthetic_scenes)
    meta = json.loads((household_dir / "run.json").read_text(encoding="utf-8"))
    out.update(household_run=household_dir.name, household=meta["household"])

    stage("annotations")
    if annotations is None and synthetic_scenes:
        annotations = _simulated_annotations(scenes, prior.types, run_dir / "annotations.jsonl", seed)
    out["annotations"] = str(annotations) if annotations else None

    stage("evaluate")
    if annotations:
        ev = evaluate_run(run_dir, annotations, fit_thresholds=True)   # per-type thresholds, cross-validated
        # primary mode (run.json modes[0]) first, whatever order the scorer was given
        out["evaluation"] = {"primary_mode": modes[0], "binary_accuracy": ev["binary_accuracy"], "roc_auc": ev["roc_auc"],
                             "per_mode": {m: ev["per_mode"][m]["binary"]["annotated_type"]["accuracy"]
                                          for m in modes if m in ev["per_mode"]},
                             "decisions": {m: decision_quality(ev["per_mode"][m]["binary"]["annotated_type"])
                                           for m in modes if m in ev["per_mode"]},
                             "type_accuracy": ev["type_accuracy"], "fleiss_kappa_type": ev["agreement"]["fleiss_kappa_type"],
                             "fitted_thresholds": ev["thresholds_fit"]["thresholds"],
                             "cross_validated_accuracy": ev["thresholds_fit"]["cross_validated"]["accuracy"],
                             "held_out_calls": held_out_calls(run_dir, annotations, prior.types, ev["thresholds_fit"]),
                             **headline(ev, run_dir, modes)}

    stage("report")

    report = write_report(home.priors, version, home.reports, run_dir=run_dir, household_run=household_dir,
                          warehouse=home.warehouse)     # the notice says what is synthetic (inputs, scenes, annotators)
    out["report"] = str(report)
    out["prior_quality"] = _quality_summary(report.with_name("quality.json"), prior.manifest)
    return out


HELD_OUT = "thresholds fitted to the annotations, held out"
PRIOR_RULE = "the prior rule"


def headline(ev: dict, run_dir: Path, modes: Sequence[str]) -> dict:
    """What the demo headlines when the run has annotations: each mode's decisions by per-type
    thresholds fitted to them, held out (leave-one-scene-out: no scene's own annotations set the
    thresholds that decide it), the method's calibrated decision; the prior rule's stay beside
    them. Per scene of the primary mode: the types it is risky for (largest margin over its own
    threshold first; the first is its type) and the prior rule's types beside them."""
    held = {m: decision_quality(ev["per_mode"][m]["held_out"]["binary"]["annotated_type"])
            for m in modes if "held_out" in ev["per_mode"].get(m, {})}
    if not held:
        return {"decided_by": PRIOR_RULE}
    decided = pd.read_parquet(run_dir / "scenes.parquet")
    decided = decided[decided["risky"].astype(bool)]
    prior_risky = decided.groupby(decided["scene_id"].astype(str))["accident_type"].agg(list).to_dict()
    calls = [{"scene": c["scene_id"], **{k: c[k] for k in ("human_risk", "human_type", "annotators", "risk_votes",
                                                            "type_votes")},
              "risky_for": [{"type": t, "activation": c["activation"][t], "threshold": c["thresholds"][t],
                             "margin": c["margin"][t]} for t in c["risky_for"]],
              "type": c["type"], "prior_rule_risky_for": prior_risky.get(c["scene_id"], [])}
             for c in ev["per_mode"][modes[0]]["held_out"]["scenes"]]
    return {"decided_by": HELD_OUT, "decisions_held_out": held, "scene_calls": calls}


def held_out_calls(run_dir: Path, annotations, types, fit: dict) -> list[dict]:
    """The annotated risky scenes that the prior-rule thresholds miss for their annotated type but
    that every leave-one-scene-out fold's fitted threshold calls risky (so the call holds when the
    scene's own annotations are left out): ``scene, type, votes, annotators, activation,
    prior_threshold, fold_max``."""
    folds = (fit.get("cross_validated") or {}).get("fold_thresholds") or {}
    decided = pd.read_parquet(run_dir / "scenes.parquet")
    decided["scene_id"] = decided["scene_id"].astype(str)
    rows = decided.set_index(["scene_id", "accident_type"])
    out = []
    for sid, ref in aggregate(read_annotations(annotations, types), types).items():
        key = (sid, ref.type)
        if not ref.risk or key not in rows.index or ref.type not in folds:
            continue
        row = rows.loc[key]
        if not bool(row["risky"]) and float(row["max_risk"]) > folds[ref.type]["max"]:
            out.append({"scene": sid, "type": ref.type, "votes": ref.type_votes.get(ref.type, 0),
                        "annotators": ref.annotators, "activation": float(row["max_risk"]),
                        "prior_threshold": float(row["threshold"]), "fold_max": float(folds[ref.type]["max"])})
    return out


def decision_quality(binary: dict) -> dict:
    """A mode's scene decisions against the reference: accuracy, the confusion counts, ROC AUC, and
    ``constant`` ("risky" / "not risky") when the mode gives every scene the same call, so that its
    accuracy is only the share of scenes of that kind."""
    c = binary["confusion"]
    return {"accuracy": binary["accuracy"], "tp": c["tp"], "fn": c["fn"], "fp": c["fp"], "tn": c["tn"],
            "roc_auc": binary.get("roc_auc"), "constant": constant_call(c)}


def _score_household(home: Home, prior, scenes, version: str, source: str, synthetic_scenes: bool) -> Path:
    """The same scenes scored for the demo's household (a toddler and an older adult), with the
    ``all`` baseline beside it: the run the report's household section reads."""
    household = read_household(write_demo_household(home.inbox / "demo_household.toml"))
    scorer = Scorer(HouseholdPrior(prior, household))
    results = with_baselines(scorer, scenes, lambda items: (scorer.score(scene) for scene in items))
    return Path(write_run(home.scores, results, prior_version=version, source=source,
                          params={"types": list(prior.types), "demo": True, "synthetic_scenes": synthetic_scenes}))


def _quality_summary(path: Path, manifest: dict) -> dict | None:
    """Overall held-out log-loss of the version's smoothing mode and of the base rate (from the report's figures)."""
    if not path.is_file():
        return None
    figures = json.loads(path.read_text(encoding="utf-8"))
    mode = (manifest.get("params") or {}).get("smoothing") or "laplace"
    log_loss = figures.get("log_loss") or {}
    pick = lambda m: (log_loss.get(m) or {}).get("overall")
    return {"mode": mode, "log_loss": pick(mode), "base_rate_log_loss": pick("base_rate"), "cases": figures.get("cases")}


def _simulated_annotations(scenes, types, path: Path, seed: int) -> Path:
    """Simulated annotators from the synthetic scenes' ground truth (see evaluation.annotations)."""
    truths = [demo_hazards(scene.scene_id) for scene in scenes]
    return write_annotations(path, simulate_annotators(truths, types, annotators=DEMO_ANNOTATORS, seed=seed))
