"""``python -m bench.tools.floor_fit FRAME_DIR [...]``: the floor fit and coverage of real frames,
and the CPU time of one costmap, as one JSON object (docs/navigation.md quotes it).

Per frame: the plane (source, median residual, camera height and pitch), how many labelled floor
pixels with depth there are, the share of them whose grid cell is known (the grid covers the
visible floor when it is 1), the floor area seen, the median CPU time of ``scene_costmap`` over
three zero maps (one thread); as checks of the plane, the labelled floor pixels' height
percentiles above it, the normal of a plain least-squares plane through them and its angle to
the robust one, and the angle of each wall, ceiling, counter and table plane to the floor."""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np


def measure(folder, repetitions: int = 30) -> dict:
    import cv2

    from estimator.sources import load_scenes
    from navigation.floor import floor_labels
    from navigation.grid import _cloud, scene_costmap

    cv2.setNumThreads(1)
    scene = next(iter(load_scenes(folder)))
    maps = {t: np.zeros(scene.depth_m.shape, np.float32) for t in ("cut", "fire", "fall")}
    cm = scene_costmap(scene, maps)
    classes = floor_labels()
    floor = np.zeros(len(scene.objects) + 1, bool)
    floor[1:] = [o.label in classes for o in scene.objects]
    pixels = np.flatnonzero(floor[scene.instance_map] & (scene.depth_m > 0))
    on_map = cm.to_map(_cloud(scene, pixels).T)
    row, col = cm.cell_of(on_map[:, 0], on_map[:, 1])
    inside = (row >= 0) & (row < cm.shape[0]) & (col >= 0) & (col < cm.shape[1])
    known = np.zeros(pixels.size, bool)
    known[inside] = cm.seen[row[inside], col[inside]]
    floor_cells = np.unique(row[known] * cm.shape[1] + col[known]).size
    heights = on_map[:, 2]
    samples = []
    for _ in range(repetitions):
        start = time.process_time()
        scene_costmap(scene, maps)
        samples.append(time.process_time() - start)
    return {"frame": str(folder), "plane": cm.plane.as_dict(), "grid": [cm.shape[0], cm.shape[1]],
            "resolution": cm.resolution, "cells_seen": int(cm.seen.sum()),
            "floor_pixels_with_depth": int(pixels.size), "floor_pixels_in_known_cells": float(known.mean()),
            "floor_cells": int(floor_cells), "floor_area_m2": float(floor_cells * cm.resolution ** 2),
            "costmap_cpu_ms_median": 1000 * float(np.median(samples)), "repetitions": repetitions,
            "floor_height_percentiles_m": {str(q): float(np.percentile(heights, q)) for q in (5, 50, 95, 99)},
            "plain_least_squares_normal": (plain := _plain_normal(scene, pixels)),
            "plain_vs_robust_deg": float(np.degrees(np.arccos(min(1.0, abs(float(np.dot(plain, cm.plane.normal))))))),
            "other_planes": _other_planes(scene, cm.plane)}


def _plain_normal(scene, pixels) -> list[float]:
    """The normal of one least-squares plane through every labelled floor pixel (no robustness), up."""
    from navigation.grid import _cloud

    cloud = _cloud(scene, pixels)
    normal = np.linalg.eigh(np.cov(cloud))[1][:, 0]
    return [float(v) for v in normal * -np.sign(normal[1])]


def _other_planes(scene, floor) -> list[dict]:
    """Walls, ceilings, counters and tables of the frame: the angle of each one's robust plane to the
    floor's (90° for a wall, 0° for a counter top or ceiling, when the floor is right)."""
    from navigation.floor import fit_plane
    from navigation.grid import _cloud

    out = []
    valid = scene.depth_m > 0
    for k, obj in enumerate(scene.objects):
        if obj.label not in ("wall", "ceiling", "counter", "table"):
            continue
        pixels = np.flatnonzero((scene.instance_map == k + 1) & valid)
        if pixels.size < 500:
            continue
        plane = fit_plane(_cloud(scene, pixels[::max(1, pixels.size // 3000)]), upright=False, source=obj.label)
        if plane is not None:
            cos = abs(float(np.dot(plane.normal, floor.normal)))
            out.append({"label": obj.label, "pixels": int(pixels.size), "angle_to_floor_deg": float(np.degrees(np.arccos(min(cos, 1.0))))})
    return out


def main(argv: list[str]) -> int:
    if not argv:
        print("usage: python -m bench.tools.floor_fit FRAME_DIR [...] (e.g. ../shared/data/nyu/frames/0001)", file=sys.stderr)
        return 2
    folders = [Path(a) for a in argv]
    missing = [f for f in folders if not f.is_dir()]
    if missing:
        print(f"floor_fit: {missing[0]} is not a frame folder.", file=sys.stderr)
        return 1
    print(json.dumps({"frames": [measure(f) for f in folders]}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
