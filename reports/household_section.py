"""What a report says about a household run (``homerisk score --household``): who lives there and
which population speaks for them, and per scene the household's maps beside population ``all``'s
(the run's ``baseline/``) with the residents that drive each risk the household changes."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

from estimator.household import describe, title
from estimator.runs import heatmap_name
from priors.roles import load_roles
from reports import charts
from reports.prior_section import Picture

CHANGE = 0.005      # a risk that moves less than this is shown as unchanged
TOP_CHANGES = 10    # changed risks listed per scene


def is_household_run(run: dict) -> bool:
    return bool(run.get("household")) and bool(run.get("baseline"))


def _maps(path: Path) -> dict[str, np.ndarray] | None:
    if not path.is_file():
        return None
    with np.load(path) as data:
        return {k: data[k].astype(np.float32, copy=False) for k in data.files}


def _read(path: Path) -> pd.DataFrame:
    frame = pd.read_parquet(path)
    frame["scene_id"] = frame["scene_id"].astype(str)
    return frame


class HouseholdRun:
    """A household run's tables (primary mode) and its ``all`` baseline, read once."""

    def __init__(self, run_dir: Path, run: dict):
        self.dir, self.run = Path(run_dir), run
        self.base_dir = self.dir / run["baseline"]["folder"]
        self.objects, self.edges, self.scenes = (_read(self.dir / f"{n}.parquet") for n in ("objects", "edges", "scenes"))
        self.base_objects, self.base_scenes = (_read(self.base_dir / f"{n}.parquet") for n in ("objects", "scenes"))

    @classmethod
    def open(cls, run_dir) -> "HouseholdRun | None":
        """The household run in ``run_dir``, or None when it is not one."""
        if run_dir is None or not (Path(run_dir) / "run.json").is_file():
            return None
        run = json.loads((Path(run_dir) / "run.json").read_text(encoding="utf-8"))
        return cls(Path(run_dir), run) if is_household_run(run) else None

    @property
    def residents(self) -> list[dict]:
        """The run's resident → population mapping, for the run's header."""
        return [{"title": title(r), "population": r["population"], "fallback": bool(r.get("fallback")),
                 "sex": r.get("sex"), "run": self.run.get("run")} for r in self.run["household"]]

    def scene(self, sid: str, types, rgb, boxes, names: dict) -> tuple[dict, Picture | None]:
        """The household part of one scene: its picture (``all`` above the household, per type), the
        scene's activation per type for both, and the changed risks."""
        mine = _maps(self.dir / "heatmaps" / heatmap_name(sid))
        theirs = _maps(self.base_dir / "heatmaps" / heatmap_name(sid))
        picture = None
        if mine or theirs:
            picture = Picture(f"household_{sid}", charts.comparison_grid(
                sid, rgb, {"all": theirs, "household": mine}, types, boxes),
                f"Scene {sid}: population all (top) and the household (below), after propagation", kind="jpeg")
        pick = lambda frame: frame[frame["scene_id"] == sid]   # noqa: E731
        peaks_all = pick(self.base_scenes).set_index("accident_type")["max_risk"]
        peaks = pick(self.scenes).set_index("accident_type")["max_risk"]
        objects = pick(self.objects)
        edges = pick(self.edges) if len(self.edges) else self.edges
        return {"picture": picture.name if picture else None,
                "peaks": [{"type": t, "all": float(peaks_all.get(t, np.nan)), "household": float(peaks.get(t, np.nan))}
                          for t in types],
                "changes": changes(objects, pick(self.base_objects), edges, self.run, names)}, picture


def surfaces_of(run: dict) -> frozenset[str]:
    """The classes a run treats as surfaces that neither are painted nor decide (``surfaces =
    context``, the default): the run's ``surface_classes``, else the shipped roles table's; none
    when the run painted them like objects (``--surfaces paint``)."""
    params = run.get("params") or {}
    if params.get("surfaces") == "paint":
        return frozenset()
    if params.get("surface_classes") is not None:
        return frozenset(params["surface_classes"])

    return load_roles().surfaces


