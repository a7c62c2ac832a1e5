"""The floor plane of one RGB-D frame, in the camera frame (x right, y down, z forward, metres).

Three sources, in this order (docs/navigation.md):

1. ``floor-label``: a robust fit to the pixels whose object is a floor class (``floor``, or a class
   the vocabulary maps to the NEISS product "floors or flooring materials");
2. ``ransac``: RANSAC over all depth points, among planes whose normal is within
   :data:`MAX_TILT_DEG` of the camera's up axis, the one with the most points on it and the fewest
   below it (so a table top, with the floor beneath it, loses to the floor);
3. ``camera-height``: the plane a camera ``height`` metres above the floor, pitched ``pitch``
   degrees down, would see.

A plane is ``h(p) = normal · p + offset`` with ``normal`` pointing up (towards the camera), so
``h`` is a point's height above the floor and ``offset`` the camera's height.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from priors.vocabulary import load_vocabulary
from warehouse.errors import UserError

FLOOR_PRODUCT_CODES = ("1807",)     # NEISS: floors or flooring materials
CAMERA_UP = np.array([0.0, -1.0, 0.0])
MAX_TILT_DEG = 40.0                 # a floor candidate's normal is at most this far from the camera's up
INLIER_M = 0.03                     # a point within 3 cm of a plane lies on it
TIGHT_M = 0.005                     # the refinement's tightest band
BELOW_M = 0.10                      # a point more than 10 cm under a candidate floor counts against it
MIN_LABEL_POINTS = 200              # fewer labelled floor points with depth: fall back to RANSAC
MIN_RANSAC_SHARE = 0.02             # a RANSAC floor carries at least 2 % of the frame's depth points
HYPOTHESES = 256                    # RANSAC over a whole frame
LABEL_HYPOTHESES = 32               # RANSAC over labelled floor pixels (mostly floor already)
REFINE_ROUNDS = 3
FIT_POINTS = 3_000                  # points a fit looks at (an even subsample of the frame's)
SCORE_POINTS = 1_000                # points each RANSAC hypothesis is scored on


@dataclass(frozen=True)
class FloorPlane:
    """``h(p) = normal · p + offset`` (metres above the floor); ``residual_m``: median distance of
    the fitted points to the plane (None for ``camera-height``)."""

    normal: tuple[float, float, float]
    offset: float
    source: str
    residual_m: float | None = None
    points: int = 0

    @property
    def camera_height_m(self) -> float:
        return float(self.offset)

    @property
    def pitch_deg(self) -> float:
        """How far the camera looks down (its forward axis below the horizontal), in degrees."""
        return float(np.degrees(np.arcsin(np.clip(-self.normal[2], -1.0, 1.0))))

    @property
    def roll_deg(self) -> float:
        """Sideways tilt of the camera (its x axis out of the horizontal), in degrees."""
        return float(np.degrees(np.arcsin(np.clip(self.normal[0], -1.0, 1.0))))

    def as_dict(self) -> dict:
        return {"normal": [float(v) for v in self.normal], "offset": float(self.offset), "source": self.source,
                "residual_m": None if self.residual_m is None else float(self.residual_m), "points": int(self.points),
                "camera_height_m": self.camera_height_m, "pitch_deg": self.pitch_deg, "roll_deg": self.roll_deg}


@lru_cache(maxsize=8)
def floor_labels(vocabulary=None) -> frozenset[str]:
    """``floor`` and every class the vocabulary (a path, a ``Vocabulary``, None = the default)
    maps to the NEISS product "floors or flooring materials"."""
    vocab = vocabulary if hasattr(vocabulary, "rows") else load_vocabulary(vocabulary)
    marked = {obj for obj, match, value in vocab.rows if match == "product_code" and value.strip() in FLOOR_PRODUCT_CODES}
    return frozenset({"floor", *marked})


def plane_from_camera(height_m: float, pitch_deg: float) -> FloorPlane:
    """The floor seen by a level camera ``height_m`` above it, pitched ``pitch_deg`` down."""
    if not np.isfinite(height_m) or height_m <= 0:
        raise UserError(f"--camera-height {height_m} must be a positive number of metres.")
    if not -90.0 < pitch_deg < 90.0:
        raise UserError(f"--camera-pitch {pitch_deg} must lie strictly between -90 and 90 degrees.")
    t = np.radians(pitch_deg)
    return FloorPlane((0.0, float(-np.cos(t)), float(-np.sin(t))), float(height_m), "camera-height")


def _subsample(points: np.ndarray, count: int) -> np.ndarray:
    """An even subsample of a 3×N cloud (every k-th point)."""
    step = max(1, points.shape[1] // count)
    return points[:, ::step]


def _heights(normals: np.ndarray, offsets, cloud: np.ndarray) -> np.ndarray:
    """Signed heights of a 3×N cloud over K planes (K×N), or over one plane (N,).

    Written out per axis: numpy's matmul with an inner size of 3 is ~40× slower here."""
    normals = np.asarray(normals)
    if normals.ndim == 1:
        return normals[0] * cloud[0] + normals[1] * cloud[1] + normals[2] * cloud[2] + offsets
    return (normals[:, 0:1] * cloud[0] + normals[:, 1:2] * cloud[1] + normals[:, 2:3] * cloud[2]
            + np.asarray(offsets)[:, None])


