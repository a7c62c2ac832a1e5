"""What a report says about one score run: per scene the maps before and after propagation,
the objects and the edges that explain them, and the evaluation against human annotation."""
from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from estimator.scene import NoDepthWarning
from estimator.sources import load_scenes
from evaluation.annotations import aggregate, read_annotations
from evaluation.metrics import constant_call
from estimator.decisions import run_thresholds
from estimator.images import image_size
from estimator.run_folders import run_source
from estimator.runs import damaged, heatmap_name, read_maps, read_run_meta, read_run_table
from navigation.grid import scene_costmap
from navigation.preview import px_per_m, topdown
from reports import charts, household_section
from reports.prior_section import Picture, param_text
from warehouse.errors import UserError

MAX_SCENES = 12
TOP_PER_TYPE = 5
TOP_EDGES = 8


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text)[:80] or "scene"


def _maps(path: Path, required: bool = True) -> dict[str, np.ndarray] | None:
    """A scene's maps; a missing file is a damaged run unless it is optional (maps before propagation)."""
    if not required and not path.is_file():
        return None
    return read_maps(path)


def _mode_dir(run_dir: Path, mode: str, primary: str) -> Path:
    return run_dir if mode == primary else run_dir / "modes" / mode


def scene_pictures_source(run: dict, run_dir: Path, wanted: list[str],
                          scenes: dict | None = None) -> tuple[dict, str | None]:
    """RGB and labelled boxes per scene: ``rgb/<scene>.png`` in the run, else the run's source reloaded
    (the reloaded ``Scene`` objects go into ``scenes`` when given: the top-down maps need their depth)."""
    out: dict[str, tuple[np.ndarray | None, list]] = {}
    for sid in wanted:
        path = run_dir / "rgb" / f"{sid}.png"
        if path.is_file():
            image_size(path)
            bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if bgr is not None:
                out[sid] = (cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), [])
    missing = [s for s in wanted if s not in out]
    source, frames = run_source(run)
    if not missing or not source or not Path(source).exists():
        return out, None if not missing else "the run's source is not available, so the maps are shown without the RGB"
    try:  # the estimator's loaders (NYU .mat, frame folders, scene JSON)
        left = set(missing)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NoDepthWarning)     # it was said when the run was scored
            for scene in load_scenes(source, frames=frames):
                if scene.scene_id in left:
                    boxes = [(o.label, o.bbox) for o in scene.objects if o.bbox is not None]
                    out[scene.scene_id] = (scene.rgb, boxes)
                    if scenes is not None:
                        scenes[scene.scene_id] = scene
                    left.discard(scene.scene_id)
                    if not left:
                        break
    except Exception as err:  # the report still renders; it says why the pictures lack the RGB
        return out, f"the run's source could not be reloaded ({type(err).__name__}: {err})"
    return out, None


def topdown_maps(scene, maps: dict, types, threshold) -> tuple[dict, float] | None:
    """Per type the top-down picture of the primary mode's map (navigation) and the pictures' pixels
    per metre; None without depth or floor."""
    if scene is None or scene.depth_m is None or scene.intrinsics is None:
        return None
    try:
        grid = scene_costmap(scene, maps, types=[t for t in types if t in maps], keepout_threshold=threshold)
    except UserError:   # no floor to draw on: the scene is shown without its top-down map
        return None
    return {kind: topdown(grid, kind) for kind in grid.types}, px_per_m(grid)


def _names(objects: pd.DataFrame) -> dict:
    """object id → label, with ``#id`` added where a label occurs more than once in the scene and
    ``(surface)`` for surfaces (priors.roles), so tables and explanation edges show the roles."""
    first = objects.drop_duplicates("object_id")
    repeated = first["label"].value_counts()
    roles = first["role"] if "role" in first else [None] * len(first)
    return {oid: (f"{label} #{oid}" if repeated[label] > 1 else label) + (" (surface)" if role == "surface" else "")
            for oid, label, role in zip(first["object_id"], first["label"], roles)}


