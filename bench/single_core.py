"""Pin the numeric libraries to one thread (the robot's budget is one core)."""
from __future__ import annotations

import os

THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS")


def pin_environment() -> None:
    """Set the thread variables; effective only before numpy/torch are first imported."""
    for name in THREAD_VARIABLES:
        os.environ[name] = "1"


def pin_libraries() -> dict:
    """One thread for torch and OpenCV now; returns what was there before, for :func:`restore`."""
    import cv2
    import torch

    before = {"torch": torch.get_num_threads(), "cv2": cv2.getNumThreads()}
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    return before


def restore(before: dict) -> None:
    import cv2
    import torch

    torch.set_num_threads(before["torch"])
    cv2.setNumThreads(before["cv2"])