def _oriented(normals: np.ndarray, anchors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (K×3) pointing to the camera's side, and offsets (``n · anchor + d = 0``)."""
    normals, anchors = np.atleast_2d(normals), np.atleast_2d(anchors)
    length = np.linalg.norm(normals, axis=-1, keepdims=True)
    normals = normals / np.where(length > 0, length, 1.0)
    offsets = -np.einsum("ik,ik->i", normals, anchors)
    flip = offsets < 0          # the camera (origin) must lie above: h(0) = d > 0
    normals[flip] *= -1.0
    offsets[flip] *= -1.0
    return normals, offsets


def _ransac(cloud: np.ndarray, *, upright: bool, rng: np.random.Generator,
            triples: np.ndarray | None = None) -> tuple[np.ndarray, float] | None:
    """Best plane of ``HYPOTHESES`` three-point samples (``triples``: K×3 points×3 axes, else
    drawn from the cloud), all scored at once on a subsample."""
    n = cloud.shape[1]
    if n < 3:
        return None
    if triples is None:
        triples = cloud.T[rng.integers(0, n, (HYPOTHESES if upright else LABEL_HYPOTHESES, 3))]
    if len(triples) == 0:
        return None
    normals, offsets = _oriented(np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0]), triples[:, 0])
    keep = np.linalg.norm(normals, axis=1) > 0.5
    if upright:
        keep &= normals @ CAMERA_UP >= np.cos(np.radians(MAX_TILT_DEG))
    if not keep.any():
        return None
    normals, offsets = normals[keep], offsets[keep]
    sample = _subsample(cloud, SCORE_POINTS)
    heights = _heights(normals, offsets, sample)
    on = (np.abs(heights) <= INLIER_M).sum(axis=1)
    score = on - (heights < -BELOW_M).sum(axis=1) if upright else on
    best = int(np.argmax(score))
    if upright and on[best] < MIN_RANSAC_SHARE * sample.shape[1]:
        return None
    return normals[best], float(offsets[best])


def _refine(cloud: np.ndarray, normal: np.ndarray, offset: float) -> tuple[np.ndarray, float, np.ndarray]:
    """Least-squares plane (smallest eigenvector of the covariance) through the points near the
    candidate: within :data:`INLIER_M` for one round, then within three times their median
    distance (at least :data:`TIGHT_M`), so that the base of a cabinet next to the floor stops
    tilting it."""
    band = INLIER_M
    for round_ in range(REFINE_ROUNDS):
        distance = np.abs(_heights(normal, offset, cloud))
        near = cloud[:, distance <= band]
        if near.shape[1] < 3:
            break
        centre = near.mean(axis=1)
        _, vectors = np.linalg.eigh(np.cov(near))
        n, d = _oriented(vectors[:, 0], centre)
        normal, offset = n[0], float(d[0])
        if round_ == 0:
            inliers = np.abs(_heights(normal, offset, near))
            band = float(np.clip(3.0 * np.median(inliers), TIGHT_M, INLIER_M))
    return normal, offset, np.abs(_heights(normal, offset, cloud))


def fit_plane(cloud: np.ndarray, *, upright: bool, source: str, seed: int = 0,
              triples: np.ndarray | None = None) -> FloorPlane | None:
    """A robust plane through a 3×N cloud: RANSAC, then least squares on its inliers.

    ``upright``: consider only planes facing the camera's up axis, penalise points below (RANSAC
    over a whole frame); ``triples``: the hypotheses' sample points (K×3×3), e.g. image-local
    ones, so that a small floor is sampled as often as it is seen. The residual is the median distance to the plane of all the points
    (labelled floor) or of the inliers (RANSAC), on an even subsample of :data:`FIT_POINTS`."""
    cloud = _subsample(np.asarray(cloud, dtype=np.float64), FIT_POINTS)
    found = _ransac(cloud, upright=upright, rng=np.random.default_rng(seed), triples=triples)
    if found is None:
        return None
    normal, offset, distance = _refine(cloud, *found)
    if upright and np.degrees(np.arccos(np.clip(normal @ CAMERA_UP, -1, 1))) > MAX_TILT_DEG:
        return None
    used = distance if not upright else distance[distance <= INLIER_M]
    return FloorPlane(tuple(float(v) for v in normal), float(offset), source,
                      float(np.median(used)) if used.size else None, int(used.size))