def _object_tables(objects: pd.DataFrame, edges: pd.DataFrame, types, others: dict[str, dict]) -> dict[str, list[dict]]:
    """Per type, the scene's riskiest kept objects (primary mode) with their risk after propagation
    in every mode and the neighbour that raised them most; ``others[mode][(object_id, type)]`` = final risk."""
    names = _names(objects)
    out = {}
    for kind in types:
        rows = objects[(objects["accident_type"] == kind) & ~objects["excluded"].astype(bool)]
        rows = rows.sort_values(["risk_final", "risk_initial"], ascending=False).head(TOP_PER_TYPE)
        e = edges[(edges["accident_type"] == kind) & (edges["contribution"] > 0)] if len(edges) else edges
        table = []
        for r in rows.itertuples(index=False):
            raised = e[e["to_object"] == r.object_id] if len(e) else e
            best = raised.loc[raised["contribution"].idxmax()] if len(raised) else None
            table.append({
                "label": names.get(r.object_id, r.label), "prior": r.prior, "initial": r.risk_initial,
                "final": r.risk_final, "change": (r.risk_final or 0.0) - (r.risk_initial or 0.0),
                "others": {m: v.get((r.object_id, kind)) for m, v in others.items()},
                "raised_by": (f"{names.get(best['from_object'], best['from_object'])} (+{best['contribution']:.3f})"
                              if best is not None else ""),
            })
        out[kind] = table
    return out


def _edge_table(objects: pd.DataFrame, edges: pd.DataFrame) -> list[dict]:
    if not len(edges):
        return []
    labels = _names(objects)
    top = edges.reindex(edges["contribution"].abs().sort_values(ascending=False).index).head(TOP_EDGES)
    return [{"type": r.accident_type, "from": labels.get(r.from_object, r.from_object),
             "to": labels.get(r.to_object, r.to_object), "weight": r.weight, "contribution": r.contribution}
            for r in top.itertuples(index=False)]


def _read(path: Path, columns=None) -> pd.DataFrame:
    """A run table; ``columns`` given: optional (an empty table when absent), else required."""
    if path.is_file() or columns is None:
        frame = read_run_table(path)
        if "scene_id" not in frame.columns:
            raise damaged(path.parent, f"{path.name} has no scene_id column")
        frame["scene_id"] = frame["scene_id"].astype(str)
        return frame
    return pd.DataFrame(columns=columns)


# run.json params the run table already shows in its own rows (or the household section does)
_SHOWN_ABOVE = {"modes", "threshold", "thresholds", "threshold_rule", "surfaces", "surface_classes", "household"}

