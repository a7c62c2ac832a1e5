"""Risk heatmaps: paint each object's risk into its mask, smooth, normalise (DESIGN §1).

Painting is one table lookup over the instance map (``lut[instance_map]``), never a loop over
pixels or masked objects; an object without a mask is painted as its bounding box. Maps are
smoothed with OpenCV's own Gaussian (``cv2.getGaussianKernel``, σ = 3 px, kernel size from σ, applied
by ``cv2.filter2D`` along the rows, then the columns: the filter ``cv2.GaussianBlur`` applies, on every
platform OpenCV runs on) and
normalised per map, either by
their maximum (``"max"``: the paper's relative maps) or only clipped to [0, 1] (``"none"``:
absolute maps, so one threshold means the same in every scene).
"""
from __future__ import annotations

from functools import lru_cache
from typing import Sequence

import cv2
import numpy as np

from .scratch import thread_buffer

SIGMA = 3.0
NORMALISATIONS = ("max", "none")

Box = tuple[int, tuple[int, int, int, int]]


class Canvas:
    """One scene's painting surface: the instance map prepared once, then any number of maps.

    With fewer than 256 objects the lookup is OpenCV's ``LUT`` over an 8-bit copy of the instance
    map (measured 3× faster than ``numpy.take``), else ``numpy.take``. ``boxes`` lists
    ``(k, (x0, y0, x1, y1))`` for objects painted as their box (x1/y1 exclusive, clipped to the
    image); where a box overlaps anything the higher value wins.
    """

    def __init__(self, instance_map: np.ndarray | None, objects: int, *, shape: tuple[int, int] | None = None,
                 boxes: Sequence[Box] = ()):
        if instance_map is None and shape is None:
            raise ValueError("a canvas needs the image shape when there is no instance map")
        self.instance_map = instance_map
        self.shape = tuple(instance_map.shape) if instance_map is not None else tuple(shape)
        self.objects = objects
        self.boxes = list(boxes)
        self._small = instance_map.astype(np.uint8, copy=False) if instance_map is not None and objects < 256 else None
        self._lut = np.zeros(256 if self._small is not None else objects + 1, dtype=np.float32)
        self._buffer: np.ndarray | None = None   # the painted image, reused by every map of this canvas

    def paint(self, values, out: np.ndarray | None = None) -> np.ndarray:
        """``values[k]`` (one per object) on the pixels of object ``k``; background and NaN give 0.

        ``out``: an H×W float32 array to paint into where that saves an allocation (the 8-bit
        lookup, the blank canvas); the painted image is returned either way."""
        lut = self._lut
        own = lut[1:self.objects + 1]
        own[:] = values
        own[np.isnan(own)] = 0.0
        if self._small is not None:
            image = cv2.LUT(self._small, lut, dst=out)
        elif self.instance_map is not None:
            image = np.take(lut, self.instance_map)   # into a new array: measured faster than out=
        elif out is not None:
            out.fill(0.0)
            image = out
        else:
            image = np.zeros(self.shape, dtype=np.float32)
        height, width = image.shape
        for k, (x0, y0, x1, y1) in self.boxes:
            x0, x1 = max(int(x0), 0), min(int(x1), width)
            y0, y1 = max(int(y0), 0), min(int(y1), height)
            if x1 > x0 and y1 > y0:
                np.maximum(image[y0:y1, x0:x1], lut[k + 1], out=image[y0:y1, x0:x1])
        return image

    def heatmap(self, values, how: str = "none", sigma: float = SIGMA) -> np.ndarray:
        """One smoothed, normalised H×W float32 map of per-object ``values``."""
        return self.heatmap_peak(values, how, sigma)[0]

    def heatmap_peak(self, values, how: str = "none", sigma: float = SIGMA) -> tuple[np.ndarray, float]:
        """:meth:`heatmap` and its maximum (one pass over the map finds both)."""
        if self._buffer is None:
            self._buffer = np.empty(self.shape, dtype=np.float32)
        heat = smooth(self.paint(values, out=self._buffer), sigma)
        own = self._lut[1:self.objects + 1]
        if heat.size and own.min(initial=0.0) >= 0.0 and own.max(initial=0.0) < np.inf:
            # positive weights keep a blur of finite values >= 0 at >= 0, exactly: only the max is needed
            return normalise_peak(heat, how, (0.0, float(heat.max())))
        return normalise_peak(heat, how)


def paint(instance_map: np.ndarray | None, values, *, shape: tuple[int, int] | None = None,
          boxes: Sequence[Box] = ()) -> np.ndarray:
    """Paint ``values`` (one per object) into an H×W float32 image (see :class:`Canvas`)."""
    return Canvas(instance_map, len(values), shape=shape, boxes=boxes).paint(values)


@lru_cache(maxsize=16)
def _gaussian_kernel(sigma: float, depth: int) -> np.ndarray:
    """The 1-D kernel ``cv2.GaussianBlur(…, (0, 0), sigma)`` builds for an image of ``depth``
    (size ``round(8σ + 1) | 1``, coefficients in float32 or float64), as a column (size × 1)."""
    size = int(round(sigma * 4 * 2 + 1)) | 1
    kernel = cv2.getGaussianKernel(size, sigma, max(depth, cv2.CV_32F))
    kernel.flags.writeable = False
    return kernel


