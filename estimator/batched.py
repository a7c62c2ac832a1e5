"""Propagation for many scenes at once: graphs padded into one torch tensor (CPU, or CUDA).

Rows are (scene, accident type) pairs; padded nodes are masked out. ``paper`` keeps the paper's
in-place (Gauss–Seidel) order: the node loop stays sequential and is vectorised over rows, so it
matches :func:`estimator.propagation.propagate_paper` to rounding. ``damped`` has an acyclic dependency
graph, so its fixed point is one batched triangular solve; Jacobi sweeps would reach the same
point only after ``depth + 1`` sweeps, in-place sweeps in risk order after one.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch

from estimator.propagation import (DAMPED_KAPPA, PAPER_EPSILON, PAPER_MAX_ITERATIONS,
                                   PAPER_TOLERANCE)


def default_device() -> torch.device:
    """CUDA when present, else CPU."""
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


@dataclass
class Batch:
    """Padded graphs: ``risk`` (B, T, n), ``weights`` (B, T, n, n), ``valid`` (B, n)."""

    risk: torch.Tensor
    weights: torch.Tensor
    valid: torch.Tensor
    sizes: list[int]


@dataclass
class BatchedPropagation:
    """Results per scene: ``initial``/``final`` (B, T, n) padded with 0; ``iterations`` (B, T)."""

    initial: torch.Tensor
    final: torch.Tensor
    iterations: torch.Tensor
    converged: torch.Tensor

    def scene(self, b: int, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Initial and final risks of scene ``b`` with ``n`` nodes, as (n, T) arrays."""
        return (self.initial[b, :, :n].T.cpu().numpy(), self.final[b, :, :n].T.cpu().numpy())


def pad(risks: Sequence[np.ndarray], weights: Sequence[np.ndarray], *, device=None,
        dtype=torch.float64) -> Batch:
    """Pad per-scene ``risk`` (n, T) and ``weights`` (T, n, n) arrays into one :class:`Batch`."""
    device = device or default_device()
    sizes = [int(r.shape[0]) for r in risks]
    b, n = len(sizes), max(sizes, default=0)
    t = int(weights[0].shape[0]) if weights else 0
    risk = np.zeros((b, t, n))
    w = np.zeros((b, t, n, n))
    valid = np.zeros((b, n), dtype=bool)
    for k, (r, wk) in enumerate(zip(risks, weights)):
        m = sizes[k]
        risk[k, :, :m] = np.asarray(r).T
        w[k, :, :m, :m] = wk
        valid[k, :m] = True
    as_t = lambda x: torch.as_tensor(x, dtype=dtype, device=device)  # noqa: E731
    return Batch(risk=as_t(risk), weights=as_t(w), valid=torch.as_tensor(valid, device=device), sizes=sizes)


