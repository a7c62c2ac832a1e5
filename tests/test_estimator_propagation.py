"""Propagation: paper mode against an independent pure-Python Algorithm 1, and the damped mode's
promises (edge size matters, absolute level kept, no risk lost)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from estimator import kernels
from estimator.propagation import (contributions, minmax, propagate, propagate_damped,
                                   propagate_paper)


def algorithm1(risk, w, eps=1e-8, tol=1e-4, max_iterations=100):
    """DESIGN §1 "paper mode, exactly", written out with plain lists and loops."""
    r = list(map(float, risk))
    n = len(r)

    def renormalise(values):
        lo, hi = min(values), max(values)
        return values if hi == lo else [(v - lo) / (hi - lo) for v in values]

    r = renormalise(r) if n else r
    for _ in range(max_iterations):
        largest = 0.0
        for i in range(n):
            influence = total = 0.0
            for j in range(n):
                if j != i and r[j] > r[i]:
                    influence += w[i][j] * (r[j] - r[i])
                    total += abs(w[i][j])
            delta = influence / (total + eps)
            r[i] = min(max(r[i] + delta, 0.0), 1.0)
            largest = max(largest, abs(delta))
        r = renormalise(r)
        if largest < tol:
            break
    return r


def damped_by_hand(risk, w, kappa=1.0):
    """The damped mode's fixed point by plain repeated substitution until nothing changes."""
    n = len(risk)
    r = list(map(float, risk))
    for _ in range(n + 1):
        new = []
        for i in range(n):
            num = den = 0.0
            for j in range(n):
                if j != i and risk[j] > risk[i]:
                    num += w[i][j] * (r[j] - risk[i])
                    den += w[i][j]
            new.append(risk[i] + num / (kappa + den))
        r = new
    return r


def random_graph(rng, n):
    risk = rng.uniform(0.02, 0.9, n)
    w = rng.uniform(0.0, 0.7, (n, n))
    np.fill_diagonal(w, 0.0)
    return risk, w


graphs = st.integers(min_value=0, max_value=10**6).flatmap(
    lambda seed: st.integers(min_value=1, max_value=12).map(lambda n: random_graph(np.random.default_rng(seed), n)))


@settings(max_examples=60, deadline=None)
@given(graphs)
def test_paper_matches_pure_python_algorithm1(graph):
    risk, w = graph
    expected = algorithm1(risk, w.tolist())
    assert np.max(np.abs(propagate_paper(risk, w).final - expected)) < 1e-6


@settings(max_examples=40, deadline=None)
@given(graphs)
def test_compiled_kernel_matches_readable_paper(graph):
    risk, w = graph
    initial, final, iterations, converged = kernels.paper_kernel(
        np.ascontiguousarray(np.stack([risk, risk[::-1]])), np.stack([w, w.T]).copy(), 1e-8, 1e-4, 100)
    for a, (r, ww) in enumerate(((risk, w), (risk[::-1], w.T))):
        ref = propagate_paper(r, ww)
        # summation order differs (numpy sums pairwise); 100 sweeps amplify that to ~1e-10
        assert np.max(np.abs(final[a] - ref.final)) < 1e-8
        assert np.max(np.abs(initial[a] - ref.initial)) < 1e-12
        assert iterations[a] == ref.iterations and converged[a] == ref.converged


@settings(max_examples=60, deadline=None)
@given(graphs)
def test_both_modes_keep_risks_in_unit_interval(graph):
    risk, w = graph
    for mode in ("paper", "damped"):
        out = propagate(mode, risk, w).final
        assert np.all(out >= 0.0) and np.all(out <= 1.0)


def test_paper_weights_cancel_edge_size_does_not_matter():
    # Δr_i is a weighted *mean*: a tiny edge moves the lower node as far as a strong one
    risk = np.array([0.2, 0.5, 0.9])
    finals = []
    for size in (1e-4, 1e-2, 1.0):
        w = np.full((3, 3), size)
        np.fill_diagonal(w, 0.0)
        finals.append(propagate_paper(risk, w).final)
    np.testing.assert_allclose(finals[0], finals[2], atol=1e-3)
    np.testing.assert_allclose(finals[1], finals[2], atol=1e-5)


def test_paper_minmax_pins_lowest_to_zero_and_highest_to_one():
    rng = np.random.default_rng(3)
    for n in (3, 6, 15):
        risk, w = random_graph(rng, n)
        out = propagate_paper(risk * 0.1, w).final   # absolute level 10x lower: same picture
        assert out.min() == 0.0 and out.max() == 1.0
        np.testing.assert_allclose(out, propagate_paper(risk, w).final, atol=1e-9)


