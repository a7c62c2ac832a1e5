"""A scene as the estimator sees it: one RGB-D frame and its detected objects (DESIGN §6)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


MAX_OBJECTS = 1000   # objects per scene, from any source: propagation and φ are n² per type (docs/scenes.md)


class NoDepthWarning(UserWarning):
    """A scene in which no object has a valid depth: no centroid, no edge, nothing propagates."""


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of the RGB camera, in pixels (0-based pixel centres; see LAYOUT.md)."""

    fx: float
    fy: float
    cx: float
    cy: float


@dataclass
class SceneObject:
    """One detected object: ``index`` is its position in ``Scene.objects``; in the instance map
    its pixels carry the value ``index + 1``."""

    id: int | str
    label: str
    score: float = 1.0
    bbox: tuple[int, int, int, int] | None = None   # x0, y0, x1, y1 (pixels, x1/y1 exclusive)
    centroid_m: tuple[float, float, float] | None = None  # camera frame, metres, y down
    depth_valid: bool = True                          # False: no valid depth in the mask
    pixels: int = 0                                   # mask area in pixels


@dataclass
class Scene:
    """One frame. Any of ``rgb``, ``depth_m`` and ``instance_map`` may be None (e.g. a
    detector JSON with centroids only), but present arrays share one H×W."""

    scene_id: str
    width: int
    height: int
    objects: list[SceneObject] = field(default_factory=list)
    instance_map: np.ndarray | None = None   # H×W int32, 0 = background, i+1 = objects[i]
    rgb: np.ndarray | None = None            # H×W×3 uint8, RGB order
    depth_m: np.ndarray | None = None        # H×W float32 metres, 0 or NaN = missing
    intrinsics: Intrinsics | None = None
    meta: dict = field(default_factory=dict) # source, frame number, scene type, crop offset…

    @property
    def labels(self) -> list[str]:
        return [o.label for o in self.objects]
