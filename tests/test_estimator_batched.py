"""The batched torch propagation against the per-scene implementation."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from hypothesis import given, settings, strategies as st

from estimator.batched import pad, propagate_batched
from estimator.propagation import propagate


def scenes(seed: int, count: int, max_n: int, types: int = 3):
    rng = np.random.default_rng(seed)
    risks, weights = [], []
    for _ in range(count):
        n = int(rng.integers(0, max_n + 1))
        r = rng.uniform(0.02, 0.9, (n, types))
        if n >= 3:
            r[:2] = r[2]          # ties, as same-label objects give
        w = rng.uniform(0.0, 0.7, (types, n, n))
        w[:, np.arange(n), np.arange(n)] = 0.0
        risks.append(r)
        weights.append(w)
    return risks, weights


def per_scene(mode, risks, weights):
    return [np.stack([propagate(mode, r[:, a], w[a]).final for a in range(r.shape[1])], axis=1).reshape(r.shape)
            for r, w in zip(risks, weights)]


@pytest.mark.parametrize("mode", ["paper", "damped"])
@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10**6), count=st.integers(1, 6), max_n=st.integers(0, 9))
def test_batched_equals_per_scene(mode, seed, count, max_n):
    risks, weights = scenes(seed, count, max_n)
    out = propagate_batched(mode, pad(risks, weights, device="cpu"))
    for b, expected in enumerate(per_scene(mode, risks, weights)):
        _, final = out.scene(b, len(expected))
        assert final.shape == expected.shape
        assert np.max(np.abs(final - expected), initial=0.0) < 1e-7   # summation order, amplified by 100 sweeps
        assert np.all((final >= 0) & (final <= 1))


def test_padding_is_zero_and_iterations_are_per_row():
    risks, weights = scenes(5, 4, 8)
    risks[0] = np.array([[0.3, 0.3, 0.3], [0.3, 0.3, 0.3]])   # constant: paper converges at once
    weights[0] = np.ones((3, 2, 2))
    out = propagate_batched("paper", pad(risks, weights, device="cpu"))
    assert out.iterations[0].tolist() == [1, 1, 1] and bool(out.converged[0].all())
    for b, r in enumerate(risks):
        assert torch.all(out.final[b, :, len(r):] == 0)


def test_bench_calling_convention():
    # bench/suites/batched.py: pad(list of (n, T), list of (T, n, n)) then .final is (B, T, n)
    risks, weights = scenes(9, 3, 5)
    risks = [np.resize(r, (5, 3)) for r in risks]
    weights = [np.resize(w, (3, 5, 5)) for w in weights]
    out = propagate_batched("paper", pad(risks, weights, device=torch.device("cpu")))
    assert tuple(out.final.shape) == (3, 3, 5)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device on this machine")
@pytest.mark.parametrize("mode", ["paper", "damped"])
def test_cuda_equals_cpu(mode):
    risks, weights = scenes(1, 32, 20)
    cpu = propagate_batched(mode, pad(risks, weights, device="cpu")).final
    gpu = propagate_batched(mode, pad(risks, weights, device="cuda")).final.cpu()
    assert float((cpu - gpu).abs().max()) < 1e-6
