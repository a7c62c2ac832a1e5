"""Evaluate a score run against human annotation (DESIGN §1, §7), per propagation mode.

For every annotated scene of the run and every mode:

- binary: the scene's score is ``max_risk`` of ``scenes.parquet`` for the human-annotated type
  (the paper's protocol; a scene the humans found safe has no type, so it uses the highest type),
  and for *any* type the highest over all types; a scene is predicted risky at
  ``score >= threshold``. The same *before* propagation uses the highest ``risk_initial`` of
  the scene's kept objects. ROC AUC sweeps the threshold. Without a ``threshold`` the run's own
  per-type thresholds decide (``run.json`` ``params.thresholds``): each type's score is then
  ``estimator.decisions.calibrated`` (its threshold at 0.5), so types compare, and risky = ≥ 0.5.
- ``fit_thresholds``: per-type thresholds fitted to the annotation (``evaluation.thresholds``),
  judged by leave-one-scene-out cross-validation, written as a thresholds file.
- type (scenes the humans found risky): the predicted type (a) by highest activation — the map
  with the highest peak, ties broken by its mean, then by type order
  (``estimator.decisions.highest_activation``, the scorer's rule) — and (b) by the paper's
  rule, the type whose map centroid is closest to the human map's centroid (score ``1/d``);
  each before propagation (``heatmaps_initial``) and after (``heatmaps``).
- centroid distance between the human map and the annotated type's map, Euclidean in pixels and
  squared (as the paper wrote it), and IoU of the two maps binarised at ``iou_threshold``.

Writes ``evaluation.json`` and ``evaluation_scenes.parquet`` (grain: one row per mode and
annotated scene) into the run folder.
"""
from __future__ import annotations

import json
import math
import os
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd

from evaluation import metrics
from warehouse import faults
from evaluation.annotations import NONE, agreement, aggregate, read_annotations
from estimator.decisions import calibrated, highest_activation, largest_margin, map_mean, risky_types, write_thresholds
from estimator.decisions import run_thresholds as decided_by
from evaluation import thresholds as fitting
from estimator.runs import heatmap_name
from warehouse.errors import UserError
from warehouse.files import sha256_file

STAGES = ("before", "after")


