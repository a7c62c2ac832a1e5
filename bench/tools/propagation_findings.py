"""What the two propagation modes do on small random scenes: ``python -m bench.tools.propagation_findings``.

Prints one JSON object (the figures quoted in docs/estimator.md): how often paper mode
converges, how often a node loses risk, how little edge size matters to it, and the damped
mode's behaviour on the same scenes.
"""
from __future__ import annotations

import json

import numpy as np

from estimator.propagation import propagate_damped, propagate_paper


def random_graph(rng: np.random.Generator, n: int):
    risk = rng.uniform(0.02, 0.9, n)
    w = rng.uniform(0.0, 0.6, (n, n))
    np.fill_diagonal(w, 0.0)
    return risk, w


def per_size(sizes=(2, 3, 5, 10, 25), scenes: int = 200, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    out = {}
    for n in sizes:
        converged = lost = damped_rise = 0
        damped_lowest = np.inf
        for _ in range(scenes):
            risk, w = random_graph(rng, n)
            p = propagate_paper(risk, w)
            converged += p.converged
            lost += float(np.max(p.initial - p.final)) > 0.05
            d = propagate_damped(risk, w)
            damped_rise += float(np.mean(d.final - d.initial))
            damped_lowest = min(damped_lowest, float(np.min(d.final - d.initial)))
        out[str(n)] = {"paper_converged_share": converged / scenes, "paper_some_node_lost_over_0.05_share": lost / scenes,
                       "damped_mean_rise": round(damped_rise / scenes, 4),
                       "damped_smallest_change": damped_lowest}
    return out


def edge_size() -> dict:
    """Three objects, every edge of one size: paper's result barely moves, damped's does."""
    risk = np.array([0.2, 0.5, 0.9])
    out = {}
    for size in (1e-4, 1e-2, 0.1, 1.0):
        w = np.full((3, 3), size)
        np.fill_diagonal(w, 0.0)
        out[str(size)] = {"paper": np.round(propagate_paper(risk, w).final, 4).tolist(),
                          "damped": np.round(propagate_damped(risk, w).final, 4).tolist()}
    return out


def scale() -> dict:
    """The same scene at two absolute levels: paper returns the same picture, damped keeps the level."""
    risk, w = random_graph(np.random.default_rng(3), 5)
    return {level: {"paper_max": float(propagate_paper(risk * f, w).final.max()),
                    "damped_max": round(float(propagate_damped(risk * f, w).final.max()), 4)}
            for level, f in (("as is", 1.0), ("ten times safer", 0.1))}


def main() -> None:
    print(json.dumps({"random_scenes": per_size(), "edge_size": edge_size(), "absolute_level": scale()}, indent=2))


if __name__ == "__main__":
    main()
