"""One map's Gaussian, OpenCV's ways: ``python -m bench.blur_passes [--repeats N]``.

Blurs each type's paint of the score suite's frames (the real NYU frames when
``../shared/data`` has them, else the synthetic ones) with σ = 3 px, one thread, in three ways:
``cv2.GaussianBlur`` (what the competent reference calls), one ``cv2.sepFilter2D`` (the project's
blur until issue 23's second round) and two 1-D ``cv2.filter2D`` passes (``estimator.heatmaps.smooth``
now). Interleaved; prints the median and best CPU ms per map of each, and each one's largest
difference from the float64 reference blur relative to the map's peak (the tests allow 1e-5).
"""
from __future__ import annotations

import argparse
import time

import cv2
import numpy as np

from bench import single_core

BORDER = cv2.BORDER_REFLECT_101


def _float64_blur(image: np.ndarray) -> np.ndarray:
    from scipy.ndimage import correlate1d

    taps = cv2.getGaussianKernel(25, 3.0, cv2.CV_64F).ravel()
    return correlate1d(correlate1d(image.astype(np.float64), taps, axis=1, mode="mirror"), taps, axis=0, mode="mirror")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=40)
    args = parser.parse_args(argv)
    single_core.pin_libraries()
    from bench.workloads import nyu, scenes
    from estimator.heatmaps import Canvas, smooth

    frames, source = nyu.frames()
    if not frames:
        frames, source = scenes.frames(4), "synthetic frames (" + source + ")"
    rng = np.random.default_rng(0)
    paints = [Canvas(f.instance_map, len(f.objects)).paint(rng.random(len(f.objects))).copy()
              for f in frames for _ in range(3)]
    kernel = cv2.getGaussianKernel(25, 3.0, cv2.CV_32F)
    ways = {"GaussianBlur": lambda p: cv2.GaussianBlur(p, (0, 0), 3.0, borderType=BORDER),
            "sepFilter2D": lambda p: cv2.sepFilter2D(p, cv2.CV_32F, kernel, kernel, borderType=BORDER),
            "filter2D rows, then columns": smooth}
    times = {name: [] for name in ways}
    for _ in range(args.repeats):
        for name, blur in ways.items():
            start = time.thread_time()
            for paint in paints:
                blur(paint)
            times[name].append(1000 * (time.thread_time() - start) / len(paints))
    print(f"{len(paints)} maps of {source}; CPU ms per map, {args.repeats} interleaved rounds:")
    references = [_float64_blur(p) for p in paints]
    for name, blur in ways.items():
        error = max(float(np.abs(blur(p) - r).max() / r.max()) for p, r in zip(paints, references))
        print(f"  {name:28s} median {np.median(times[name]):.3f}  best {min(times[name]):.3f}  "
              f"largest difference from float64 / peak {error:.2g}")


if __name__ == "__main__":
    main()
