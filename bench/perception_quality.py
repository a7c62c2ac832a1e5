"""How well the default detector sees the real NYU frames, and what it changes in the risk maps.

``python -m bench.perception_quality [--json]`` prints, for the two real frames in ../shared/data:

- detections against the NYU labels on the classes both know (a detection is a true positive when
  its box has IoU ≥ 0.5 with a labelled component of its class): precision and recall;
- mask IoU of each true positive's depth mask (perception.masks, the label-free mask a robot gets)
  against that component's label mask, beside the IoU of its plain box;
- with priors built from the real 10,000-report sample: the mean fire map over the stove region
  that people annotate in frame 0001 (x 410–510, y 285–475), and each scene's decisions, scored
  from the labels alone, with the detector fused in (``score --detector``'s path), and from the
  detector alone (a robot's RGB-D frame, no labels).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
STOVE = (410, 285, 510, 475)      # x0, y0, x1, y1 of the stove as two annotators drew it in frame 0001
# detector class (COCO) → the NYU-40 / NYU-13 label names of the same thing
SAME = {"chair": {"chair"}, "couch": {"sofa"}, "sofa": {"sofa"}, "bed": {"bed"}, "diningtable": {"table"},
        "dining table": {"table"}, "tv": {"television", "tv"}, "tvmonitor": {"television", "tv"}, "toilet": {"toilet"},
        "sink": {"sink"}, "refrigerator": {"refridgerator"}, "book": {"books"}, "person": {"person"}}


def _iou(a, b) -> float:
    ix = max(0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def _mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 0.0


def detection_quality(scenes, detector) -> dict:
    """Precision, recall and mask IoU per frame and overall, on the classes both know."""
    from perception.masks import depth_mask, pixel_box

    frames, tp_all, fp_all, fn_all, masks_all, boxes_all = {}, 0, 0, 0, [], []
    for scene in scenes:
        known = {o.label for o in scene.objects}
        dets = [d for d in detector.detect(scene.rgb) if SAME.get(d.detector_class, set()) & known]
        truth = [(k, o) for k, o in enumerate(scene.objects, start=1)
                 if any(o.label in names for names in SAME.values()) and o.bbox is not None]
        matched, rows = set(), []
        for d in dets:
            best, best_iou = None, 0.5
            for k, o in truth:
                if k not in matched and o.label in SAME[d.detector_class]:
                    iou = _iou(d.box, o.bbox)
                    if iou >= best_iou:
                        best, best_iou = (k, o), iou
            row = {"class": d.detector_class, "score": round(d.score, 3), "box_iou": round(best_iou, 3) if best else None}
            if best:
                k, o = best
                matched.add(k)
                x0, y0, x1, y1 = pixel_box(d.box, scene.width, scene.height)
                mask, _ = depth_mask(scene.depth_m, (x0, y0, x1, y1))
                full = np.zeros((scene.height, scene.width), bool)
                full[y0:y1, x0:x1] = mask
                boxed = np.zeros_like(full)
                boxed[y0:y1, x0:x1] = True
                label = scene.instance_map == k
                row.update(label=o.label, mask_iou=round(_mask_iou(full, label), 3),
                           box_mask_iou=round(_mask_iou(boxed, label), 3))
                masks_all.append(row["mask_iou"])
                boxes_all.append(row["box_mask_iou"])
            rows.append(row)
        classes = sorted({n for d in SAME for n in SAME[d]} & known)
        tp = len(matched)
        fn = sum(1 for k, o in truth if o.label in classes) - tp
        fp = len(dets) - tp
        tp_all, fp_all, fn_all = tp_all + tp, fp_all + fp, fn_all + fn
        frames[scene.scene_id] = {"classes": classes, "true_positives": tp, "false_positives": fp,
                                  "false_negatives": fn, "detections": rows}
    return {"frames": frames, "precision": tp_all / max(tp_all + fp_all, 1), "recall": tp_all / max(tp_all + fn_all, 1),
            "mask_iou_mean": float(np.mean(masks_all)) if masks_all else None,
            "box_mask_iou_mean": float(np.mean(boxes_all)) if boxes_all else None}


def risk_change(scenes, detector, prior) -> dict:
    """The stove region's mean fire map in frame 0001 and every scene's decisions, before and after."""
    from estimator.scoring import Scorer
    from perception.classes import load_class_map
    from perception.fusion import fuse

    scorer, table, out = Scorer(prior, modes=("damped",), maps="final"), load_class_map(), {}
    x0, y0, x1, y1 = STOVE
    for scene in scenes:
        row = {}
        found = detector.detect(scene.rgb)
        robot = replace(scene, objects=[], instance_map=np.zeros_like(scene.instance_map))   # RGB-D only
        for stage, s in (("labels", scene), ("labels+detector", fuse(scene, found, table)),
                         ("detector only", fuse(robot, found, table))):
            result = scorer.score(s)
            m = result.primary
            row[stage] = {"risky": [t for t in result.types if m.risky[t]],
                          "max_risk": {t: round(float(m.max_risk[t]), 3) for t in result.types},
                          "objects": len(s.objects)}
            if scene.scene_id == "0001":
                row[stage]["stove_region_fire_mean"] = round(float(m.heatmaps["fire"][y0:y1, x0:x1].mean()), 4)
        out[scene.scene_id] = row
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    frames, sample = SHARED / "nyu" / "frames", SHARED / "neiss" / "neiss_2017_2021_sample_10000.csv"
    if not frames.is_dir() or not sample.is_file():
        print(f"bench.perception_quality: needs the real data in {SHARED}", file=sys.stderr)
        return 2
    from estimator.sources import load_scenes
    from perception.detect import make_detector
    from priors.build import build_priors
    from priors.store import PriorStore
    from warehouse.ingest import ingest_files

    with tempfile.TemporaryDirectory(prefix="homerisk-perception-") as tmp:
        tmp = Path(tmp)
        detector = make_detector("default", tmp / "models")
        scenes = list(load_scenes(frames))
        ingest_files(tmp / "w.duckdb", [sample], "neiss-decoded", codes=SHARED / "neiss" / "neiss_fmt_codes.csv")
        prior = PriorStore(tmp / "priors").load(build_priors(tmp / "w.duckdb", tmp / "priors")["version"])
        result = {"model": detector.lineage(), "detection": detection_quality(scenes, detector),
                  "risk": risk_change(scenes, detector, prior), "prior_version": prior.version}
    if args.json:
        print(json.dumps(result))
    else:
        d = result["detection"]
        print(f"detections vs NYU labels (IoU ≥ 0.5, shared classes): precision {d['precision']:.2f}, "
              f"recall {d['recall']:.2f}; mask IoU {d['mask_iou_mean']:.3f} (depth mask) vs "
              f"{d['box_mask_iou_mean']:.3f} (box)")
        for sid, row in result["risk"].items():
            for stage, r in row.items():
                extra = f", stove-region fire {r['stove_region_fire_mean']}" if "stove_region_fire_mean" in r else ""
                print(f"{sid} {stage}: risky {', '.join(r['risky']) or 'none'}; max {r['max_risk']}{extra}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