def evaluate_run(run_dir, annotations_path, *, threshold: float | None = None, iou_threshold: float = 0.5,
                 fit_thresholds: bool = False, thresholds_out=None) -> dict:
    """Metrics per mode of ``run_dir`` against ``annotations_path``; also written into the run folder.

    ``threshold``: one level for every type on the raw activations; None (default): the run's own
    per-type thresholds. ``fit_thresholds``: also fit per-type thresholds to the annotation for the
    primary mode (leave-one-scene-out cross-validated) and write them to ``thresholds_out``
    (default ``<run>/thresholds.json``), for ``homerisk score --thresholds FILE``.
    """
    run_dir = Path(run_dir)
    if (threshold is not None and not 0.0 <= threshold <= 1.0) or not 0.0 < iou_threshold <= 1.0:
        raise UserError(f"Thresholds must lie in [0, 1] (got threshold={threshold}, iou_threshold={iou_threshold}).")
    run = _read_run_json(run_dir)
    modes = list(run.get("modes") or ["primary"])
    types = _run_types(run, run_dir, modes[0])
    run_thresholds = decided_by(run.get("params") or {}, types)
    by_type = {t: float(threshold) for t in types} if threshold is not None else run_thresholds
    scale = (lambda t, v: v) if threshold is not None else (lambda t, v: calibrated(v, by_type[t]))  # noqa: E731
    decision_level = float(threshold) if threshold is not None else 0.5
    annotations = read_annotations(annotations_path, types)

    hide = (run.get("params") or {}).get("surfaces") == "context"   # surfaces never decide (docs/estimator.md)
    primary = RunMode(run_dir, modes[0], primary=True, hide_surfaces=hide)
    run_scenes = set(primary.scenes["scene_id"].astype(str))
    annotated = list(dict.fromkeys(a.scene_id for a in annotations))
    present = [s for s in annotated if s in run_scenes]
    missing = [s for s in annotated if s not in run_scenes]
    if not present:
        raise UserError(f"None of the {len(annotated)} annotated scenes of {Path(annotations_path).name} "
                        f"are in run {run_dir.name} (its scenes are e.g. {', '.join(sorted(run_scenes)[:3]) or 'none'}).")
    annotations = [a for a in annotations if a.scene_id in run_scenes]
    shapes = {s: primary.shape(s) for s in present}
    references = aggregate(annotations, types, shapes)

    per_mode, rows = {}, []
    for name in modes:
        mode = primary if name == modes[0] else RunMode(run_dir, name, primary=False, hide_surfaces=hide)
        mode_rows = [_scene_row(mode, references[s], types, iou_threshold, scale) for s in present]
        for r in mode_rows:
            r["mode"] = name
        per_mode[name] = _mode_metrics(mode_rows, types, decision_level, iou_threshold)
        if fit_thresholds:
            per_mode[name]["held_out"] = _held_out(mode, present, references, types, run_thresholds)
        rows.extend(mode_rows)
    annotations_record = {"path": str(Path(annotations_path).resolve()), "sha256": sha256_file(Path(annotations_path)),
                          "simulated": sorted({a.annotator for a in annotations if a.simulated})}
    fitted = None
    if fit_thresholds:
        folds = [scene["thresholds"] for scene in per_mode[modes[0]]["held_out"]["scenes"]]   # fitted once
        fitted = _fit(run, run_dir, primary, present, references, types, run_thresholds, annotations_record,
                      thresholds_out, folds)

    first = per_mode[modes[0]]["binary"]["annotated_type"]
    result = {
        "run": run.get("run", run_dir.name),
        "prior_version": run.get("prior_version"),
        "annotations": annotations_record,
        "threshold": decision_level,
        "thresholds": by_type,
        "threshold_scale": "raw" if threshold is not None else "calibrated (each type's threshold at 0.5)",
        "thresholds_fit": fitted or _fit_record_of_run(run, annotations_record),
        "iou_threshold": iou_threshold,
        "types": list(types),
        "modes": modes,
        "primary_mode": modes[0],
        "scenes": len(present),
        "missing_scenes": missing,
        "agreement": agreement(annotations, types),
        "reference": {"risky": sum(references[s].risk for s in present),
                      "by_type": {t: sum(references[s].type == t for s in present) for t in [*types, NONE]}},
        # DESIGN §5 keys: the primary mode on the paper's protocol
        "binary_accuracy": first["accuracy"],
        "confusion": first["confusion"],
        "precision": first["precision"],
        "recall": first["recall"],
        "f1": first["f1"],
        "roc_auc": first["roc_auc"],
        "type_accuracy": {stage: per_mode[modes[0]]["type"]["centroid"][stage]["accuracy"] for stage in STAGES},
        "per_mode": per_mode,
    }
    _write_outputs(run_dir, result, pd.DataFrame(rows, columns=SCENE_COLUMNS))
    return result


def _fit(run, run_dir: Path, primary: "RunMode", present, references, types, start, annotations_record, out,
         folds) -> dict:
    """Fit per-type thresholds on the primary mode's activations, write the thresholds file; ``folds``:
    the leave-one-scene-out thresholds :func:`_held_out` fitted for the same mode."""
    scores = {t: [primary.max_risk(s, t, "after") for s in present] for t in types}
    risk = [references[s].risk for s in present]
    kinds = [references[s].type if references[s].risk else None for s in present]
    fit = fitting.fit_cross_validated(scores, risk, kinds, types, start, folds=folds)
    path = Path(out) if out is not None else run_dir / "thresholds.json"
    facts = {"mode": primary.name, "run": run.get("run", run_dir.name), "prior_version": run.get("prior_version"),
             "annotations": annotations_record, "scenes": len(present), "start": fit["start"], "rule": fit["rule"],
             "cross_validated": fit["cross_validated"], "start_thresholds": fit["start_thresholds"]}
    try:
        write_thresholds(path, fit["thresholds"], **facts)
    except OSError as err:
        raise UserError(f"Cannot write the thresholds file {path} ({err.strerror}).") from None
    return {"path": str(path.resolve()), "thresholds": fit["thresholds"], "in_sample": False, **facts}


