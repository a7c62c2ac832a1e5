"""NYU-size synthetic frames: 640×480, ~25 objects (boxes and ellipses over a floor and walls),
metric depth, NYU RGB intrinsics, an instance map in the estimator's convention."""
from __future__ import annotations

import numpy as np

from estimator.scene import Intrinsics, Scene, SceneObject

NYU_INTRINSICS = Intrinsics(fx=5.1885790117450188e02, fy=5.1946961112127485e02,
                            cx=3.2558244941119034e02, cy=2.5373616633400465e02)
HOUSEHOLD = ("knife", "scissors", "stove", "oven", "microwave", "toaster", "kettle", "towel",
             "curtain", "blanket", "paper", "cable", "ladder", "stairs", "rug", "floor", "bathtub",
             "chair", "stool", "bed", "table", "glass", "bottle", "door", "window", "candle", "lamp")


def frame(rng: np.random.Generator, labels: tuple[str, ...] = HOUSEHOLD, n_objects: int = 25,
          width: int = 640, height: int = 480, scene_id: str = "s") -> Scene:
    """One frame: ``n_objects`` visible objects with random labels, shapes, sizes and depths."""
    ys, xs = np.mgrid[0:height, 0:width]
    # a room: depth falls off towards the top of the image (floor → wall), plus sensor noise
    depth = (1.2 + 3.0 * (1.0 - ys / height) + rng.normal(0.0, 0.01, (height, width))).astype(np.float32)
    depth[rng.random((height, width)) < 0.02] = 0.0            # missing depth, as a Kinect has
    instance = np.zeros((height, width), dtype=np.int32)
    drawn = []
    for _ in range(n_objects * 3):
        if len(drawn) == n_objects:
            break
        w = rng.integers(max(2, width // 32), max(3, width // 4))    # 20–160 px on a 640×480 frame
        h = rng.integers(max(2, height // 24), max(3, (height * 7) // 24))
        x0, y0 = rng.integers(0, width - w), rng.integers(0, height - h)
        if rng.random() < 0.5:
            shape = (slice(y0, y0 + h), slice(x0, x0 + w))
            mask = np.zeros_like(instance, dtype=bool)
            mask[shape] = True
        else:
            cy, cx = y0 + h / 2, x0 + w / 2
            mask = ((ys - cy) / (h / 2)) ** 2 + ((xs - cx) / (w / 2)) ** 2 <= 1.0
        instance[mask] = len(drawn) + 1
        depth[mask] = np.float32(rng.uniform(0.8, 4.5)) + depth[mask] * 0.01
        drawn.append(str(rng.choice(labels)))
    # keep only objects still visible after occlusion, renumbered 1..n in input order
    present = np.unique(instance)
    present = present[present > 0]
    renumber = np.zeros(len(drawn) + 1, dtype=np.int32)
    renumber[present] = np.arange(1, len(present) + 1, dtype=np.int32)
    instance = renumber[instance]
    objects = []
    for new, old in enumerate(present):
        rows, cols = np.nonzero(instance == new + 1)
        objects.append(SceneObject(id=int(new + 1), label=drawn[old - 1], score=1.0,
                                   bbox=(int(cols.min()), int(rows.min()), int(cols.max()) + 1, int(rows.max()) + 1),
                                   pixels=int(rows.size)))
    rgb = rng.integers(0, 256, (height, width, 3), dtype=np.uint8)
    return Scene(scene_id=scene_id, width=width, height=height, objects=objects, instance_map=instance,
                 rgb=rgb, depth_m=depth, intrinsics=NYU_INTRINSICS, meta={"source": "bench synthetic"})


def frames(count: int, seed: int = 7, labels: tuple[str, ...] = HOUSEHOLD, n_objects: int = 25,
           width: int = 640, height: int = 480) -> list[Scene]:
    rng = np.random.default_rng(seed)
    return [frame(rng, labels, n_objects, width, height, scene_id=f"bench-{i:04d}") for i in range(count)]


def graphs(count: int, n_objects: int, n_types: int, seed: int = 11) -> dict[str, np.ndarray]:
    """Scene graphs for propagation alone: ``initial`` [S, n, T] priors in [0, 1], ``phi``
    [S, T, n, n] symmetric pair correlations, ``centroids`` [S, n, 3] metres."""
    rng = np.random.default_rng(seed)
    initial = rng.uniform(0.02, 0.9, (count, n_objects, n_types))
    phi = rng.uniform(0.1, 0.7, (count, n_types, n_objects, n_objects))
    phi = (phi + phi.transpose(0, 1, 3, 2)) / 2
    centroids = rng.uniform((-2.0, -1.5, 0.8), (2.0, 1.5, 5.0), (count, n_objects, 3))
    return {"initial": initial, "phi": phi, "centroids": centroids}
