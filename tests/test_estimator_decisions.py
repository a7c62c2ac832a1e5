"""The scene's type by highest activation: one rule for scoring and evaluation."""
from __future__ import annotations

from estimator.decisions import PEAK_TIE, highest_activation

TYPES = ("cut", "fire", "fall")


def test_the_highest_peak_wins_and_means_are_not_asked_for():
    def no_mean(t):
        raise AssertionError("the mean is only needed on a tie")

    assert highest_activation(TYPES, {"cut": 0.2, "fire": 0.9, "fall": 0.5}, no_mean) == "fire"


def test_tied_peaks_go_to_the_highest_mean_then_to_type_order():
    peaks = {"cut": 1.0, "fire": 1.0 - PEAK_TIE / 2, "fall": 0.3}
    assert highest_activation(TYPES, peaks, {"cut": 0.1, "fire": 0.2, "fall": 0.9}) == "fire"
    assert highest_activation(TYPES, peaks, {"cut": 0.2, "fire": 0.2, "fall": 0.9}) == "cut"
    assert highest_activation(TYPES, {"cut": 0.5, "fall": 0.5}, lambda t: 0.0) == "cut"


def test_missing_types_are_skipped_and_none_gives_none():
    assert highest_activation(TYPES, {"fall": 0.1}, {}) == "fall"
    assert highest_activation(TYPES, {}, {}) is None


def test_under_per_type_thresholds_the_type_is_the_largest_margin_not_the_highest_activation():
    from estimator.decisions import largest_margin, risky_types

    scores, thresholds = {"cut": 0.73, "fire": 0.71, "fall": 0.46}, {"cut": 0.65, "fire": 0.57, "fall": 0.74}
    assert highest_activation(TYPES, scores, lambda t: 0.0) == "cut"
    assert risky_types(scores, thresholds, TYPES) == ["fire", "cut"]        # margins 0.16 and 0.11, calibrated
    assert largest_margin(scores, thresholds, TYPES) == "fire"
    # calibrated, not raw: 0.04 over 0.95 is most of the way to 1; 0.10 over 0.50 is a fifth of it
    assert largest_margin({"cut": 0.99, "fire": 0.60, "fall": 0.0}, {"cut": 0.95, "fire": 0.50, "fall": 0.5}, TYPES) == "cut"
    assert largest_margin(scores, {t: 0.9 for t in TYPES}, TYPES) is None and risky_types(scores, {t: 0.9 for t in TYPES}, TYPES) == []
    assert risky_types({"cut": 0.5, "fire": 0.5}, {t: 0.5 for t in TYPES}, TYPES) == []      # at the threshold: not above