def run_detections(run: dict) -> dict[str, list[dict]]:
    """Per scene, what the run's detector saw (``detections`` of the scene JSON it wrote; perception)."""
    detector = run.get("detector") or {}
    path = detector.get("scenes_json")
    if not path or not Path(path).is_file():
        return {}

    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
        return {str(s["scene_id"]): list(s.get("detections") or []) for s in doc["scenes"]}
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def run_content(run_dir: Path, annotations=None, household_run: Path | None = None) -> tuple[dict, list[Picture]]:
    """The run part of a report (primary mode's maps, every mode's metrics) and its pictures;
    the human maps from ``annotations`` (a file), else from the file the evaluation used. For a
    household run (or with ``household_run``, one of the same scenes) each scene also gets the
    household's maps beside population all's."""
    run = read_run_meta(run_dir)
    modes = list(run.get("modes") or ["primary"])
    primary = modes[0]
    objects = _read(run_dir / "objects.parquet")
    edges = _read(run_dir / "edges.parquet",
                  ["scene_id", "accident_type", "from_object", "to_object", "weight", "contribution"])
    scenes_table = _read(run_dir / "scenes.parquet")
    types = list((run.get("params") or {}).get("types") or dict.fromkeys(scenes_table["accident_type"]))
    all_ids = list(dict.fromkeys(scenes_table["scene_id"]))

    evaluation = _read_evaluation(run_dir)
    refs = _human_maps(evaluation, types, all_ids, run_dir, annotations)
    held_out = _held_out_scenes(evaluation, primary)
    # annotated scenes first, so that the human map appears among the scenes shown
    shown = ([s for s in all_ids if s in refs] + [s for s in all_ids if s not in refs])[:MAX_SCENES]
    loaded: dict = {}
    images, image_note = scene_pictures_source(run, run_dir, shown, scenes=loaded)
    threshold = run_thresholds(run.get("params") or {}, types)
    detections = run_detections(run)

    other_objects = {m: _read(_mode_dir(run_dir, m, primary) / "objects.parquet") for m in modes[1:]}
    other_scenes = {m: _read(_mode_dir(run_dir, m, primary) / "scenes.parquet") for m in modes[1:]}
    pictures: list[Picture] = []
    scenes = []
    household = household_section.HouseholdRun.open(run_dir) or household_section.HouseholdRun.open(household_run)
    for sid in shown:
        afters = {mode: _maps(_mode_dir(run_dir, mode, primary) / "heatmaps" / heatmap_name(sid)) for mode in modes}
        before = _maps(run_dir / "heatmaps_initial" / heatmap_name(sid), required=False)
        o = objects[objects["scene_id"] == sid]
        dropped = set(o.loc[o["excluded"].astype(bool), "label"])
        rgb, boxes = images.get(sid, (None, []))
        boxes = [(label, box) for label, box in boxes if label not in dropped]   # name the kept objects only
        seen = detections.get(sid)    # a detector run: its boxes, classes and scores on the RGB
        drawn = None if seen is None else [(f"{d['detector_class']} {d['score']:.2f}", d["fate"], d["bbox"]) for d in seen]
        ref = refs.get(sid)
        human_title = (f"human: {ref.type} ({ref.risk_votes}/{ref.annotators} saw a risk)" if ref else "")
        name = f"scene_{_slug(sid)}"
        top, top_px_per_m = topdown_maps(loaded.get(sid), afters[primary], types, threshold) or (None, None)
        pictures.append(Picture(name, charts.scene_grid(sid, rgb, before, afters, types,
                                                        ref.heatmap if ref else None, human_title, boxes, topdown=top,
                                                        detections=drawn, topdown_px_per_m=top_px_per_m),
                                f"Scene {sid}: heatmaps before and after propagation", kind="jpeg"))
        e = edges[edges["scene_id"] == sid]
        others = {}
        for m, frame in other_objects.items():
            mine = frame[frame["scene_id"] == sid] if len(frame) else frame
            others[m] = dict(zip(zip(mine["object_id"], mine["accident_type"]), mine["risk_final"])) if len(mine) else {}
        decisions = {m: table[table["scene_id"] == sid] if len(table) else table
                     for m, table in {primary: scenes_table, **other_scenes}.items()}
        scenes.append({
            "id": sid, "picture": name, "objects": _object_tables(o, e, types, others), "edges": _edge_table(o, e),
            "excluded": sorted(dropped),
            "decisions": [{"mode": m, "cells": [{"type": r.accident_type, "max_risk": r.max_risk, "risky": bool(r.risky),
                                                 "threshold": getattr(r, "threshold", None)}
                                                for r in d.itertuples(index=False)]} for m, d in decisions.items()],
            "human": ({"risk": ref.risk, "type": ref.type, "votes": ref.risk_votes, "annotators": ref.annotators}
                      if ref else None),
            "held_out": held_out.get(sid),
            "household": None,
            "detections": seen,
        })
        if household:   # the household's maps beside population all's, and who drives each change
            scenes[-1]["household"], picture = household.scene(sid, types, rgb, boxes, _names(o))
            pictures.extend([picture] if picture else [])
    content = {
        "id": run.get("run", run_dir.name), "prior_version": run.get("prior_version"), "modes": modes,
        "primary": primary, "source": param_text(run.get("source")),
        "params": {k: param_text(v) for k, v in (run.get("params") or {}).items()
                   if k not in _SHOWN_ABOVE and v is not None},       # an option not given is no row
        "household": household.residents if household else None,
        "created_at": run.get("created_at"), "types": types, "scenes_total": len(all_ids),
        "scenes": scenes, "image_note": image_note, "evaluation": None,
        "decision": _decision_content(run.get("params") or {}),
        "detector": run.get("detector"),
        "synthetic": synthetic_parts(run, evaluation),
    }
    if evaluation:
        content["evaluation"], more = _evaluation_content(evaluation)
        pictures.extend(more)
    return content, pictures


def synthetic_parts(run: dict, evaluation: dict | None) -> dict:
    """What of the run is not real: ``scenes`` (generated: run.json's ``synthetic_scenes``, or for an
    older run a source file named so) and ``annotators`` (the simulated annotators its evaluation read)."""
    params = run.get("params") or {}
    scenes = params.get("synthetic_scenes")
    if scenes is None:
        scenes = "synthetic" in Path(str(run.get("source") or "")).name.lower()
    simulated = ((evaluation or {}).get("annotations") or {}).get("simulated") or []
    return {"scenes": bool(scenes), "annotators": list(simulated)}


