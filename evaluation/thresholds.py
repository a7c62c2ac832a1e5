"""Per-type decision thresholds fitted to human annotation, with leave-one-scene-out cross-validation.

Grain of the input: one entry per annotated scene — its per-type activation (``max_risk`` of the
run's ``scenes.parquet``, one mode), the human majority risk and type. For each type ``a`` the
fitted ``t_a`` maximises the accuracy of "risky for a" (``activation > t_a``) against "the humans
found the scene risky and named type a"; candidates are the midpoints between the distinct
activations (and one below and one above them all), ties go to the candidate closest to the
starting threshold (the run's own, by default the prior version's rule), so few annotations move
it only as far as they must. The scene's decision is "risky for some type".

The accuracy a fit is judged by is **cross-validated**: every scene is predicted by thresholds
fitted on the other scenes only. The in-sample accuracy (the fit judged on the scenes it saw) is
never reported.
"""
from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from evaluation import metrics

RULE = ("per type: maximise the accuracy of 'activation > t' against 'annotated risky with this type' over "
        "the annotated scenes; candidates = midpoints between distinct activations; ties: closest to the start")


def candidates(scores: np.ndarray) -> np.ndarray:
    """Midpoints between the distinct scores, one threshold below them all and one above."""
    s = np.unique(np.clip(np.asarray(scores, dtype=np.float64), 0.0, 1.0))
    if not len(s):
        return np.array([0.5])
    mids = (s[1:] + s[:-1]) / 2
    return np.concatenate([[s[0] / 2], mids, [(s[-1] + 1.0) / 2]])


def fit_type(scores: np.ndarray, truth: np.ndarray, start: float) -> float:
    """One type's threshold (see the module's docstring)."""
    cand = candidates(scores)
    acc = ((scores[None, :] > cand[:, None]) == truth[None, :]).mean(axis=1)
    best = np.flatnonzero(acc >= acc.max() - 1e-12)
    return float(cand[best[np.argmin(np.abs(cand[best] - start))]])


def fit(scores: Mapping[str, np.ndarray], risk: np.ndarray, kinds: Sequence[str | None], types: Sequence[str],
        start: Mapping[str, float]) -> dict[str, float]:
    """Thresholds per type fitted on the given scenes (``scores[type]``: one activation per scene)."""
    kinds = np.asarray([k if k is not None else "" for k in kinds], dtype=object)
    return {t: fit_type(np.asarray(scores[t], dtype=np.float64), np.asarray(risk, dtype=bool) & (kinds == t), start[t])
            for t in types}


def decide(scores: Mapping[str, np.ndarray], thresholds: Mapping[str, float], types: Sequence[str]) -> np.ndarray:
    """Per scene: risky for some type."""
    return np.any([np.asarray(scores[t]) > thresholds[t] for t in types], axis=0)


def held_out_thresholds(scores: Mapping[str, Sequence[float]], risk: Sequence[bool], kinds: Sequence[str | None],
                        types: Sequence[str], start: Mapping[str, float]) -> list[dict[str, float]]:
    """Per scene, the thresholds fitted on every *other* scene (leave-one-scene-out): no scene's own
    annotations set the thresholds that decide it. One scene alone keeps ``start``."""
    s = {t: np.asarray(scores[t], dtype=np.float64) for t in types}
    y = np.asarray(risk, dtype=bool)
    k = np.asarray([x if x is not None else "" for x in kinds], dtype=object)
    n = len(y)
    keep = [np.arange(n) != i for i in range(n)]
    return [fit({t: s[t][m] for t in types}, y[m], k[m], types, start) if m.any() else dict(start) for m in keep]


def fit_cross_validated(scores: Mapping[str, Sequence[float]], risk: Sequence[bool], kinds: Sequence[str | None],
                        types: Sequence[str], start: Mapping[str, float], *,
                        folds: Sequence[Mapping[str, float]] | None = None) -> dict:
    """Fit on all scenes, and judge the fit by leave-one-scene-out cross-validation.

    Returns ``thresholds`` (fitted on every scene), ``start`` and ``cross_validated``: the scene
    decision's accuracy and confusion when each scene is predicted by thresholds fitted without
    it, per-type accuracy likewise, the held-out thresholds' spread, and the same figures for the
    start thresholds (no fitting) beside them. ``folds``: the leave-one-scene-out thresholds where
    the caller already has them (:func:`held_out_thresholds` of the same inputs).
    """
    types = list(types)
    s = {t: np.asarray(scores[t], dtype=np.float64) for t in types}
    y = np.asarray(risk, dtype=bool)
    k = np.asarray([x if x is not None else "" for x in kinds], dtype=object)
    n = len(y)
    held = np.zeros(n, dtype=bool)
    held_type = {t: np.zeros(n, dtype=bool) for t in types}
    folds = held_out_thresholds(s, y, k, types, start) if folds is None else folds
    for i, th in enumerate(folds):
        held[i] = decide({t: s[t][i:i + 1] for t in types}, th, types)[0]
        for t in types:
            held_type[t][i] = s[t][i] > th[t]

    def judged(pred: np.ndarray, per_type: dict[str, np.ndarray]) -> dict:
        out = metrics.binary_metrics(y, pred.astype(float), 0.5)
        out = {key: out[key] for key in ("scenes", "accuracy", "confusion", "precision", "recall", "f1")}
        out["per_type_accuracy"] = {t: float(np.mean(per_type[t] == (y & (k == t)))) if n else None for t in types}
        return out

    start_pred = decide(s, start, types) if n else np.zeros(0, bool)
    return {
        "thresholds": fit(s, y, k, types, start) if n else dict(start),
        "start": dict(start),
        "rule": RULE,
        "cross_validated": {
            "method": "leave-one-scene-out", "folds": n, **judged(held, held_type),
            "fold_thresholds": {t: {"min": float(min(f[t] for f in folds)), "max": float(max(f[t] for f in folds))}
                                for t in types} if folds else {},
        },
        "start_thresholds": judged(start_pred, {t: s[t] > start[t] for t in types}),
    }