def _minmax(r: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Row-wise min-max over valid entries; rows whose max equals their min are left as they are."""
    inf = torch.tensor(float("inf"), dtype=r.dtype, device=r.device)
    lo = torch.where(valid, r, inf).amin(1, keepdim=True)
    hi = torch.where(valid, r, -inf).amax(1, keepdim=True)
    spread = hi - lo
    ok = spread > 0
    out = torch.where(ok, (r - lo) / torch.where(ok, spread, torch.ones_like(spread)), r)
    return torch.where(valid, out, torch.zeros_like(r))


def propagate_paper_batched(batch: Batch, *, epsilon: float = PAPER_EPSILON, tolerance: float = PAPER_TOLERANCE,
                            max_iterations: int = PAPER_MAX_ITERATIONS) -> BatchedPropagation:
    """The paper's Algorithm 1, in place node by node, on every (scene, type) row at once."""
    b, t, n = batch.risk.shape
    valid = batch.valid[:, None, :].expand(b, t, n).reshape(b * t, n)
    # node-major copies, so that node i's row of weights is one contiguous (rows, n) block;
    # padded weights are 0, so padded nodes add nothing to either sum
    w = batch.weights.reshape(b * t, n, n).transpose(0, 1).contiguous()
    w_abs = w.abs()
    r = _minmax(batch.risk.reshape(b * t, n).clone(), valid)
    initial = r.clone()
    active = valid.any(1)
    iterations = torch.zeros(b * t, dtype=torch.int64, device=r.device)
    converged = ~active
    zero = torch.zeros((), dtype=r.dtype, device=r.device)
    for _ in range(max_iterations):
        if not bool(active.any()):
            break
        largest = torch.zeros(b * t, dtype=r.dtype, device=r.device)
        moving = (active[:, None] & valid).T.contiguous()        # (n, rows): which rows update node i
        for i in range(n):
            gap = (r - r[:, i:i + 1]).clamp_(min=0.0)             # r_j − r_i where r_j > r_i, else 0
            influence = torch.linalg.vecdot(w[i], gap)
            total_weight = torch.linalg.vecdot(w_abs[i], gap.sign_())
            delta = torch.where(moving[i], influence / (total_weight + epsilon), zero)
            r[:, i] = (r[:, i] + delta).clamp_(0.0, 1.0)
            torch.maximum(largest, delta.abs(), out=largest)
        r = torch.where(active[:, None], _minmax(r, valid), r)
        iterations += active.long()
        done = active & (largest < tolerance)
        converged |= done
        active &= ~done
    shape = (b, t, n)
    return BatchedPropagation(initial.reshape(shape), r.reshape(shape), iterations.reshape(b, t), converged.reshape(b, t))


def propagate_damped_batched(batch: Batch, *, kappa: float = DAMPED_KAPPA) -> BatchedPropagation:
    """The damped mode on every (scene, type) row at once, solved exactly.

    Its fixed point ``(κ + Σ_H w) r_i − Σ_H w_ij r_j = κ r⁰_i`` is a linear system whose matrix,
    with nodes sorted from riskiest to safest, is lower triangular: one batched triangular solve
    (the same forward substitution that the per-scene code runs, for all rows at once).
    """
    b, t, n = batch.risk.shape
    valid = batch.valid[:, None, :].expand(b, t, n).reshape(b * t, n)
    r0 = batch.risk.reshape(b * t, n)
    order = torch.argsort(-r0, dim=1, stable=True)
    r0s = torch.gather(r0, 1, order)
    vs = torch.gather(valid, 1, order)
    w = batch.weights.reshape(b * t, n, n)
    w = torch.gather(torch.gather(w, 1, order[:, :, None].expand(-1, -1, n)), 2, order[:, None, :].expand(-1, n, -1))
    higher = (r0s[:, None, :] > r0s[:, :, None]) & vs[:, None, :] & vs[:, :, None]
    w = w * higher
    denom = kappa + w.sum(2)
    system = torch.diag_embed(denom) - w
    rhs = (kappa * r0s)[:, :, None]
    solved = torch.linalg.solve_triangular(system, rhs, upper=False)[:, :, 0]
    r = torch.empty_like(solved).scatter_(1, order, solved)
    r = torch.where(valid, r, torch.zeros_like(r))
    shape = (b, t, n)
    ones = torch.ones((b, t), dtype=torch.int64, device=r.device)
    return BatchedPropagation(r0.reshape(shape).clone(), r.reshape(shape), ones, ones.bool())


def propagate_batched(mode: str, batch: Batch, **params) -> BatchedPropagation:
    """Dispatch on ``mode``."""
    b, t, n = batch.risk.shape
    if n == 0 or b * t == 0:   # nothing to propagate
        flag = torch.ones((b, t), dtype=torch.bool, device=batch.risk.device)
        return BatchedPropagation(batch.risk.clone(), batch.risk.clone(), torch.zeros((b, t), dtype=torch.int64), flag)
    if mode == "paper":
        return propagate_paper_batched(batch, **params)
    if mode == "damped":
        return propagate_damped_batched(batch, **params)
    raise ValueError(f"unknown propagation mode {mode!r}")