def _between(shape: tuple[int, ...], dtype: np.dtype) -> np.ndarray:
    """This thread's image between the two passes, kept from map to map."""
    size = int(np.prod(shape))
    return thread_buffer("blur between passes", size, dtype)[:size].reshape(shape)


def smooth(image: np.ndarray, sigma: float = SIGMA, dst: np.ndarray | None = None) -> np.ndarray:
    """OpenCV Gaussian blur, σ in pixels, into a new array (or ``dst``).

    The separable filter ``cv2.GaussianBlur(image, (0, 0), σ)`` applies, with the kernel computed
    once per σ: OpenCV's ``cv2.filter2D`` along the rows (a 1 × size kernel) into a scratch image
    of the same depth, then along the columns (size × 1), borders reflected
    (``BORDER_REFLECT_101``); within a stated tolerance of a float64 reference in the tests, on any
    platform. Two 1-D ``filter2D`` passes were measured faster than one ``cv2.sepFilter2D`` or
    ``cv2.GaussianBlur`` (0.88 against 1.06 ms a map on the real NYU frames' paint:
    ``python -m bench.blur_passes``), and one channel at a time (blurring three types as one
    3-channel image, with either filter, was measured slower).
    Along an axis one pixel long the kernel is left out, as ``GaussianBlur`` does.
    """
    depth = cv2.CV_64F if image.dtype == np.float64 else cv2.CV_32F
    column = _gaussian_kernel(float(sigma), depth)
    height, width = image.shape[:2]
    if width > 1 and height > 1:
        across = cv2.filter2D(image, depth, column.T, dst=_between(image.shape, column.dtype),
                              borderType=cv2.BORDER_REFLECT_101)
        return cv2.filter2D(across, depth, column, dst=dst, borderType=cv2.BORDER_REFLECT_101)
    if width > 1 or height > 1:
        return cv2.filter2D(image, depth, column.T if width > 1 else column, dst=dst, borderType=cv2.BORDER_REFLECT_101)
    if dst is None:
        return image.astype(column.dtype, copy=True)
    dst[...] = image
    return dst


def normalise(heat: np.ndarray, how: str) -> np.ndarray:
    """In place: ``"max"`` divides by the map's maximum (when positive); both clip to [0, 1]."""
    return normalise_peak(heat, how)[0]


def normalise_peak(heat: np.ndarray, how: str, extremes: tuple[float, float] | None = None) -> tuple[np.ndarray, float]:
    """:func:`normalise`, also returning the normalised map's maximum (0 for an empty map).
    ``extremes``: the map's (min, max) where the caller knows them already.

    The clip pass runs only when a value lies
    outside [0, 1] (a blur of values in [0, 1] rarely leaves it). The division by the maximum is
    exact at the peak (``x / x == 1``), so tied peaks compare equal.
    """
    if how not in NORMALISATIONS:
        raise ValueError(f"unknown heatmap normalisation {how!r}; choose one of {', '.join(NORMALISATIONS)}")
    if not heat.size:
        return heat, 0.0
    low, top = _extremes(heat) if extremes is None else extremes
    if how == "max" and top > 0:
        np.divide(heat, heat.dtype.type(top), out=heat)
        low, top = low / top, 1.0
    if low < 0.0 or top > 1.0:
        np.clip(heat, 0.0, 1.0, out=heat)
        low, top = max(low, 0.0), min(max(top, 0.0), 1.0)
    return heat, float(max(top, 0.0))


def _extremes(heat: np.ndarray) -> tuple[float, float]:
    low, top = float(heat.min()), float(heat.max())   # SIMD reductions: faster than cv2.minMaxLoc
    if np.isnan(low) or np.isnan(top):
        return float(np.nanmin(heat)), float(np.nanmax(heat))
    return low, top


def heatmap(instance_map: np.ndarray | None, values, how: str = "none", *,
            shape: tuple[int, int] | None = None, boxes: Sequence[Box] = (), sigma: float = SIGMA) -> np.ndarray:
    """One smoothed, normalised H×W float32 map of per-object ``values``."""
    return Canvas(instance_map, len(values), shape=shape, boxes=boxes).heatmap(values, how, sigma)


def jet(heat: np.ndarray) -> np.ndarray:
    """The pictures' colour map: risk in [0, 1] → RGB uint8, OpenCV's jet (red = high, blue = low).
    Reports and navigation previews use this one."""
    scaled = np.clip(np.nan_to_num(heat), 0.0, 1.0)
    return cv2.cvtColor(cv2.applyColorMap((scaled * 255.0 + 0.5).astype(np.uint8), cv2.COLORMAP_JET), cv2.COLOR_BGR2RGB)


def overlay(rgb: np.ndarray | None, heat: np.ndarray, alpha: float = 0.5) -> np.ndarray:
    """A colour picture of ``heat`` (red = high, blue = low) blended over ``rgb`` (H×W×3 uint8, RGB)."""
    coloured = jet(heat)
    if rgb is None:
        return coloured
    if rgb.shape[:2] != heat.shape[:2]:
        raise ValueError(f"overlay: image {rgb.shape[:2]} and heatmap {heat.shape[:2]} differ in size")
    return cv2.addWeighted(np.ascontiguousarray(rgb, dtype=np.uint8), 1.0 - alpha, coloured, alpha, 0.0)