def _decision_content(params: dict) -> dict:
    """How the run decided: surfaces' treatment and the per-type thresholds with their rule."""
    thresholds = params.get("thresholds") or ({} if params.get("threshold") is None else
                                              {t: params["threshold"] for t in params.get("types") or []})
    return {"surfaces": params.get("surfaces", "paint (run from before roles)"),
            "surface_classes": ", ".join(params.get("surface_classes") or []),
            "thresholds": ", ".join(f"{t} {float(v):.3f}" for t, v in thresholds.items()),
            "rule": params.get("threshold_rule") or "uniform"}


def _read_evaluation(run_dir: Path) -> dict | None:
    path = run_dir / "evaluation.json"
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise damaged(run_dir, f"evaluation.json is not readable JSON ({err})") from None
    if not isinstance(data, dict) or not isinstance(data.get("per_mode", {}), dict):
        raise damaged(run_dir, "evaluation.json is not an evaluation (an object with per_mode)")
    return data


def _human_maps(evaluation: dict | None, types, scene_ids: list[str], run_dir: Path, annotations=None) -> dict:
    """Aggregate the human maps from ``annotations``, else the file the evaluation used (if still there)."""
    if annotations is None and not evaluation:
        return {}
    path = Path(annotations) if annotations is not None else Path((evaluation.get("annotations") or {}).get("path", ""))
    if annotations is not None and not path.is_file():
        raise UserError(f"Annotation file {path} does not exist.")
    if not path.is_file():
        return {}
    annotations = [a for a in read_annotations(path, types) if a.scene_id in set(scene_ids)]
    shapes = {}
    for sid in {a.scene_id for a in annotations}:
        maps = _maps(run_dir / "heatmaps" / heatmap_name(sid))
        if maps:
            shapes[sid] = next(iter(maps.values())).shape
    return {k: v for k, v in aggregate(annotations, types, shapes).items() if v.heatmap is not None}


# the figures that depend on the decision threshold: hidden when the run's thresholds were fitted on
# the very annotations it is evaluated against (in-sample); the cross-validated accuracy is shown instead
THRESHOLD_DEPENDENT = ("accuracy", "precision", "recall", "f1", "accuracy_any", "accuracy_before", "constant")


def _fit_content(ev: dict) -> dict | None:
    fit = ev.get("thresholds_fit")
    if not fit or not fit.get("cross_validated"):
        return None
    cv = fit["cross_validated"]
    return {"thresholds": ", ".join(f"{t} {float(v):.3f}" for t, v in (fit.get("thresholds") or {}).items()),
            "accuracy": cv.get("accuracy"), "method": cv.get("method"), "folds": cv.get("folds"),
            "in_sample": bool(fit.get("in_sample"))}


def _threshold_text(ev: dict) -> str:
    """``0.5`` for one raw threshold; the per-type ones otherwise (scores calibrated to put each at 0.5)."""
    if ev.get("threshold_scale", "raw") == "raw" or not ev.get("thresholds"):
        return f"{ev['threshold']}"
    levels = ", ".join(f"{t} {float(v):.3f}" for t, v in ev["thresholds"].items())
    return f"per type ({levels}; each type's score calibrated so that its threshold is 0.5)"


def _held_out_scenes(ev: dict | None, primary: str) -> dict:
    """Per scene of the primary mode, its decision by the held-out fitted thresholds (when the
    evaluation fitted them): each type's activation against its threshold, and the scene's type
    (the largest margin over its own threshold)."""
    held = (((ev or {}).get("per_mode") or {}).get(primary) or {}).get("held_out")
    if not held:
        return {}
    return {c["scene_id"]: {"cells": [{"type": t, "max_risk": v, "threshold": c["thresholds"][t],
                                       "risky": t in c["risky_for"]} for t, v in c["activation"].items()],
                            "type": c["type"]} for c in held["scenes"]}


