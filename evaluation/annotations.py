"""Human risk annotations (DESIGN §7): read and check the JSON lines, rasterise the polygons,
aggregate the annotators of a scene into one reference, and measure how much they agree.

One line per scene and annotator::

    {"scene_id": "s1", "annotator": "a1", "risk": true, "type": "fire", "regions": [[[x, y], ...], ...]}

(a simulated annotator's line, the demo's, also carries ``"simulated": true``.)

Reference per scene: risk by majority vote (more than half of the annotators saw a risk; a tie
is not a majority, so a 1–1 split is not risky), type = the most frequent among the annotators who saw a risk (ties go to
the type listed first), heatmap = mean of all the annotators' region masks (an annotator who saw
no risk contributes an empty mask).
"""
from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Sequence

import cv2
import numpy as np

from warehouse.errors import UserError

NONE = "none"


@dataclass(frozen=True)
class Annotation:
    """One annotator's judgement of one scene."""

    scene_id: str
    annotator: str
    risk: bool
    type: str
    regions: tuple[tuple[tuple[float, float], ...], ...]
    simulated: bool = False         # a simulated annotator (the demo's), not a person: ``"simulated": true``


@dataclass
class SceneReference:
    """The aggregated human reference for one scene."""

    scene_id: str
    annotators: int
    risk_votes: int
    risk: bool
    type: str                       # an accident type, or "none" when the reference is not risky
    type_votes: dict[str, int] = field(default_factory=dict)
    heatmap: np.ndarray | None = None   # H×W float32 in [0,1]; None until rasterised


def read_annotations(path: str | Path, types: Sequence[str]) -> list[Annotation]:
    """Parse and check an annotation file; every problem is one :class:`UserError` naming the line."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"Annotation file {path} does not exist.")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise UserError(f"Annotation file {path} is not UTF-8 text ({err.reason} at byte {err.start}).") from None
    allowed = set(types) | {NONE}
    seen: set[tuple[str, str]] = set()
    out: list[Annotation] = []
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        where = f"{path.name} line {number}"
        try:
            row = json.loads(line)
        except json.JSONDecodeError as err:
            raise UserError(f"{where} is not valid JSON ({err.msg}).") from None
        except RecursionError:
            raise UserError(f"{where} nests arrays or objects too deeply to read.") from None
        annotation = _check_row(row, where, allowed)
        key = (annotation.scene_id, annotation.annotator)
        if key in seen:
            raise UserError(f"{where} repeats annotator {annotation.annotator!r} for scene {annotation.scene_id!r}.")
        seen.add(key)
        out.append(annotation)
    if not out:
        raise UserError(f"Annotation file {path} holds no annotations.")
    return out


def parse_annotation(row: object, types: Sequence[str], where: str = "the annotation") -> Annotation:
    """One line's object checked as :func:`read_annotations` checks it (a :class:`UserError` naming ``where``)."""
    return _check_row(row, where, set(types) | {NONE})


def annotation_row(a: Annotation) -> dict:
    """An :class:`Annotation` as its DESIGN §7 JSON object."""
    row = {"scene_id": a.scene_id, "annotator": a.annotator, "risk": a.risk, "type": a.type,
           "regions": [[list(p) for p in poly] for poly in a.regions]}
    return {**row, "simulated": True} if a.simulated else row


def _check_row(row: object, where: str, allowed: set[str]) -> Annotation:
    if not isinstance(row, dict):
        raise UserError(f"{where} is not a JSON object.")
    missing = [k for k in ("scene_id", "annotator", "risk", "type") if k not in row]
    if missing:
        raise UserError(f"{where} lacks the field(s) {', '.join(missing)}.")
    scene_id, annotator, risk, kind = row["scene_id"], row["annotator"], row["risk"], row["type"]
    if not isinstance(scene_id, (str, int)) or isinstance(scene_id, bool) or str(scene_id) == "":
        raise UserError(f"{where}: scene_id must be a non-empty string.")
    if not isinstance(annotator, (str, int)) or isinstance(annotator, bool) or str(annotator) == "":
        raise UserError(f"{where}: annotator must be a non-empty string.")
    if not isinstance(risk, bool):
        raise UserError(f"{where}: risk must be true or false, not {risk!r}.")
    if kind not in allowed:
        raise UserError(f"{where}: type {kind!r} is not one of {', '.join(sorted(allowed))}.")
    if risk and kind == NONE:
        raise UserError(f"{where} says risk is true but its type is 'none'.")
    if not risk and kind != NONE:
        raise UserError(f"{where} says risk is false but gives the type {kind!r}.")
    regions = _check_regions(row.get("regions", []), where)
    if not risk and regions:
        raise UserError(f"{where} says risk is false but marks regions.")
    return Annotation(str(scene_id), str(annotator), risk, kind, regions, simulated=row.get("simulated") is True)


MAX_COORDINATE = 1_000_000     # pixels: a polygon point further out is a mistake (and overflows int32 rasterising)


