"""Small score runs written in the documented layout (DESIGN §7, docs/architecture.md), for the
evaluation, report and demo tests: each object is a rectangle whose map value is its risk."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

TYPES = ("cut", "fire", "fall")


def paint(shape, objects, key):
    """One H×W map per type: each object's rectangle painted with ``obj[key][type]``."""
    h, w = shape
    maps = {t: np.zeros((h, w), np.float32) for t in TYPES}
    for obj in objects:
        x0, y0, x1, y1 = obj["box"]
        for t in TYPES:
            region = maps[t][y0:y1, x0:x1]
            np.maximum(region, obj[key][t], out=region)
    return maps


def write_fake_run(root: Path, scenes: dict, modes=("paper", "damped"), run_id="run-1",
                   prior_version="v1", threshold=0.5, mode_scale=None) -> Path:
    """``scenes``: ``{scene_id: {"shape": (H, W), "objects": [{"label", "box", "initial": {type: r},
    "final": {type: r}, "excluded": bool}]}}``. Other modes scale the final risks by
    ``mode_scale[mode]`` (default 0.5) so that modes differ."""
    run_dir = Path(root) / run_id
    for m_index, mode in enumerate(modes):
        scale = 1.0 if m_index == 0 else (mode_scale or {}).get(mode, 0.5)
        folder = run_dir if m_index == 0 else run_dir / "modes" / mode
        (folder / "heatmaps").mkdir(parents=True, exist_ok=True)
        (folder / "heatmaps_initial").mkdir(parents=True, exist_ok=True)
        objects, scene_rows, edges = [], [], []
        for sid, spec in scenes.items():
            objs = [dict(o, final={t: o["final"][t] * scale for t in TYPES}) for o in spec["objects"]]
            for i, o in enumerate(objs):
                cx = (o["box"][0] + o["box"][2]) / 2
                for t in TYPES:
                    objects.append({"scene_id": sid, "object_id": i + 1, "label": o["label"], "accident_type": t,
                                    "prior": o["initial"][t], "risk_initial": o["initial"][t],
                                    "risk_final": o["final"][t], "excluded": bool(o.get("excluded", False)),
                                    "x": cx / 100.0, "y": 0.0, "z": 2.0})
            for t in TYPES:
                kept = [o["final"][t] for o in objs if not o.get("excluded")]
                top = max(kept) if kept else 0.0
                scene_rows.append({"scene_id": sid, "accident_type": t, "max_risk": top, "risky": top >= threshold})
                if len(objs) >= 2:
                    edges.append({"scene_id": sid, "accident_type": t, "from_object": 1, "to_object": 2,
                                  "weight": 0.4, "contribution": 0.1 * (TYPES.index(t) + 1)})
            np.savez_compressed(folder / "heatmaps" / f"{sid}.npz", **paint(spec["shape"], objs, "final"))
            np.savez_compressed(folder / "heatmaps_initial" / f"{sid}.npz", **paint(spec["shape"], objs, "initial"))
        pd.DataFrame(objects).to_parquet(folder / "objects.parquet", index=False)
        pd.DataFrame(scene_rows).to_parquet(folder / "scenes.parquet", index=False)
        pd.DataFrame(edges, columns=["scene_id", "accident_type", "from_object", "to_object", "weight",
                                     "contribution"]).to_parquet(folder / "edges.parquet", index=False)
    (run_dir / "run.json").write_text(json.dumps({
        "run": run_id, "prior_version": prior_version, "params": {"types": list(TYPES), "threshold": threshold},
        "source": {"path": "fake"}, "modes": list(modes), "scenes": len(scenes),
        "created_at": "2026-01-01T00:00:00Z"}))
    return run_dir


def box_polygon(box):
    x0, y0, x1, y1 = box
    return [[x0, y0], [x1 - 1, y0], [x1 - 1, y1 - 1], [x0, y1 - 1]]


