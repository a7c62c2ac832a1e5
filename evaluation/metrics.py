"""Plain metrics used by the evaluation: binary decisions, ROC, confusion, map centroids and IoU."""
from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.stats import rankdata


def _ratio(num: float, den: float) -> float | None:
    return float(num / den) if den else None


def binary_metrics(truth: Sequence[bool], score: Sequence[float], threshold: float, *, strict: bool = False) -> dict:
    """Accuracy, confusion, precision/recall/F1 at ``score >= threshold`` (``strict``: ``score >
    threshold``, the scorer's and the threshold fit's rule), and ROC AUC over all thresholds."""
    y = np.asarray(truth, dtype=bool)
    s = np.asarray(score, dtype=np.float64)
    pred = s > threshold if strict else s >= threshold
    tp = int(np.sum(pred & y)); fp = int(np.sum(pred & ~y))
    fn = int(np.sum(~pred & y)); tn = int(np.sum(~pred & ~y))
    precision, recall = _ratio(tp, tp + fp), _ratio(tp, tp + fn)
    f1 = _ratio(2 * tp, 2 * tp + fp + fn)
    return {
        "scenes": int(len(y)),
        "threshold": float(threshold),
        "accuracy": _ratio(tp + tn, len(y)),
        "confusion": {"labels": ["not risky", "risky"], "matrix": [[tn, fp], [fn, tp]],
                      "tp": tp, "fp": fp, "fn": fn, "tn": tn},
        "precision": precision,
        "recall": recall,
        "f1": f1,
        "roc_auc": roc_auc(y, s),
        "roc": roc_curve(y, s),
    }


def constant_call(confusion: dict) -> str | None:
    """``"risky"`` / ``"not risky"`` when a binary confusion (``tp, fp, fn, tn``) shows one call for
    every scene (its accuracy is then only the share of scenes of that kind), else None."""
    if confusion["tn"] + confusion["fn"] == 0 and confusion["tp"] + confusion["fp"] > 0:
        return "risky"
    if confusion["tp"] + confusion["fp"] == 0 and confusion["tn"] + confusion["fn"] > 0:
        return "not risky"
    return None


def roc_auc(truth: np.ndarray, score: np.ndarray) -> float | None:
    """Area under the ROC curve (Mann–Whitney U, ties counted half); None without both classes."""
    y = np.asarray(truth, dtype=bool)
    pos, neg = int(y.sum()), int((~y).sum())
    if pos == 0 or neg == 0:
        return None
    ranks = rankdata(np.asarray(score, dtype=np.float64))
    return float((ranks[y].sum() - pos * (pos + 1) / 2) / (pos * neg))


def roc_curve(truth: np.ndarray, score: np.ndarray) -> dict | None:
    """ROC points (false/true positive rates) at every distinct score, highest threshold first."""
    y = np.asarray(truth, dtype=bool)
    pos, neg = int(y.sum()), int((~y).sum())
    if pos == 0 or neg == 0:
        return None
    s = np.asarray(score, dtype=np.float64)
    thresholds = np.unique(s)[::-1]
    pred = s[None, :] >= thresholds[:, None]
    tpr = (pred & y).sum(axis=1) / pos
    fpr = (pred & ~y).sum(axis=1) / neg
    # the first point (nothing predicted risky) has no finite threshold: JSON null
    return {"thresholds": [None, *thresholds.tolist()],
            "fpr": [0.0, *fpr.tolist()], "tpr": [0.0, *tpr.tolist()]}


def confusion(truth: Sequence[str], predicted: Sequence[str], labels: Sequence[str]) -> dict:
    """Rows = truth, columns = prediction, over ``labels``; accuracy = the diagonal's share."""
    index = {label: i for i, label in enumerate(labels)}
    matrix = np.zeros((len(labels), len(labels)), dtype=np.int64)
    for t, p in zip(truth, predicted):
        matrix[index[t], index[p]] += 1
    total = int(matrix.sum())
    return {"labels": list(labels), "matrix": matrix.tolist(), "scenes": total,
            "accuracy": _ratio(int(np.trace(matrix)), total)}


def centroid(heatmap: np.ndarray) -> tuple[float, float] | None:
    """Intensity-weighted centroid (x, y) in pixels; None for an all-zero map."""
    m = np.asarray(heatmap)
    cols = m.sum(axis=0, dtype=np.float64)          # no full-size float64 copy of the map
    total = cols.sum()
    if not np.isfinite(total) or total <= 0:
        return None
    rows = m.sum(axis=1, dtype=np.float64)
    return float(cols @ np.arange(m.shape[1]) / total), float(rows @ np.arange(m.shape[0]) / total)


def squared_distance(a: tuple[float, float] | None, b: tuple[float, float] | None) -> float | None:
    if a is None or b is None:
        return None
    return float((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2)


def iou(a: np.ndarray, b: np.ndarray, threshold: float) -> float | None:
    """IoU of ``a >= threshold`` and ``b >= threshold``; None when both are empty."""
    x, y = np.asarray(a) >= threshold, np.asarray(b) >= threshold
    union = int(np.count_nonzero(x | y))
    return float(np.count_nonzero(x & y) / union) if union else None


def summary(values: Sequence[float | None]) -> dict:
    """Mean / median / count of the values that are not None."""
    v = np.asarray([x for x in values if x is not None], dtype=np.float64)
    if len(v) == 0:
        return {"mean": None, "median": None, "scenes": 0}
    return {"mean": float(v.mean()), "median": float(np.median(v)), "scenes": int(len(v))}
