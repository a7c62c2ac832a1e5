"""The scene graph: nodes, φ_distance, edge weights per mode."""
from __future__ import annotations

import numpy as np
import pytest

from estimator.graph import build_graph, phi_distance
from estimator_fakes import KITCHEN


def test_phi_distance_is_distance_over_max_and_unknown_centroids_carry_no_weight():
    c = np.array([[0, 0, 0], [3, 4, 0], [0, 0, 10], [np.nan] * 3], dtype=float)
    d = phi_distance(c)
    assert d[0, 1] == pytest.approx(5 / np.sqrt(125)) and d[1, 2] == pytest.approx(1.0)
    assert d[0, 2] == pytest.approx(10 / np.sqrt(125))
    assert np.all(d[3, :3] == 1.0) and np.all(d[:3, 3] == 1.0)
    assert np.all(np.diag(d) == 0) and np.allclose(d, d.T)
    assert np.all(phi_distance(np.zeros((3, 3))) == 0)   # all in one place: every pair at distance 0


def test_build_graph_keeps_non_excluded_objects_in_input_order():
    labels = ["towel", "lamp", "unicorn", "stove", "towel"]
    cents = [(0, 0, 1), (0, 0, 2), None, (0, 0, 1.5), None]
    g = build_graph(labels, cents, KITCHEN)
    assert g.nodes.tolist() == [0, 3, 4] and g.labels == ["towel", "stove", "towel"]
    assert g.prior_risk[1].tolist() == [0.05, 0.70, 0.25]
    fire = KITCHEN.types.index("fire")
    assert g.phi[fire, 0, 1] == pytest.approx(7 / 13)          # DESIGN §1 worked example
    assert g.phi[fire, 0, 2] == pytest.approx(1 / 3)            # same-label pair: k / (k·N)
    w = g.weights("paper")
    assert w[fire, 0, 1] == 0.0             # the only known pair is the farthest: φ_distance = 1
    assert np.all(w[:, 2, :] == 0) and np.all(w[:, :, 2] == 0)  # no centroid: no weight


def test_damped_weights_keep_only_evidence_above_chance():
    g = build_graph(["towel", "stove", "chair"], [(0, 0, 0), (0, 0, 1), (0, 0, 2)], KITCHEN)
    fire = KITCHEN.types.index("fire")
    w = g.weights("damped")
    lift = (7 / 13 - 1 / 3) / (1 - 1 / 3)
    assert w[fire, 0, 1] == pytest.approx(lift * (1 - 0.5))
    assert np.all(w[:, 0, 2] == 0) and np.all(w[:, 1, 2] == 0)   # pairs the data say nothing about
    assert w[KITCHEN.types.index("cut"), 0, 1] == 0              # 1/13 is below chance: no context


def test_empty_graph():
    g = build_graph([], [], KITCHEN)
    assert g.n == 0 and g.weights("paper").shape == (3, 0, 0)
