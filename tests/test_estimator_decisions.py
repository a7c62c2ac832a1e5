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