def changes(objects: pd.DataFrame, baseline: pd.DataFrame, edges: pd.DataFrame, run: dict, names: dict,
            top: int | None = TOP_CHANGES) -> list[dict]:
    """One scene's risks that the household moves by at least ``CHANGE`` (primary mode, after
    propagation), largest rise first, each with whom it is for and the residents driving it: the
    resident whose population sets the object's own prior (when that prior rose) and those who set
    the priors of the neighbours whose edges raised it, by contribution. Surfaces (walls, floor, …:
    :func:`surfaces_of`) are left out: they are never painted and never decide, so their moves change
    nothing a robot sees."""
    by_name = {r["name"]: r for r in run["household"]}
    keys = ["object_id", "accident_type"]
    cols = keys + ["label", "prior", "risk_initial", "risk_final", "resident", "population", "excluded"]
    both = objects[cols].merge(baseline[keys + ["risk_initial", "risk_final"]], on=keys, suffixes=("", "_all"))
    both = both[both["risk_final"].notna() & both["risk_final_all"].notna() & ~both["label"].isin(surfaces_of(run))]
    both = both.assign(change=both["risk_final"] - both["risk_final_all"])
    both = both[both["change"].abs() >= CHANGE].sort_values("change", ascending=False, kind="stable")
    who = dict(zip(zip(objects["object_id"], objects["accident_type"]), objects["resident"]))
    out = []
    for r in (both if top is None else both.head(top)).itertuples(index=False):
        drivers = []
        if r.resident and (r.risk_initial - r.risk_initial_all) >= CHANGE:
            drivers.append(r.resident)
        if len(edges):
            raised = edges[(edges["to_object"] == r.object_id) & (edges["accident_type"] == r.accident_type)]
            for source in raised.sort_values("contribution", ascending=False)["from_object"]:
                drivers.append(who.get((source, r.accident_type)))
        drivers = [d for d in dict.fromkeys(drivers) if d in by_name]
        resident = by_name.get(r.resident)
        out.append({"type": r.accident_type, "label": names.get(r.object_id, r.label), "all": r.risk_final_all,
                    "household": r.risk_final, "change": r.change, "all_initial": r.risk_initial_all,
                    "household_initial": r.risk_initial,
                    "for_whom": describe(r.accident_type, r.prior, {**resident, "population": r.population})
                    if resident else "",
                    "driven_by": ", ".join(title(by_name[d]) for d in drivers) if r.change > 0 else ""})
    return out




def main(argv: list[str] | None = None) -> int:
    """``python -m reports.household_section RUN_DIR``: every risk a household run changes against
    population ``all`` (primary mode, after propagation; before it in brackets), scene by scene."""
    parser = argparse.ArgumentParser(prog="python -m reports.household_section", description=main.__doc__)
    parser.add_argument("run_dir")
    args = parser.parse_args(argv)
    run = HouseholdRun.open(args.run_dir)
    if run is None:
        print(f"{args.run_dir} is not a household run (homerisk score --household).")
        return 1
    print("household: " + "; ".join(f"{r['title']} -> {r['population']}" for r in run.residents))
    for sid in dict.fromkeys(run.scenes["scene_id"]):
        pick = lambda frame: frame[frame["scene_id"] == sid]   # noqa: E731
        objects = pick(run.objects)
        names = {oid: f"{label} #{oid}" for oid, label in zip(objects["object_id"], objects["label"])}
        rows = changes(objects, pick(run.base_objects), pick(run.edges), run.run, names, top=None)
        kept = objects.drop_duplicates("object_id")
        peaks = {frame_name: pick(frame).set_index("accident_type")["max_risk"]
                 for frame_name, frame in (("all", run.base_scenes), ("household", run.scenes))}
        shown = ", ".join(f"{t} {peaks['all'][t]:.3f} -> {peaks['household'][t]:.3f}" for t in peaks["all"].index)
        print(f"scene {sid}: {len(kept)} objects, {len(rows)} (object, type) risks changed by >= {CHANGE}; "
              f"activation all -> household: {shown}")
        for r in rows:
            print(f"  {r['type']:<5} {r['label']:<24} all {r['all']:.3f} ({r['all_initial']:.3f})  household "
                  f"{r['household']:.3f} ({r['household_initial']:.3f})  {r['change']:+.3f}  {r['for_whom']}"
                  + (f"  driven by {r['driven_by']}" if r['driven_by'] else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
