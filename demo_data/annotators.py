"""The demo's simulated annotators: people who disagree a little, drawn from ground truth.

They stand in for the paper's 14 human annotators on generated scenes only; real annotations
come from the annotation app (DESIGN §7 lines).
"""
from __future__ import annotations

from typing import Iterable, Sequence

import numpy as np

from evaluation.annotations import NONE, Annotation


def simulate_annotators(truths: Iterable[dict], types: Sequence[str], *, annotators: int = 5, seed: int = 0,
                        miss: float = 0.12, false_alarm: float = 0.1, confuse: float = 0.1,
                        context: float = 0.35, jitter_px: int = 6) -> list[Annotation]:
    """Annotations from ground truth (``{"scene_id", "risk", "type", "regions", "hazards"}`` as
    :func:`demo_data.scenes.demo_hazards` gives), by simulated people who disagree a little:
    some miss a hazard, some see one where there is none, some name another type, some also mark
    the context object, and everyone draws a little off. Deterministic for a given ``seed``."""
    rng = np.random.default_rng(seed)
    names = [f"sim{k + 1}" for k in range(annotators)]
    out: list[Annotation] = []
    for truth in truths:
        context_polys = [p for h in truth.get("hazards", []) for o in h.get("objects", [])
                         if o.get("role") == "context" for p in o.get("polygons", [])]
        for name in names:
            risky, kind = bool(truth.get("risk")), truth.get("type", NONE)
            regions = [list(map(list, p)) for p in truth.get("regions", [])]
            if risky and rng.random() < miss:
                risky, kind, regions = False, NONE, []
            elif not risky and rng.random() < false_alarm:
                risky, kind = True, str(rng.choice(list(types)))
                x, y = (int(v) for v in rng.integers(40, 440, size=2))
                regions = [[[x, y], [x + 60, y], [x + 60, y + 50], [x, y + 50]]]
            elif risky:
                if rng.random() < confuse:
                    kind = str(rng.choice([t for t in types if t != kind]))
                if context_polys and rng.random() < context:
                    regions = regions + [list(map(list, p)) for p in context_polys]
            shift = rng.integers(-jitter_px, jitter_px + 1, size=2)
            moved = tuple(tuple((float(x + shift[0]), float(y + shift[1])) for x, y in poly) for poly in regions)
            out.append(Annotation(str(truth["scene_id"]), name, risky, kind, moved, simulated=True))
    return out
