"""Times the scene loaders (docs/scenes.md, "Speed"): ``python -m bench.scene_timing [FRAME_DIR]``.

Uses the real NYU frame #1 when ``../shared/data`` is beside the project, else demo scene 0001.
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from demo_data import scenes as synthetic
from estimator.frames import components_per_class, load_frame_folder
from estimator.geometry import object_centroids
from estimator.nyu_mat import NyuLabeledFile, objects_from_maps
from estimator.sources import scene_from_arrays

REAL_FRAME = Path(__file__).resolve().parent.parent.parent / "shared" / "data" / "nyu" / "frames" / "0001"


def median_ms(func, repeat: int = 50) -> tuple[float, float]:
    """Median wall time and median CPU time of this thread (robust to other jobs on the box), ms."""
    func()
    wall, cpu = [], []
    for _ in range(repeat):
        start, start_cpu = time.perf_counter(), time.thread_time()
        func()
        wall.append(time.perf_counter() - start)
        cpu.append(time.thread_time() - start_cpu)
    return 1000.0 * float(np.median(wall)), 1000.0 * float(np.median(cpu))


def main(argv: list[str]) -> None:
    import cv2

    cv2.setNumThreads(1)   # one core, as on the robot budget of the issue
    rows: list[tuple[str, tuple[float, float]]] = []
    frame_dir = Path(argv[0]) if argv else REAL_FRAME
    if frame_dir.is_dir():
        scene = load_frame_folder(frame_dir)
        from estimator.frames import LABEL_FILES, read_label_png
        label_path = next(frame_dir / n for n, _ in LABEL_FILES if (frame_dir / n).is_file())
        labels = read_label_png(label_path)
        what = f"{frame_dir.name} ({scene.width}x{scene.height}, {len(scene.objects)} objects)"
        rows.append((f"components per class, {what}", median_ms(lambda: components_per_class(labels))))
        rows.append(("centroids of all objects", median_ms(
            lambda: object_centroids(scene.instance_map, scene.depth_m, scene.intrinsics, len(scene.objects)))))
        rows.append(("scene_from_arrays (components + stats + centroids)", median_ms(
            lambda: scene_from_arrays(labels, names=scene.meta["label_set"], depth_m=scene.depth_m,
                                      intrinsics=scene.intrinsics))))
        rows.append(("load_frame_folder incl. 3 PNG decodes", median_ms(lambda: load_frame_folder(frame_dir), 20)))
    frame = synthetic.demo_frames()[0]
    demo = synthetic.demo_scenes()[0]
    rows.append((f"objects from label+instance maps, demo 0001 ({len(demo.objects)} objects)",
                 median_ms(lambda: objects_from_maps(frame.labels, frame.instances))))
    names = synthetic.demo_names_by_id()
    rows.append(("scene_from_arrays with NYU instances (pairs + stats + centroids), demo 0001", median_ms(
        lambda: scene_from_arrays(frame.labels, instances=frame.instances, names=names, depth_m=frame.depth_m))))
    with tempfile.TemporaryDirectory() as tmp:
        path = synthetic.write_demo_mat(Path(tmp) / "demo.mat")
        with NyuLabeledFile(path) as f:
            rows.append(("NYU .mat frame: read (gzip) + objects + geometry", median_ms(lambda: f.frame(1), 20)))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"median of repeated calls; load average {load:.2f} on {os.cpu_count()} cores")
    print(f"{'wall ms':>8} {'cpu ms':>8}  step")
    for name, (wall, cpu) in rows:
        print(f"{wall:8.2f} {cpu:8.2f}  {name}")


if __name__ == "__main__":
    main(sys.argv[1:])