def _held_out(mode: "RunMode", present, references, types, start) -> dict:
    """The mode's scene decisions by thresholds fitted to the annotations, held out: each scene is
    decided by the thresholds fitted on the other scenes (``evaluation.thresholds``), on the
    calibrated scale (its fold's threshold at 0.5; risky above it, the fit's rule), so that its
    accuracy, confusion and ROC AUC compare with the run's own thresholds'. Per scene: the fold's thresholds, the types above
    them (largest margin first) and the scene's type by the largest margin
    (``estimator.decisions.largest_margin``)."""
    scores = {t: [mode.max_risk(s, t, "after") for s in present] for t in types}
    refs = [references[s] for s in present]
    folds = fitting.held_out_thresholds(scores, [r.risk for r in refs], [r.type if r.risk else None for r in refs],
                                        types, start)
    annotated, anyone, scenes = [], [], []
    for i, (sid, ref, th) in enumerate(zip(present, refs, folds)):
        raw = {t: scores[t][i] for t in types}
        cal = {t: calibrated(raw[t], th[t]) for t in types}
        anyone.append(max(cal.values()))
        annotated.append(cal[ref.type] if ref.type in cal else anyone[-1])
        scenes.append({"scene_id": sid, "human_risk": ref.risk, "human_type": ref.type, "annotators": ref.annotators,
                       "risk_votes": ref.risk_votes, "type_votes": ref.type_votes.get(ref.type, 0), "activation": raw,
                       "thresholds": th, "risky_for": (risky := risky_types(raw, th, types)),
                       "margin": {t: cal[t] - 0.5 for t in risky}, "type": largest_margin(raw, th, types)})
    truth = [r.risk for r in refs]
    return {"method": "leave-one-scene-out", "start": dict(start), "rule": fitting.RULE,
            "binary": {"annotated_type": metrics.binary_metrics(truth, annotated, 0.5, strict=True),
                       "any_type": metrics.binary_metrics(truth, anyone, 0.5, strict=True)},
            "scenes": scenes}


def _fit_record_of_run(run: dict, annotations_record: dict) -> dict | None:
    """When the run was scored with a thresholds file: where it came from, its cross-validated
    accuracy, and whether it was fitted on these very annotations (then this evaluation's own
    accuracy is in-sample and must not be reported as the method's)."""
    record = (run.get("params") or {}).get("thresholds_file")
    if not record:
        return None
    fitted_on = (record.get("annotations") or {}).get("sha256")
    return {"path": record.get("path"), "thresholds": (run.get("params") or {}).get("thresholds"),
            "cross_validated": record.get("cross_validated"), "in_sample": fitted_on == annotations_record["sha256"]}


