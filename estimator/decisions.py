"""A scene's type by highest activation: the one rule that scoring and evaluation share.

The type whose map has the highest peak wins; peaks within :data:`PEAK_TIE` of the highest are
tied (the paper's maps are divided by their maximum, so every painted type peaks at 1.0), and a
tie goes to the type whose map has the highest mean activation (the most risk over the scene),
then to the first type in the prior's order.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Callable, Mapping, Sequence

import cv2
import numpy as np

from warehouse.errors import UserError

PEAK_TIE = 1e-6


def map_mean(heat: np.ndarray) -> float:
    """A map's mean activation (accumulated in float64; the same number wherever it is asked)."""
    if heat.ndim == 2 and heat.size and heat.dtype in (np.float32, np.float64) and heat.flags.c_contiguous:
        return float(cv2.mean(heat)[0])
    return float(np.mean(heat, dtype=np.float64)) if heat.size else 0.0


def highest_activation(types: Sequence[str], peak: Mapping[str, float],
                       mean: Mapping[str, float] | Callable[[str], float]) -> str | None:
    """The scene's type among ``types`` (those in ``peak``), or None when there is none.

    ``mean`` (a mapping or a function of the type) is consulted only for types tied on the peak,
    so a caller can compute it lazily.
    """
    present = [t for t in types if t in peak]
    if not present:
        return None
    top = max(float(peak[t]) for t in present)
    tied = [t for t in present if float(peak[t]) >= top - PEAK_TIE]
    if len(tied) == 1:
        return tied[0]
    mean_of = mean if callable(mean) else mean.__getitem__
    means = {t: float(mean_of(t)) for t in tied}
    best = max(means.values())
    return next(t for t in tied if means[t] == best)   # the first type in order among equal means


# -- per-type thresholds -------------------------------------------------------------------------
# A scene is risky for type a when its activation exceeds t_a. The default t_a comes from the prior
# version: the THRESHOLD_QUANTILE quantile of R(o, a) over the version's kept objects whose role is
# "object" (each object once). So a scene is risky for a when it holds an object (or context raises
# one) as prone to a as the top tenth of the vocabulary's objects: falls are a third of all reports,
# and one level for every type made every scene with a floor or a chair "fall risky".
THRESHOLD_QUANTILE = 0.9
FALLBACK_THRESHOLD = 0.5           # a prior without kept objects (nothing to take a quantile of)
THRESHOLDS_KIND = "homerisk-thresholds/1"


def prior_thresholds(prior, surfaces=frozenset(), quantile: float = THRESHOLD_QUANTILE) -> dict[str, float]:
    """Per-type thresholds of a prior version by the rule above (``surfaces``: classes left out)."""
    table = getattr(prior, "object_risk", None)
    out = {}
    for name in prior.types:
        risks = np.zeros(0)
        if table is not None and len(table):
            rows = table[(table["accident_type"] == name) & ~table["excluded"].astype(bool)
                         & ~table["object"].isin(list(surfaces))]
            risks = rows["risk"].to_numpy(dtype=np.float64)
            risks = risks[np.isfinite(risks)]
        out[name] = float(np.quantile(risks, quantile)) if len(risks) else FALLBACK_THRESHOLD
    return out


def calibrated(score: float, threshold: float) -> float:
    """``score`` on a scale where each type's threshold sits at 0.5 (piecewise linear, monotone:
    [0, t] → [0, 0.5], [t, 1] → [0.5, 1]), so scores of types with different thresholds compare."""
    score, t = float(score), float(threshold)
    if score <= t:
        return 0.5 * score / t if t > 0 else 0.5
    return 0.5 + 0.5 * (score - t) / (1.0 - t) if t < 1 else 1.0


def risky_types(scores: Mapping[str, float], thresholds: Mapping[str, float], types: Sequence[str]) -> list[str]:
    """The types whose score exceeds its own threshold, largest margin first (:func:`largest_margin`)."""
    above = [t for t in types if t in scores and float(scores[t]) > float(thresholds[t])]
    margin = {t: calibrated(scores[t], thresholds[t]) - 0.5 for t in above}
    return sorted(above, key=lambda t: -margin[t])        # stable: equal margins keep the type order


def largest_margin(scores: Mapping[str, float], thresholds: Mapping[str, float], types: Sequence[str]) -> str | None:
    """A scene's type when per-type thresholds decide: among the types above their own threshold, the
    one furthest above it on the calibrated scale (``calibrated(score, t) - 0.5``: a score 0.05 over
    a threshold of 0.95 is as far as it can go, 0.05 over 0.5 is a tenth of the way); ties go to
    the first in type order. None when no type is above its threshold."""
    above = risky_types(scores, thresholds, types)
    return above[0] if above else None


def write_thresholds(path, thresholds: dict[str, float], **facts) -> None:
    """A thresholds file (JSON: ``kind``, ``thresholds`` per type, plus ``facts``), written atomically."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")   # per process: concurrent writers never share it
    tmp.write_text(json.dumps({"kind": THRESHOLDS_KIND, "thresholds": thresholds, **facts}, indent=2) + "\n",
                   encoding="utf-8")
    os.replace(tmp, path)


def read_thresholds(path, types: Sequence[str]) -> dict:
    """A thresholds file (``homerisk evaluate --fit-thresholds``): its JSON, checked against ``types``."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UserError(f"Thresholds file {path} does not exist.") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise UserError(f"Thresholds file {path} is not readable JSON ({err}).") from None
    except RecursionError:
        raise UserError(f"Thresholds file {path} nests arrays or objects too deeply to read.") from None
    if not isinstance(data, dict) or data.get("kind") != THRESHOLDS_KIND or not isinstance(data.get("thresholds"), dict):
        raise UserError(f"Thresholds file {path} is not a homerisk thresholds file (written by "
                        f"'homerisk evaluate --fit-thresholds').")
    values = data["thresholds"]
    missing = [t for t in types if t not in values]
    if missing:
        raise UserError(f"Thresholds file {path} has no threshold for {', '.join(missing)}.")
    for name in types:
        v = values[name]
        if not isinstance(v, (int, float)) or isinstance(v, bool) or not 0.0 <= float(v) <= 1.0:
            raise UserError(f"Thresholds file {path}: the threshold of {name} must be a number in [0, 1], not {v!r}.")
    return data


def run_thresholds(params: dict, types: Sequence[str]) -> dict[str, float]:
    """A run's per-type decision thresholds from its ``run.json`` ``params``; a run from before them:
    its one ``threshold`` for every type, else 0.5."""
    given = (params or {}).get("thresholds") or {}
    single = (params or {}).get("threshold")
    default = float(single) if isinstance(single, (int, float)) and not isinstance(single, bool) else FALLBACK_THRESHOLD
    return {t: float(given.get(t, default)) for t in types}
