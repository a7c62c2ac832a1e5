"""Times a frame's three heatmap blurs (docs/estimator.md, Speed): ``python -m bench.blur_timing``.

On the real NYU frames #1 and #1407 (their instance maps from ``load_frame_folder``) when
``../shared/data`` is beside the project, and on the score bench's synthetic frames: the
project's painted blur (``estimator.heatmaps.painted_blur``, the plan of the ids included)
against painting with ``cv2.LUT`` and ``cv2.GaussianBlur``, which give the same bits (checked
here). CPU ms per frame on one core, medians; and how the column filter went (the shares of
pixels that took the 25-tap sums, copies from one row up, level spans) with the share of rows
whose ids repeat the row above.

``project`` drops each repetition's maps, as a camera loop does (the allocator hands their
memory out again). ``kept``: the project's blurs again, all repetitions' maps kept alive (as a
batch that holds every result), so every map lands on memory the process has not touched yet;
``faults``: the minor page faults per frame that costs.
"""
from __future__ import annotations

import dataclasses
import time
from pathlib import Path

from bench import single_core

single_core.pin_environment()

import numpy as np  # noqa: E402

from bench.sizes import SIZES  # noqa: E402

FRAMES = Path(__file__).resolve().parent.parent.parent / "shared" / "data" / "nyu" / "frames"
MAPS = 3


def median_cpu_ms(func, repeat: int = 30, keep: bool = False) -> tuple[float, float]:
    """Median CPU ms of ``func`` and its minor page faults per call; ``keep``: hold every result."""
    import resource

    func()
    cpu, kept = [], []
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(repeat):
        start = time.thread_time()
        result = func()
        cpu.append(time.thread_time() - start)
        if keep:
            kept.append(result)
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults
    return 1000.0 * float(np.median(cpu)), faults / repeat


def frames() -> list[tuple[str, np.ndarray, int]]:
    """``(name, instance map, objects)``: the real NYU frames that are here, then 3 bench frames."""
    from bench.suites import score
    from estimator.frames import load_frame_folder

    out = []
    for name in ("0001", "1407"):
        if (FRAMES / name).is_dir():
            scene = load_frame_folder(FRAMES / name)
            out.append((f"NYU #{int(name)}", scene.instance_map, len(scene.objects)))
    workload = score.prepare(dataclasses.replace(SIZES["quick"], frames=3))
    try:
        out += [(f"bench frame {i}", f.instance_map, len(f.objects)) for i, f in enumerate(workload.frames)]
    finally:
        workload.close()
    return out


def main() -> None:
    import cv2

    from estimator import painted_blur as compiled
    from estimator.heatmaps import BlurPlan, painted_blur

    single_core.pin_libraries()
    print(f"CPU ms per frame for {MAPS} maps, one core, medians; column filter: shares of pixels")
    print(f"{'frame':<16} {'size':>8} {'objects':>7} {'project':>8} {'OpenCV':>7} {'kept':>6} {'faults':>6}"
          "   sums  copied  level  rows repeated")
    for name, instance_map, objects in frames():
        ids = instance_map.astype(np.uint8)
        rng = np.random.default_rng(0)
        luts = np.zeros((MAPS, 256), np.float32)
        luts[:, 1:objects + 1] = rng.random((MAPS, objects))

        def project():
            plan = BlurPlan(ids)
            return [painted_blur(ids, lut, plan=plan) for lut in luts]

        def opencv():
            return [cv2.GaussianBlur(cv2.LUT(ids, lut), (0, 0), 3.0, borderType=cv2.BORDER_REFLECT_101) for lut in luts]

        for mine, theirs in zip(project(), opencv()):
            if not np.array_equal(mine.view(np.uint32), theirs.view(np.uint32)):
                raise SystemExit(f"{name}: the painted blur differs from OpenCV's")
        _, _, row_runs, _, segments, _ = compiled.blur_plan(ids)
        length = segments[:, 1] - segments[:, 0]
        share = [float(length[segments[:, 2] == k].sum() / length.sum()) for k in (compiled.SUM, compiled.COPY, compiled.LEVEL)]
        kept, faults = median_cpu_ms(project, keep=True)
        print(f"{name:<16} {ids.shape[1]:>4}x{ids.shape[0]:<3} {objects:>7} {median_cpu_ms(project)[0]:>8.2f} "
              f"{median_cpu_ms(opencv)[0]:>7.2f} {kept:>6.2f} {faults:>6.0f}   {share[0]:.2f}  {share[1]:.2f}    "
              f"{share[2]:.2f}   {float(np.mean(np.diff(row_runs) == 0)):.2f}")


if __name__ == "__main__":
    main()
