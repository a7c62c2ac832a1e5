"""``homerisk demo``: the whole pipeline end to end, on generated data unless real files are given."""
from __future__ import annotations

import click

from flows.cli.common import command_options, emit, show_progress

DEMO_HOME = "var/demo"       # the demo's own home: its generated data never meets real work's ($HOMERISK_HOME)
SYNTHETIC_NOTE = ("Note: this demo runs on SYNTHETIC data (a generated NEISS-style export, generated scenes and "
                  "simulated annotators); its numbers illustrate the method, not real homes.")


def _decisions(d: dict) -> str:
    """One mode's decision quality in words: what it found and missed, its confusion counts, its AUC."""
    risky, safe = d["tp"] + d["fn"], d["fp"] + d["tn"]
    auc = "n/a" if d.get("roc_auc") is None else f"{d['roc_auc']:.2f}"
    counts = f"TP {d['tp']}, FN {d['fn']}, FP {d['fp']}, TN {d['tn']}"
    if d.get("constant"):
        share = risky if d["constant"] == "risky" else safe
        return (f"calls every scene {d['constant']} ({counts}): its accuracy {d['accuracy']:.2f} is only the share "
                f"of {d['constant']} scenes ({share} of {risky + safe}), no skill (ROC AUC {auc})")
    return (f"accuracy {d['accuracy']:.2f}: found {d['tp']} of {risky} risky scenes, cleared {d['tn']} of {safe} "
            f"safe scenes ({counts}); ROC AUC {auc}")


PRIOR_RULE_TEXT = ("the prior rule (each type's threshold the 90th percentile of the version's single-object priors; "
                   "the decision without annotations)")


def _scene_call(c: dict) -> str:
    """One scene under the held-out thresholds: the types it is risky for, its type, the prior rule's."""
    human = (f"{c['human_type']} for {c['type_votes']} of {c['annotators']} annotators" if c["human_risk"]
             else f"no risk for {c['annotators'] - c['risk_votes']} of {c['annotators']} annotators")
    risky = ", ".join(f"{r['type']} {r['activation']:.2f} > {r['threshold']:.2f} (margin {r['margin']:.2f})"
                      for r in c["risky_for"])
    called = (f"risky for {risky}: {c['type']} (the largest margin over its own threshold, calibrated)" if c["risky_for"]
              else "not risky")
    prior = f"risky for {', '.join(c['prior_rule_risky_for'])}" if c["prior_rule_risky_for"] else "not risky"
    return f"  scene {c['scene']} ({human}): {called}; by the prior rule {prior}"


