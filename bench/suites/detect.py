"""Detection on a robot's 640×480 frames: the shipped model through ONNX Runtime against OpenCV's DNN.

Both sides run the same converted ONNX file (``perception.models`` default, 416×416 input) on the
same frames, each on one thread: the reference is what a competent OpenCV user writes
(``cv2.dnn.readNetFromONNX``, ``setInput``, ``forward`` on tensors letterboxed beforehand, with
``cv2.setNumThreads(1)``), the project is ``perception.runtime.Detector.detect`` (letterbox, ONNX
Runtime on its default one thread, decode, NMS), so the reference does less. ``timing.ratio`` =
OpenCV time / project time.

Beside it, the keys a robot needs:
- ``detect_ms_per_frame``: the project's detection per frame, wall and CPU time (one thread, the
  default), and with ONNX Runtime on two threads;
- ``detect_score_fps``: detect + fuse + score (damped, final maps) per second on both cores, as
  ``perception.scenes.detect_scenes`` runs it (the next frame detected while this one is fused and
  scored); the target is 10 frames per second, the rate a robot's risk layer needs.
Frames: the real NYU frames (``../shared/data/nyu/frames``, their labels fused as in ``score
--detector``), repeated; where they are absent, the demo's rendered scenes, and ``facts.frames_from``
says so.
"""
from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np

from bench import project_prior
from bench.suites import PROJECT, REFERENCE, Workload, scratch_dir, timed

TARGET_FPS = 10.0
NYU_FRAMES = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "nyu" / "frames"


def _frames(n: int) -> tuple[list, str]:
    from perception.scenes import load_frames

    if NYU_FRAMES.is_dir():
        scenes, origin = list(load_frames(NYU_FRAMES)), f"real NYU frames ({NYU_FRAMES})"
    else:
        from demo_data.scenes import demo_scenes

        scenes, origin = demo_scenes(), "the demo's rendered scenes (../shared/data is absent)"
    return [scenes[k % len(scenes)] for k in range(max(n, 1))], origin


def prepare(size) -> Workload:
    import cv2

    from estimator.scoring import Scorer
    from perception.classes import load_class_map
    from perception.detect import make_detector
    from perception.scenes import detect_scenes

    scratch = scratch_dir("detect")
    prior, source = project_prior.build(scratch)
    detector = make_detector("default", scratch / "models")
    frames, origin = _frames(size.frames)
    net = cv2.dnn.readNetFromONNX(str(detector.model.path))
    tensors = [detector._letterbox(f.rgb)[0] for f in frames]
    table = load_class_map()
    scorer = Scorer(prior, modes=("damped",), maps="final")

    def opencv():
        before = cv2.getNumThreads()
        cv2.setNumThreads(1)
        try:
            for t in tensors:
                net.setInput(t)
                net.forward()
        finally:
            cv2.setNumThreads(before)

    def project():
        for f in frames:
            detector.detect(f.rgb)

    def detect_score():
        for scene in detect_scenes(frames, detector, table):
            scorer.score(scene)

    two = None

    def two_threads():   # ONNX Runtime on two threads, for comparison
        nonlocal two
        from perception.runtime import Detector

        two = two or Detector(detector.model, threads=2)
        for f in frames:
            two.detect(f.rgb)

    facts = {"frames": len(frames), "frames_from": origin, "frame_size": f"{frames[0].width}x{frames[0].height}",
             "model": detector.lineage(), "prior_from": source.origin, "cores": os.cpu_count(),
             "reference_side": "cv2.dnn forward on one thread, on the same tensors letterboxed beforehand (no decoding, no NMS)"}
    return Workload(sides={REFERENCE: opencv, PROJECT: project, "detect_score": detect_score, "two_threads": two_threads},
                    facts=facts, scratch=scratch)


def _cpu_and_wall(call, frames: int, repetitions: int) -> dict:
    walls, cpus = [], []
    for _ in range(max(repetitions, 1)):
        w, c = time.perf_counter(), time.process_time()
        call()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return {"wall_ms": 1000 * float(np.median(walls)) / frames, "cpu_ms": 1000 * float(np.median(cpus)) / frames}


def memory_sides(size) -> tuple[str, ...]:
    return (REFERENCE, PROJECT)


def run(size) -> dict:
    import cv2

    workload = prepare(size)
    try:
        for side in workload.sides.values():
            side()                                      # warm both runtimes (and the one-core session)
        timing = timed(workload, size.score_repetitions)
        frames = workload.facts["frames"]
        detect = _cpu_and_wall(workload.sides[PROJECT], frames, size.score_repetitions)
        both = _cpu_and_wall(workload.sides["detect_score"], frames, size.score_repetitions)
        double = _cpu_and_wall(workload.sides["two_threads"], frames, size.score_repetitions)
    finally:
        workload.close()
    fps = 1000.0 / both["wall_ms"]
    return {"facts": workload.facts, "timing": timing,
            "detect_ms_per_frame": {"one_thread": detect, "two_threads": double},
            "detect_score_ms_per_frame": both, "detect_score_fps": fps, "target_fps": TARGET_FPS,
            "threads": {"detect_score": "2: detection beside fusion + scoring"}}
