"""The household's "what changed" lists leave surfaces out (they are never painted and never decide),
unless the run painted them like objects."""
from __future__ import annotations

import pandas as pd

from reports.household_section import changes, surfaces_of

RUN = {"household": [{"name": "Grandpa", "age": 81, "population": "home-65-plus"}],
       "params": {"surfaces": "context", "surface_classes": ["floor", "wall"]}}


def _frames():
    rows = [(1, "wall", 0.39, 0.63), (2, "floor", 0.80, 0.95), (3, "rug", 0.50, 0.60), (4, "stove", 0.40, 0.40)]
    def frame(household: bool):
        return pd.DataFrame([{"scene_id": "s", "object_id": oid, "label": label, "accident_type": "fall",
                              "prior": mine if household else base, "risk_initial": mine if household else base,
                              "risk_final": mine if household else base, "excluded": False,
                              "resident": "Grandpa" if household else None,
                              "population": "home-65-plus" if household else "all"}
                             for oid, label, base, mine in rows])
    return frame(True), frame(False)


def test_surfaces_are_left_out_of_what_changed():
    mine, base = _frames()
    empty = pd.DataFrame(columns=["scene_id", "accident_type", "from_object", "to_object", "weight", "contribution"])
    listed = changes(mine, base, empty, RUN, {1: "wall #1", 2: "floor #2", 3: "rug #3", 4: "stove #4"})
    assert [r["label"] for r in listed] == ["rug #3"]
    assert listed[0]["for_whom"].startswith("fall 0.60 for Grandpa (81)")


def test_painted_surfaces_stay_and_old_runs_use_the_shipped_roles():
    mine, base = _frames()
    empty = pd.DataFrame(columns=["scene_id", "accident_type", "from_object", "to_object", "weight", "contribution"])
    painted = {**RUN, "params": {"surfaces": "paint"}}
    assert [r["label"] for r in changes(mine, base, empty, painted, {})] == ["wall", "floor", "rug"]
    older = surfaces_of({"params": {}})
    assert {"wall", "floor", "ceiling"} <= older and "rug" not in older and "counter" not in older