def render(out: dict) -> str:
    lines = []
    if any(out["synthetic"].values()):
        parts = [k for k, v in out["synthetic"].items() if v]
        lines.append(SYNTHETIC_NOTE if len(parts) == 3 else f"Note: synthetic {', '.join(parts)} (the rest is real data).")
    loaded = sum(b.get("rows_loaded") or 0 for b in out["batches"])
    rejected = sum(b.get("rows_rejected") or 0 for b in out["batches"])
    lines.append(f"ingested {len(out['batches'])} file(s): {loaded} reports loaded, {rejected} rows quarantined")
    lines.append(f"prior version {out['version']}" + ("" if out["published"] else " (already published)"))
    primary = out.get("primary_mode")
    modes = out.get("modes") or []
    lines.append(f"scored {out['scenes']} scenes: run {out['run']}"
                 + (f" (modes {', '.join(modes)}; primary {primary})" if primary else ""))
    if out.get("household"):
        from estimator.household import title  # lazy: keeps 'demo --help' from loading the core (~1 s)

        lines.append(f"scored them for the household: run {out['household_run']} ("
                     + "; ".join(f"{title(r)} → {r['population']}" for r in out["household"]) + ")")
    ev = out.get("evaluation")
    if ev:
        primary = ev.get("primary_mode", primary)
        order = [primary, *(m for m in ev["per_mode"] if m != primary)] if primary in ev["per_mode"] else list(ev["per_mode"])
        accuracy = lambda m: f"{ev['per_mode'][m]:.2f}" if ev["per_mode"][m] is not None else "n/a"
        whose = "the simulated annotators" if out["synthetic"].get("annotations") else "the annotations"
        held = ev.get("decisions_held_out") or {}
        fitted = []
        if ev.get("cross_validated_accuracy") is not None:
            shown = ", ".join(f"{t} {v:.2f}" for t, v in ev["fitted_thresholds"].items())
            fitted.append(f"per-type thresholds fitted to them ({shown}" + (" on all scenes, for `homerisk score "
                          "--thresholds`" if held else "") + "): leave-one-scene-out cross-validated accuracy "
                          f"{ev['cross_validated_accuracy']:.2f}")
        if held:
            lines.append(f"decided by per-type thresholds fitted to {whose}, held out (leave-one-scene-out: no scene's "
                         f"own annotations set the thresholds that decide it), the method's calibrated decision: "
                         + ", ".join(f"{m} {held[m]['accuracy']:.2f}" + (" (primary)" if m == primary else "")
                                     for m in order if m in held))
            lines.extend(f"  {m}, held out: {_decisions(held[m])}" for m in order if m in held)
            lines.extend(_scene_call(c) for c in ev.get("scene_calls") or [])
            lines.extend(fitted)
            fitted = []
            lines.append(f"beside it, {PRIOR_RULE_TEXT}:")
        lines.append(f"binary accuracy against {whose}: "
                     + ", ".join(f"{m} {accuracy(m)}" + (" (primary)" if m == primary else "") for m in order))
        lines.extend(f"  {m}: {_decisions(ev['decisions'][m])}" for m in order if m in (ev.get("decisions") or {}))
        lines.extend(fitted)
        for c in ev.get("held_out_calls") or []:
            lines.append(f"  scene {c['scene']} ({c['type']} for {c['votes']} of {c['annotators']} annotators): "
                         f"{c['type']} {c['activation']:.2f} is below the prior-rule threshold {c['prior_threshold']:.2f} "
                         f"(no object can be raised above the riskiest one, so context cannot lift a scene over the "
                         f"top tenth of single objects) but above every held-out fitted threshold (at most "
                         f"{c['fold_max']:.2f}): {c['type']} when its own annotations are left out")
    else:
        lines.append(f"no annotations to evaluate against: collect them with `homerisk annotate --run {out['run']}`")
    q = out.get("prior_quality")
    if q and q.get("log_loss") is not None:
        lines.append(f"prior quality (5-fold cross-validation, {q['cases']} held-out cases): log-loss {q['log_loss']:.3f} "
                     f"({q['mode']}) against {q['base_rate_log_loss']:.3f} for the base rate alone")
    lines.append(f"Report: {out['report']}")
    return "\n".join(lines)


@click.command()
@click.option("--neiss", "neiss", multiple=True, type=click.Path(dir_okay=False),
              help="Real NEISS export(s) instead of the generated one (repeatable).")
@click.option("--profile", default=None, help="Ingest profile for --neiss (default neiss-decoded).")
@click.option("--codes", type=click.Path(dir_okay=False), default=None,
              help="The official NEISS_FMT code table, to recover product codes from decoded labels.")
@click.option("--nyu", type=click.Path(dir_okay=False), default=None, help="An NYU labeled .mat instead of the generated scenes.")
@click.option("--frames", type=click.Path(file_okay=False), default=None, help="A folder of NYU frame folders.")
@click.option("--annotations", type=click.Path(dir_okay=False), default=None, help="Human annotation (JSON lines) for the scenes.")
@command_options(own_home=DEMO_HOME)
def demo(neiss, profile, codes, nyu, frames, annotations, home, as_json):
    """Run the whole pipeline (ingest → priors → score → evaluate → report) and say where the report is."""
    from flows.demo import STAGES, run_demo  # lazy: keeps 'demo --help' from loading the whole core (~3 s)

    if show_progress(as_json):
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        with Progress(TextColumn("{task.description:<12}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                      console=Console(stderr=True), transient=True) as bar:
            task = bar.add_task("demo", total=len(STAGES))
            seen = []

            def stage(name):
                if seen:
                    bar.advance(task)
                seen.append(name)
                bar.update(task, description=name)

            out = run_demo(home, neiss=neiss, nyu=nyu, frames=frames, annotations=annotations, profile=profile,
                           codes=codes, stage=stage)
    else:
        out = run_demo(home, neiss=neiss, nyu=nyu, frames=frames, annotations=annotations, profile=profile, codes=codes)
    emit(out, as_json, render)
