"""How much better than the cross-validated priors any per-object prior could be (``priors evaluate --oracle``).

Two bounds on the mean held-out log-loss of the (report, object, type) cases, neither reachable:

- ``in_sample``: priors fitted on *every* report, test folds included, scored on the same cases
  (raw ``count/total``, empirical-Bayes and hierarchical). The raw rate is the in-sample optimum
  of a per-object prior, so no prior of an object's counts scores below it on these cases.
- ``true_rates``: an estimate of the loss of the objects' *true* rates, the raw in-sample loss plus
  the Miller–Madow bias correction (½ per (object, type) with both outcomes observed, over the
  cases × types): what a prior that knew every rate exactly would score on average. A held-out
  prior also pays for estimating the rates from four fifths of the reports, so it stays above it.

``room`` is each bound's distance below the held-out ``reference`` (empirical-Bayes), in percent:
the most any smoothing could gain, and (``true_rates``) the part of it that is not overfitting.
``priors.evaluate.oracle_by_support`` splits it by the objects' training totals.
"""
from __future__ import annotations

import numpy as np

from priors import hierarchy, smoothing
from priors.losses import counts as _counts, log_loss


def true_rate_losses(keys: np.ndarray, y_cases: np.ndarray, n_keys: int) -> np.ndarray:
    """Per case and type [cases, T] the estimated loss of the true rates: the raw in-sample loss plus
    the Miller–Madow ½ of each (object, type) with both outcomes, spread over the object's cases."""
    count, total = _counts(keys, y_cases, n_keys)
    both = (count > 0) & (count < total[:, None])
    return log_loss((count / np.maximum(total, 1)[:, None])[keys], y_cases) + (0.5 * both / np.maximum(total, 1)[:, None])[keys]


def bounds(keys: np.ndarray, y_cases: np.ndarray, n_keys: int, *, reference: float,
           family: np.ndarray | None = None, n_families: int = 0) -> dict:
    """``keys`` [cases] the object (or pair) index of each case, ``y_cases`` [cases, T] its labels,
    ``reference`` the held-out log-loss to compare with. ``family`` [n_keys] (objects only) adds
    the in-sample hierarchical fit."""
    n_types = y_cases.shape[1]
    count, total = _counts(keys, y_cases, n_keys)
    base = np.array([smoothing.pooled_rate(count[:, t], total) for t in range(n_types)])
    strength = np.array([smoothing.fit_strength(count[:, t], total, base[t]) for t in range(n_types)])
    fits = {"raw": count / np.maximum(total, 1)[:, None],
            "empirical-bayes": smoothing.smooth(count, total[:, None], base[None, :], strength[None, :])}
    if family is not None:
        fits["hierarchical"] = hierarchy.fit_all(count, total, family, n_families).risk
    in_sample = {mode: float(log_loss(p[keys], y_cases).mean()) for mode, p in fits.items()}
    true_rates = float(true_rate_losses(keys, y_cases, n_keys).mean())
    room = lambda loss: 100.0 * (1 - loss / reference)
    return {"reference": reference, "in_sample": in_sample, "true_rates": true_rates,
            "room_percent": {"in_sample": room(in_sample["raw"]), "true_rates": room(true_rates)}}