class RunMode:
    """One propagation mode of a run folder (layout in docs/architecture.md)."""

    def __init__(self, run_dir: Path, name: str, primary: bool, hide_surfaces: bool = False):
        self.name = name
        self.root = run_dir if primary else run_dir / "modes" / name
        if not self.root.is_dir():
            raise UserError(f"Run {run_dir.name} lists mode {name!r} but has no folder {self.root}.")
        self.scenes = _read_parquet(self.root / "scenes.parquet", run_dir)
        self.objects = _read_parquet(self.root / "objects.parquet", run_dir)
        initial = self.root / "heatmaps_initial"
        self.initial_dir = initial if initial.is_dir() else run_dir / "heatmaps_initial"
        self.final_dir = self.root / "heatmaps"
        self.scenes["scene_id"] = self.scenes["scene_id"].astype(str)
        self.objects["scene_id"] = self.objects["scene_id"].astype(str)
        self._max = self.scenes.set_index(["scene_id", "accident_type"])["max_risk"].to_dict()
        kept = self.objects[~self.objects["excluded"].astype(bool)]
        if hide_surfaces and "role" in kept:
            kept = kept[kept["role"] != "surface"]
        self._initial_max = kept.groupby(["scene_id", "accident_type"])["risk_initial"].max().to_dict()

    def max_risk(self, scene_id: str, kind: str, stage: str) -> float:
        table = self._max if stage == "after" else self._initial_max
        value = table.get((scene_id, kind), 0.0)
        return 0.0 if value is None or (isinstance(value, float) and math.isnan(value)) else float(value)

    def maps(self, scene_id: str, stage: str) -> dict[str, np.ndarray] | None:
        path = (self.final_dir if stage == "after" else self.initial_dir) / heatmap_name(scene_id)
        if not path.is_file():
            return None
        with np.load(path) as data:
            return {k: data[k].astype(np.float32, copy=False) for k in data.files}

    def shape(self, scene_id: str) -> tuple[int, int]:
        """(H, W) of the scene's maps, from the first array's header (nothing decompressed beyond it)."""
        path = self.final_dir / heatmap_name(scene_id)
        try:
            with zipfile.ZipFile(path) as archive, archive.open(archive.namelist()[0]) as member:
                version = np.lib.format.read_magic(member)
                read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                shape = read(member)[0]
        except (OSError, IndexError, ValueError, zipfile.BadZipFile):
            raise UserError(f"Run folder {self.root} has no readable heatmap for scene {scene_id!r} ({path.name}).") from None
        return tuple(shape[:2])


def _scene_row(mode: RunMode, ref, types, iou_threshold: float, scale) -> dict:
    row = {"scene_id": ref.scene_id, "annotators": ref.annotators, "risk_votes": ref.risk_votes,
           "human_risk": ref.risk, "human_type": ref.type,
           "human_map_mass": float(ref.heatmap.mean()) if ref.heatmap is not None else None}
    human_c = metrics.centroid(ref.heatmap) if ref.heatmap is not None else None
    row["human_cx"], row["human_cy"] = human_c if human_c else (None, None)
    for stage in STAGES:
        scores = {t: scale(t, mode.max_risk(ref.scene_id, t, stage)) for t in types}
        row[f"score_any_{stage}"] = max(scores.values())
        row[f"score_annotated_{stage}"] = scores[ref.type] if ref.type in scores else row[f"score_any_{stage}"]
        maps = mode.maps(ref.scene_id, stage)
        row[f"type_activation_{stage}"] = _by_activation(maps, types) if maps else None
        row[f"type_centroid_{stage}"] = None
        row[f"centroid_distance_{stage}"] = row[f"centroid_distance_sq_{stage}"] = row[f"iou_{stage}"] = None
        if not maps:
            continue
        centroids = {t: metrics.centroid(maps[t]) for t in types if t in maps}
        if human_c is not None:
            d = {t: metrics.squared_distance(c, human_c) for t, c in centroids.items()}
            d = {t: v for t, v in d.items() if v is not None}
            if d:  # the paper's score 1/d: the closest centroid wins (a zero distance wins outright)
                row[f"type_centroid_{stage}"] = min(d, key=lambda t: (d[t], types.index(t)))
        if ref.type in maps and ref.heatmap is not None:
            sq = metrics.squared_distance(centroids.get(ref.type), human_c)
            row[f"centroid_distance_sq_{stage}"] = sq
            row[f"centroid_distance_{stage}"] = math.sqrt(sq) if sq is not None else None
            row[f"iou_{stage}"] = metrics.iou(maps[ref.type], ref.heatmap, iou_threshold)
    return row


