"""``homerisk evaluate --run RUN --annotations FILE [--fit-thresholds]``: a run's metrics against human annotation."""
from __future__ import annotations

import click

from estimator.run_folders import resolve_run
from flows.cli.common import command_options, emit
from warehouse.errors import UserError


def _fmt(value) -> str:
    return "n/a" if value is None else f"{value:.3f}"


def render(out: dict) -> str:
    """A few lines per mode for a person at a terminal."""
    agree = out["agreement"]
    lines = [f"run {out['run']}: {out['scenes']} annotated scenes, {agree['annotators']} annotators, "
             f"Fleiss' kappa risk {_fmt(agree['fleiss_kappa_risk'])}, type {_fmt(agree['fleiss_kappa_type'])}"]
    if out["missing_scenes"]:
        lines.append(f"  {len(out['missing_scenes'])} annotated scenes are not in the run and were left out")
    levels = (f"threshold {out['threshold']}" if out.get("threshold_scale", "raw") == "raw" else
              "thresholds " + ", ".join(f"{t} {v:.3f}" for t, v in out["thresholds"].items()))
    for mode, m in out["per_mode"].items():
        b = m["binary"]["annotated_type"]
        c = m["type"]["centroid"]
        lines.append(f"  [{mode}] binary accuracy {_fmt(b['accuracy'])} ({levels}), "
                     f"precision {_fmt(b['precision'])}, recall {_fmt(b['recall'])}, F1 {_fmt(b['f1'])}, "
                     f"ROC AUC {_fmt(b['roc_auc'])}")
        lines.append(f"  [{mode}] type accuracy (closest centroid) before {_fmt(c['before']['accuracy'])} → "
                     f"after {_fmt(c['after']['accuracy'])}; centroid distance after "
                     f"{_fmt(m['centroid_distance']['after']['euclidean_px']['mean'])} px; "
                     f"IoU@{m['iou']['threshold']} after {_fmt(m['iou']['after']['mean'])}")
        if "held_out" in m:
            h = m["held_out"]["binary"]["annotated_type"]
            k = h["confusion"]
            lines.append(f"  [{mode}] held out (each scene by the thresholds fitted on the other scenes): binary accuracy "
                         f"{_fmt(h['accuracy'])} (TP {k['tp']}, FN {k['fn']}, FP {k['fp']}, TN {k['tn']}), "
                         f"ROC AUC {_fmt(h['roc_auc'])}")
    fit = out.get("thresholds_fit")
    if fit and fit.get("cross_validated"):
        cv = fit["cross_validated"]
        shown = ", ".join(f"{t} {v:.3f}" for t, v in (fit.get("thresholds") or {}).items())
        lines.append(f"  fitted thresholds ({shown}): cross-validated ({cv['method']}, {cv['folds']} folds) "
                     f"binary accuracy {_fmt(cv['accuracy'])}" + (f"; written: {fit['path']}" if fit.get("in_sample") is False
                                                                  and "start" in fit else ""))
        if fit.get("in_sample"):
            lines.append("  (this run was scored with thresholds fitted on these annotations: its accuracy above is "
                         "in-sample; the cross-validated figure is the one to quote)")
    lines.append(f"written: {out['evaluation_json']}")
    return "\n".join(lines)


@click.command()
@click.option("--run", "run", required=True, help="Run id under $HOME/scores, `latest`, or a run folder.")
@click.option("--annotations", type=click.Path(dir_okay=False), required=True,
              help="Human annotation, JSON lines (DESIGN §7): a file, or the name of a set under $HOME/annotations.")
@click.option("--threshold", type=float, default=None,
              help="One scene decision threshold for every type (default: the run's per-type thresholds).")
@click.option("--iou-threshold", type=float, default=0.5, show_default=True, help="Binarise both maps at this level for IoU.")
@click.option("--fit-thresholds", is_flag=True, default=False,
              help="Fit per-type thresholds to the annotations (leave-one-scene-out cross-validated) and write them.")
@click.option("--thresholds-out", type=click.Path(dir_okay=False), default=None,
              help="Where --fit-thresholds writes its file (default: <run>/thresholds.json).")
@command_options()
def evaluate(run, annotations, threshold, iou_threshold, fit_thresholds, thresholds_out, home, as_json):
    """Metrics of a score run against human annotation, per propagation mode."""
    from evaluation.evaluate import evaluate_run  # lazy: keeps 'evaluate --help' from loading the core (~1.5 s)
    from annotation.store import find_annotations

    run_dir = resolve_run(home.scores, run)
    annotations = find_annotations(home.annotations, annotations)
    if thresholds_out and not fit_thresholds:
        raise UserError("--thresholds-out needs --fit-thresholds.")
    out = evaluate_run(run_dir, annotations, threshold=threshold, iou_threshold=iou_threshold,
                       fit_thresholds=fit_thresholds, thresholds_out=thresholds_out)
    out["evaluation_json"] = str(run_dir / "evaluation.json")
    out["evaluation_scenes"] = str(run_dir / "evaluation_scenes.parquet")
    emit(out, as_json, render)