def test_paper_two_objects_never_change_and_never_converge():
    # the lower node jumps to (almost) the higher one, the min-max then puts it back to 0
    w = np.array([[0.0, 0.9], [0.9, 0.0]])
    out = propagate_paper(np.array([0.1, 0.8]), w)
    np.testing.assert_array_equal(out.final, [0.0, 1.0])
    assert out.iterations == 100 and not out.converged


def test_paper_can_lose_risk_no_neighbour_took():
    # a node whose normalised risk falls although nobody took risk from it
    rng = np.random.default_rng(11)
    losses = []
    for _ in range(50):
        risk, w = random_graph(rng, 5)
        p = propagate_paper(risk, w)
        losses.append(np.max(p.initial - p.final))
    assert max(losses) > 0.1


def test_minmax_leaves_constant_values_alone():
    np.testing.assert_array_equal(minmax(np.array([0.3, 0.3])), [0.3, 0.3])
    assert propagate_paper(np.array([0.4, 0.4, 0.4]), np.ones((3, 3))).final.tolist() == [0.4, 0.4, 0.4]


def test_empty_and_single_node_graphs():
    for mode in ("paper", "damped"):
        assert propagate(mode, np.zeros(0), np.zeros((0, 0))).final.size == 0
        assert propagate(mode, np.array([0.3]), np.zeros((1, 1))).final.tolist() == [0.3]


@settings(max_examples=60, deadline=None)
@given(graphs)
def test_damped_matches_fixed_point_by_hand(graph):
    risk, w = graph
    np.testing.assert_allclose(propagate_damped(risk, w).final, damped_by_hand(risk, w.tolist()), atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(graphs)
def test_damped_loses_no_risk_and_never_passes_the_top(graph):
    risk, w = graph
    out = propagate_damped(risk, w).final
    assert np.all(out >= risk - 1e-15)
    assert out.max() == risk.max()
    assert out[np.argmax(risk)] == risk.max()


def test_damped_edge_size_matters_and_absolute_level_survives():
    risk = np.array([0.2, 0.8])
    raised = [propagate_damped(risk, np.array([[0, s], [s, 0]])).final[0] for s in (0.01, 0.1, 0.5, 1.0)]
    assert raised == sorted(raised) and raised[0] < 0.21 and raised[-1] == pytest.approx(0.5)
    # the same objects in a scene where everything is safer stay safer: no per-scene rescaling
    low = propagate_damped(risk * 0.5, np.array([[0, 0.5], [0.5, 0]])).final
    assert low.max() == pytest.approx(0.4)


@settings(max_examples=40, deadline=None)
@given(graphs)
def test_contributions_add_up_to_each_nodes_rise(graph):
    risk, w = graph
    d = propagate_damped(risk, w)
    c = contributions("damped", d.initial, d.final, w)
    np.testing.assert_allclose(c.sum(1), d.final - d.initial, atol=1e-12)
    assert np.all(c >= 0) and np.all(np.diag(c) == 0)
    p = propagate_paper(risk, w)
    cp = contributions("paper", p.initial, p.final, w)
    np.testing.assert_allclose(cp.sum(1), np.maximum(p.final - p.initial, 0.0), atol=1e-12)


def test_unknown_mode_is_refused():
    with pytest.raises(ValueError, match="unknown propagation mode"):
        propagate("jacobi", np.zeros(1), np.zeros((1, 1)))


@pytest.mark.parametrize("mode", ["damped", "paper"])
def test_contributions_of_all_types_at_once_equal_one_call_per_type(mode):
    """Scoring asks for every type's contributions in one call, with (n, T) results transposed:
    the same numbers, bit for bit, as one call per type."""
    rng = np.random.default_rng(4)
    for n, t in ((1, 3), (7, 2), (24, 3), (50, 1)):
        initial = rng.random((n, t))
        final = np.clip(initial + rng.normal(0.0, 0.2, (n, t)), 0.0, 1.0)
        weights = rng.random((n, n, t)).transpose(2, 0, 1)   # types innermost, as the graph makes them
        together = contributions(mode, initial.T, final.T, weights)
        one_by_one = np.stack([contributions(mode, initial[:, a], final[:, a], weights[a]) for a in range(t)])
        np.testing.assert_array_equal(together, one_by_one)