def _decision_rows(ev: dict, order: list[str], primary: str, in_sample: bool) -> list[dict]:
    """The scene decision of each mode by each threshold rule: the held-out fitted thresholds first
    (the headline, when the evaluation fitted them), the run's own (the prior rule) beside them."""
    rules = [("thresholds fitted to the annotations, held out (leave-one-scene-out)", "held_out")] \
        if any("held_out" in ev["per_mode"][m] for m in order) else []
    rules.append(("the run's own thresholds" if in_sample else "the prior rule (the run's own thresholds)", None))
    rows = []
    for rule, key in rules:
        for mode in order:
            m = ev["per_mode"][mode]
            if key and key not in m:
                continue
            b = (m[key] if key else m)["binary"]["annotated_type"]
            c = b["confusion"]
            hidden = in_sample and not key
            rows.append({"rule": rule, "headline": rule == rules[0][0], "mode": mode,
                         "primary": mode == primary, "roc_auc": b["roc_auc"],
                         **{k: None if hidden else v for k, v in {"accuracy": b["accuracy"], "tp": c["tp"], "fn": c["fn"],
                                                                  "fp": c["fp"], "tn": c["tn"],
                                                                  "constant": constant_call(c)}.items()}})
    return rows


def _evaluation_content(ev: dict) -> tuple[dict, list[Picture]]:
    rows, pictures, curves, panels_by_mode = [], [], {}, {}
    fit = _fit_content(ev)
    in_sample = bool(fit and fit["in_sample"])
    primary = ev.get("primary_mode") or (ev.get("modes") or [None])[0]
    order = [primary, *(k for k in ev["per_mode"] if k != primary)] if primary in ev["per_mode"] else list(ev["per_mode"])
    decisions = _decision_rows(ev, order, primary, in_sample)
    for mode in order:
        m = ev["per_mode"][mode]
        b = m["binary"]["annotated_type"]
        a = m["binary"]["any_type"]
        t = m["type"]
        rows.append({
            "mode": mode, "primary": mode == primary, "accuracy": b["accuracy"], "precision": b["precision"], "recall": b["recall"],
            "f1": b["f1"], "roc_auc": b["roc_auc"], "accuracy_any": a["accuracy"],
            "accuracy_before": m["binary"]["before_propagation"]["annotated_type"]["accuracy"],
            "type_centroid_before": t["centroid"]["before"]["accuracy"], "type_centroid_after": t["centroid"]["after"]["accuracy"],
            "type_activation_before": t["activation"]["before"]["accuracy"], "type_activation_after": t["activation"]["after"]["accuracy"],
            "distance_before": m["centroid_distance"]["before"]["euclidean_px"]["mean"],
            "distance_after": m["centroid_distance"]["after"]["euclidean_px"]["mean"],
            "distance_sq_after": m["centroid_distance"]["after"]["squared_px"]["mean"],
            "iou_before": m["iou"]["before"]["mean"], "iou_after": m["iou"]["after"]["mean"],
            "constant": constant_call(b["confusion"]),
        })
        if in_sample:
            rows[-1].update({key: None for key in THRESHOLD_DEPENDENT})
        panels = [] if in_sample else [("risky? (annotated type)", b["confusion"]["labels"], b["confusion"]["matrix"])]
        for rule in ("centroid", "activation"):
            for stage in ("before", "after"):
                c = t[rule][stage]
                panels.append((f"type by {rule}, {stage}", c["labels"], c["matrix"]))
        panels_by_mode[mode] = panels
        if b.get("roc"):
            curves[mode] = {"fpr": b["roc"]["fpr"], "tpr": b["roc"]["tpr"], "auc": b["roc_auc"]}
    pictures.append(Picture("confusion", charts.confusion_panels(panels_by_mode),
                            "Confusion matrices, one row per mode"))
    if curves:
        pictures.append(Picture("roc", charts.roc_chart(curves), "ROC curves of the scene decision"))
    content = {"rows": rows, "decisions": decisions, "threshold": ev["threshold"], "iou_threshold": ev["iou_threshold"],
               "threshold_text": _threshold_text(ev), "fit": fit,
               "scenes": ev["scenes"], "agreement": ev["agreement"], "missing": len(ev.get("missing_scenes") or []),
               "reference": ev.get("reference"),
               "confusion_pictures": ["confusion"],
               "roc_picture": "roc" if curves else None}
    return content, pictures