def write_jsonl(path: Path, rows) -> Path:
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def standard_case(tmp_path: Path):
    """Three scenes: a fire scene (stove + towel), a cut scene (knife), a safe scene; three annotators."""
    stove, towel, knife = (10, 10, 30, 30), (32, 10, 44, 30), (50, 40, 70, 50)
    scenes = {
        "s1": {"shape": (60, 80), "objects": [
            {"label": "stove", "box": stove, "initial": {"cut": 0.1, "fire": 0.8, "fall": 0.1},
             "final": {"cut": 0.1, "fire": 0.9, "fall": 0.1}},
            {"label": "towel", "box": towel, "initial": {"cut": 0.0, "fire": 0.3, "fall": 0.1},
             "final": {"cut": 0.0, "fire": 0.7, "fall": 0.1}}]},
        "s2": {"shape": (60, 80), "objects": [
            {"label": "knife", "box": knife, "initial": {"cut": 0.9, "fire": 0.0, "fall": 0.0},
             "final": {"cut": 0.95, "fire": 0.0, "fall": 0.05}}]},
        "s3": {"shape": (60, 80), "objects": [
            {"label": "pillow", "box": (5, 5, 15, 15), "initial": {"cut": 0.1, "fire": 0.1, "fall": 0.2},
             "final": {"cut": 0.1, "fire": 0.1, "fall": 0.2}},
            {"label": "thing", "box": (20, 20, 30, 30), "excluded": True, "initial": {"cut": 0.9, "fire": 0.9, "fall": 0.9},
             "final": {"cut": 0.9, "fire": 0.9, "fall": 0.9}}]},
    }
    run_dir = write_fake_run(tmp_path / "scores", scenes)
    rows = [
        {"scene_id": "s1", "annotator": "a", "risk": True, "type": "fire", "regions": [box_polygon(stove), box_polygon(towel)]},
        {"scene_id": "s1", "annotator": "b", "risk": True, "type": "fire", "regions": [box_polygon(stove)]},
        {"scene_id": "s1", "annotator": "c", "risk": True, "type": "cut", "regions": [box_polygon(stove)]},
        {"scene_id": "s2", "annotator": "a", "risk": True, "type": "cut", "regions": [box_polygon(knife)]},
        {"scene_id": "s2", "annotator": "b", "risk": True, "type": "cut", "regions": [box_polygon(knife)]},
        {"scene_id": "s2", "annotator": "c", "risk": False, "type": "none", "regions": []},
        {"scene_id": "s3", "annotator": "a", "risk": False, "type": "none"},
        {"scene_id": "s3", "annotator": "b", "risk": False, "type": "none", "regions": []},
        {"scene_id": "s3", "annotator": "c", "risk": True, "type": "fall", "regions": [[[5, 5], [14, 5], [14, 14]]]},
    ]
    return run_dir, write_jsonl(tmp_path / "annotations.jsonl", rows)


def publish_fake_prior(priors_dir: Path, reports, *, k=1.0, min_share=0.2, file="synthetic_neiss.csv", tag="a",
                       params: dict | None = None) -> str:
    """Publish a prior version through the real store from ``reports`` = [(objects, types), ...];
    ``params``: more manifest parameters."""
    import hashlib
    from itertools import combinations

    import pyarrow as pa

    from priors.store import OBJECT_SCHEMA, PAIR_SCHEMA, publish

    n = len(TYPES)
    objects = sorted({o for objs, _ in reports for o in objs})
    rows = []
    for o in objects:
        total = sum(o in objs for objs, _ in reports)
        share = total / len(reports)
        for t in TYPES:
            count = sum(o in objs and t in kinds for objs, kinds in reports)
            excluded = share < min_share
            rows.append({"population": "all", "object": o, "accident_type": t, "count": count, "total": total, "share": share,
                         "risk_raw": count / total, "risk": (count + k) / (total + k * n), "excluded": excluded,
                         "exclusion_reason": f"share {share:.3f} < min_share {min_share}" if excluded else None})
    pairs = []
    for a, b in combinations(objects, 2):
        total = sum(a in objs and b in objs for objs, _ in reports)
        if total:
            for t in TYPES:
                count = sum(a in objs and b in objs and t in kinds for objs, kinds in reports)
                pairs.append({"population": "all", "object_a": a, "object_b": b, "accident_type": t, "count": count, "total": total,
                              "phi": (count + k) / (total + k * n)})
    version = "v" + hashlib.sha256(repr((reports, k, min_share, tag)).encode()).hexdigest()[:16]
    vocabulary = b"object,match,value\nknife,product_code,464\n"
    manifest = {"version": version, "params": {"k": k, "min_share": min_share, "types": list(TYPES), **(params or {})},
                "inputs": [{"file": file, "sha256": hashlib.sha256(tag.encode()).hexdigest(), "profile": "neiss-decoded",
                            "rows_loaded": len(reports)}],
                "vocabulary": {"sha256": hashlib.sha256(vocabulary).hexdigest()}, "code_version": "test",
                "reports": len(reports), "smoothing": {"mode": "laplace", "missing_phi": {t: 1 / n for t in TYPES}}}
    publish(priors_dir, manifest, {"object_risk": pa.Table.from_pylist(rows, schema=OBJECT_SCHEMA),   # other columns null
                                   "pair_risk": pa.Table.from_pylist(pairs, schema=PAIR_SCHEMA)}, vocabulary)
    return version


FAKE_REPORTS = ([(["knife", "counter"], {"cut"})] * 6 + [(["stove", "towel"], {"fire"})] * 4 + [(["stove"], {"fire"})] * 3
                + [(["stairs"], {"fall"})] * 5 + [(["rug", "floor"], {"fall"})] * 3 + [(["stove", "knife"], {"cut", "fire"})]
                + [(["pillow"], set())])
