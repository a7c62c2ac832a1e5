"""What a report says about the quality of one prior version: cross-validated log-loss and Brier per
smoothing mode and baseline (``priors.evaluate.evaluate_priors``), and a calibration chart.

The figures are computed from the warehouse through the priors package (never read directly) and
kept as ``quality.json`` in the report folder: a later report of the same version over the same
inputs reuses them instead of computing them again.
"""
from __future__ import annotations

import json
from pathlib import Path

from reports import charts
from reports.prior_section import Picture
from warehouse.errors import UserError

CACHE_NAME = "quality.json"
BASELINES = {"raw", "base_rate", "singles"}
DEFAULT_FOLDS, DEFAULT_SEED = 5, 0


def check_version(figures: dict, version: str, origin: str = "The prior quality figures") -> None:
    """Refuse figures evaluated for another version (or for no version) than the report's."""
    if not isinstance(figures, dict):
        raise UserError(f"{origin} are not the JSON object that `homerisk priors evaluate {version} --json` prints.")
    theirs = figures.get("version")
    if theirs != version:
        what = f"of version {theirs}" if theirs else "of no prior version"
        raise UserError(f"{origin} are {what}, not of the report's version {version}; "
                        f"compute them with `homerisk priors evaluate {version} --json`.")


def _cache_valid(cached: dict, version: str, manifest: dict) -> bool:
    inputs = sorted(i.get("sha256") for i in manifest.get("inputs") or [])
    return (cached.get("version") == version and sorted(cached.get("inputs") or []) == inputs
            and cached.get("folds") == DEFAULT_FOLDS and cached.get("seed") == DEFAULT_SEED)


def compute(warehouse, priors_dir, version: str, manifest: dict, cache_dir: Path) -> tuple[dict | None, str | None]:
    """``(figures, note)``: the cached figures of ``version`` when still valid, else computed by
    ``evaluate_priors``; ``note`` says why there are none (no warehouse, inputs gone, ...)."""
    cache = Path(cache_dir) / CACHE_NAME
    if cache.is_file():
        try:
            cached = json.loads(cache.read_text(encoding="utf-8"))
            if _cache_valid(cached, version, manifest):
                return cached, None
        except (OSError, json.JSONDecodeError, UnicodeDecodeError):
            pass
    if warehouse is None or not Path(warehouse).exists():
        return None, f"no warehouse at {warehouse}, so the prior quality could not be computed"
    from priors.evaluate import evaluate_priors  # lazy: a cached quality section loads no duckdb (~0.3 s)

    try:
        figures = evaluate_priors(warehouse, priors_dir=priors_dir, version=version,
                                  folds=DEFAULT_FOLDS, seed=DEFAULT_SEED)
    except UserError as err:      # the report still renders; it says why the section is empty
        return None, f"the prior quality could not be computed: {err}"
    return figures, None


def chosen_modes(manifest: dict) -> tuple[str, str]:
    """The evaluation's names of the object and pair modes this version was built with."""
    params = manifest.get("params") or {}
    single = params.get("smoothing") or "laplace"
    pair = params.get("pair_smoothing") or "laplace"
    if pair == "shrunk" and single == "empirical-bayes":
        pair = "shrunk/empirical-bayes"
    return single, pair


def _rows(scores: dict, types: list[str], chosen: str) -> list[dict]:
    log_loss, brier = scores.get("log_loss") or {}, scores.get("brier") or {}
    rows = []
    for mode, ll in log_loss.items():
        if ll is None:
            continue
        br = brier.get(mode) or {}
        rows.append({"mode": mode, "baseline": mode in BASELINES, "chosen": mode == chosen,
                     "values": [ll.get("overall"), *(ll.get(t) for t in types), br.get("overall"), *(br.get(t) for t in types)]})
    if rows:   # the best (lowest) figure of every column, to print in bold
        for i in range(len(rows[0]["values"])):
            column = [r["values"][i] for r in rows if r["values"][i] is not None]
            best = min(column) if column else None
            for r in rows:
                r.setdefault("best", []).append(best is not None and r["values"][i] == best)
    return rows


def content(figures: dict | None, manifest: dict, note: str | None = None) -> tuple[dict | None, list[Picture]]:
    """Template fields and the calibration picture of ``evaluate_priors`` figures."""
    if not figures:
        return ({"note": note} if note else None), []
    types = list((figures.get("params") or {}).get("types") or [])
    single, pair = chosen_modes(manifest)
    pairs = figures.get("pairs") or {}
    section = {
        "note": note, "folds": figures.get("folds"), "seed": figures.get("seed"), "reports": figures.get("reports"),
        "cases": figures.get("cases"), "pair_cases": figures.get("pair_cases"), "types": types,
        "chosen": {"objects": single, "pairs": pair},
        "columns": ["overall", *types],
        "objects": _rows(figures, types, single), "pairs": _rows(pairs, types, pair),
        "picture": None,
    }
    panels = {"single objects": figures.get("calibration") or {}}
    if pairs.get("calibration") and figures.get("pair_cases"):
        panels["object pairs"] = pairs["calibration"]
    pictures = []
    if any(panels.values()):
        pictures.append(Picture("calibration", charts.calibration_chart(panels, chosen={"single objects": single,
                                                                                        "object pairs": pair},
                                                                        baselines=BASELINES),
                                "Calibration of the held-out predictions"))
        section["picture"] = "calibration"
    return section, pictures


def save(figures: dict | None, folder: Path) -> None:
    """Keep the figures beside the report (the cache of :func:`compute`)."""
    if figures:
        (Path(folder) / CACHE_NAME).write_text(json.dumps(figures, indent=1, default=str) + "\n", encoding="utf-8")
