"""Per-thread buffers kept from frame to frame: a fresh large array costs a page fault per 4 KiB
written (about 0.6 ms a frame for the centroids' grouping; docs/estimator.md, Speed)."""
from __future__ import annotations

import threading

import numpy as np

_BUFFERS = threading.local()


def thread_buffer(name: str, size: int, dtype=np.float64) -> np.ndarray:
    """This thread's flat ``dtype`` buffer called ``name``, at least ``size`` long (grown, never
    shrunk). Its contents are whatever the last user left."""
    buffers = getattr(_BUFFERS, "by_name", None)
    if buffers is None:
        buffers = _BUFFERS.by_name = {}
    dtype = np.dtype(dtype)
    buffer = buffers.get(name)
    if buffer is None or buffer.size < size or buffer.dtype != dtype:
        buffer = buffers[name] = np.empty(size, dtype)
    return buffer