def _by_activation(maps: dict[str, np.ndarray], types) -> str | None:
    """The type by highest activation, the rule of ``estimator.decisions`` (as the scorer's)."""
    peak = {t: float(maps[t].max()) for t in types if t in maps}
    return highest_activation(types, peak, lambda t: map_mean(maps[t]))


def _mode_metrics(rows: list[dict], types, threshold: float, iou_threshold: float) -> dict:
    truth = [r["human_risk"] for r in rows]
    binary = {
        "annotated_type": metrics.binary_metrics(truth, [r["score_annotated_after"] for r in rows], threshold),
        "any_type": metrics.binary_metrics(truth, [r["score_any_after"] for r in rows], threshold),
        "before_propagation": {
            "annotated_type": metrics.binary_metrics(truth, [r["score_annotated_before"] for r in rows], threshold),
            "any_type": metrics.binary_metrics(truth, [r["score_any_before"] for r in rows], threshold),
        },
    }
    risky = [r for r in rows if r["human_type"] != NONE]
    type_metrics = {}
    for rule in ("activation", "centroid"):
        type_metrics[rule] = {}
        for stage in STAGES:
            pairs = [(r["human_type"], r[f"type_{rule}_{stage}"]) for r in risky if r[f"type_{rule}_{stage}"]]
            result = metrics.confusion([p[0] for p in pairs], [p[1] for p in pairs], types)
            result["unassessed"] = len(risky) - len(pairs)
            type_metrics[rule][stage] = result
    distance = {stage: {
        "euclidean_px": metrics.summary([r[f"centroid_distance_{stage}"] for r in risky]),
        "squared_px": metrics.summary([r[f"centroid_distance_sq_{stage}"] for r in risky]),
    } for stage in STAGES}
    overlap = {"threshold": iou_threshold, **{stage: metrics.summary([r[f"iou_{stage}"] for r in risky]) for stage in STAGES}}
    return {"binary": binary, "type": type_metrics, "centroid_distance": distance, "iou": overlap}


SCENE_COLUMNS = [
    "mode", "scene_id", "annotators", "risk_votes", "human_risk", "human_type", "human_map_mass", "human_cx", "human_cy",
    *[f"{m}_{s}" for s in STAGES for m in ("score_annotated", "score_any", "type_activation", "type_centroid",
                                             "centroid_distance", "centroid_distance_sq", "iou")],
]


def _read_run_json(run_dir: Path) -> dict:
    path = run_dir / "run.json"
    if not path.is_file():
        raise UserError(f"{run_dir} is not a score run (it has no run.json).")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise UserError(f"{path} is not valid JSON.") from None


def _run_types(run: dict, run_dir: Path, primary: str) -> list[str]:
    types = (run.get("params") or {}).get("types") or run.get("types")
    if types:
        return list(types)
    scenes = _read_parquet(run_dir / "scenes.parquet", run_dir)
    return list(dict.fromkeys(scenes["accident_type"].astype(str)))


def _read_parquet(path: Path, run_dir: Path) -> pd.DataFrame:
    if not path.is_file():
        raise UserError(f"Run {run_dir.name} is incomplete: {path.name} is missing from {path.parent}.")
    return pd.read_parquet(path)


def _write_outputs(run_dir: Path, result: dict, scenes: pd.DataFrame) -> None:
    """Write both files next to each other, each through a temporary name (this process's) and a rename."""
    tmp_json = run_dir / f".evaluation.json.{os.getpid()}.tmp"
    tmp_json.write_text(json.dumps(result, indent=2, default=_json_default), encoding="utf-8")
    tmp_parquet = run_dir / f".evaluation_scenes.parquet.{os.getpid()}.tmp"
    scenes.to_parquet(tmp_parquet, index=False)
    os.replace(tmp_parquet, run_dir / "evaluation_scenes.parquet")
    faults.reached("evaluate:renamed")      # the scene table is new, evaluation.json (what readers open) not yet
    os.replace(tmp_json, run_dir / "evaluation.json")


def _json_default(value):
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value)}")