def _check_regions(regions: object, where: str) -> tuple:
    if regions is None:
        return ()
    if not isinstance(regions, list):
        raise UserError(f"{where}: regions must be a list of polygons.")
    out = []
    for k, polygon in enumerate(regions, start=1):
        if not isinstance(polygon, list) or len(polygon) < 3:
            raise UserError(f"{where}: region {k} must be a list of at least 3 [x, y] points.")
        points = []
        for point in polygon:
            if (not isinstance(point, list) or len(point) != 2
                    or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                               and (isinstance(v, int) or np.isfinite(v)) for v in point)):
                raise UserError(f"{where}: region {k} has a point that is not a pair of finite numbers: {point!r}.")
            if not all(abs(v) <= MAX_COORDINATE for v in point):
                raise UserError(f"{where}: region {k} has a point {point!r} beyond {MAX_COORDINATE:,} pixels from the image.")
            points.append((float(point[0]), float(point[1])))
        out.append(tuple(points))
    return tuple(out)


def rasterise(regions: Iterable[Sequence[Sequence[float]]], height: int, width: int) -> np.ndarray:
    """Union of the polygons as an H×W uint8 mask (each polygon filled on its own, so overlaps stay filled)."""
    mask = np.zeros((height, width), np.uint8)
    for polygon in regions:
        points = np.rint(np.asarray(polygon, dtype=np.float64)).astype(np.int32).reshape(-1, 1, 2)
        cv2.fillPoly(mask, [points], 1)
    return mask


def aggregate(annotations: Iterable[Annotation], types: Sequence[str],
              shapes: dict[str, tuple[int, int]] | None = None) -> dict[str, SceneReference]:
    """One :class:`SceneReference` per annotated scene; heatmaps for scenes whose (H, W) is in ``shapes``."""
    by_scene: dict[str, list[Annotation]] = {}
    for a in annotations:
        by_scene.setdefault(a.scene_id, []).append(a)
    order = {t: i for i, t in enumerate(types)}
    out: dict[str, SceneReference] = {}
    for scene_id, group in by_scene.items():
        votes = sum(a.risk for a in group)
        risky = 2 * votes > len(group)           # a majority: more than half (a 1–1 split is not one)
        counts = Counter(a.type for a in group if a.risk)
        kind = min(counts, key=lambda t: (-counts[t], order.get(t, len(order)))) if (risky and counts) else NONE
        ref = SceneReference(scene_id, len(group), votes, risky, kind, dict(counts))
        if shapes and scene_id in shapes:
            h, w = shapes[scene_id]
            total = np.zeros((h, w), np.float32)
            for a in group:
                total += rasterise(a.regions, h, w)
            ref.heatmap = total / np.float32(len(group))
        out[scene_id] = ref
    return out


def fleiss_kappa(counts: np.ndarray) -> float | None:
    """Fleiss' κ for a subjects × categories matrix of rater counts.

    Subjects may have different numbers of raters (the usual generalisation: each subject's
    agreement uses its own n_i); subjects with fewer than two raters are left out. None when
    nothing is left or the expected agreement is 1 (a single category used throughout).
    """
    counts = np.asarray(counts, dtype=np.float64)
    n = counts.sum(axis=1)
    counts, n = counts[n >= 2], n[n >= 2]
    if len(n) == 0:
        return None
    p_i = ((counts ** 2).sum(axis=1) - n) / (n * (n - 1))
    p_bar = p_i.mean()
    p_j = counts.sum(axis=0) / n.sum()
    p_e = float((p_j ** 2).sum())
    if p_e >= 1.0 - 1e-12:
        return None
    return float((p_bar - p_e) / (1.0 - p_e))


def agreement(annotations: Sequence[Annotation], types: Sequence[str]) -> dict:
    """How much the annotators agree: Fleiss' κ on risk yes/no and on the type (``none`` included)."""
    scenes = sorted({a.scene_id for a in annotations})
    index = {s: i for i, s in enumerate(scenes)}
    categories = list(types) + [NONE]
    column = {c: j for j, c in enumerate(categories)}
    binary = np.zeros((len(scenes), 2))
    typed = np.zeros((len(scenes), len(categories)))
    for a in annotations:
        binary[index[a.scene_id], int(a.risk)] += 1
        typed[index[a.scene_id], column[a.type]] += 1
    raters = binary.sum(axis=1)
    return {
        "annotators": len({a.annotator for a in annotations}),
        "scenes": len(scenes),
        "raters_per_scene": {"min": int(raters.min()), "max": int(raters.max()), "mean": float(raters.mean())},
        "fleiss_kappa_risk": fleiss_kappa(binary),
        "fleiss_kappa_type": fleiss_kappa(typed),
    }


def write_annotations(path: str | Path, annotations: Iterable[Annotation | dict]) -> Path:
    """Write annotations as JSON lines (DESIGN §7)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", encoding="utf-8") as fh:
        for a in annotations:
            row = a if isinstance(a, dict) else annotation_row(a)
            fh.write(json.dumps(row, ensure_ascii=False) + "\n")
    return path
