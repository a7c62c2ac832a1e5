"""The NYU Depth V2 labeled file (``nyu_depth_v2_labeled.mat``, MATLAB 7.3 = HDF5), both ways.

Reader: opens the file with h5py, checks that it is in the exact layout of
``shared/data/nyu/LAYOUT.md`` (else one clear sentence), and reads one frame at a time (never the
whole 2.8 GB). Objects = unique (label, instance) pairs in MATLAB ``unique(..., 'rows')`` order;
label-0 pixels are background. Names come from the ``names`` cell through ``#refs#``.

Writer: :func:`write_labeled_mat` produces a small file in the same layout (512-byte MATLAB
header in the HDF5 user block, MATLAB's reversed dimension order, ``#refs#`` uint16 char arrays,
``MATLAB_class`` attributes) for tests and the demo.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Sequence

import h5py
import numpy as np

from warehouse.errors import UserError

from .geometry import NYU_RGB, attach_geometry
from .scene import Scene, SceneObject

HEADER_TEXT = b"MATLAB 7.3 MAT-file, Platform: GLNXA64, Created on: Thu Jan  1 00:00:00 2026 HDF5 schema 1.00 ."
USERBLOCK = 512
# variable → (MATLAB_class, h5py dtype, ndim) for the variables the reader relies on
REQUIRED = {
    "images": (b"uint8", np.uint8, 4),
    "depths": (b"single", np.float32, 3),
    "labels": (b"uint16", np.uint16, 3),
    "instances": (b"uint8", np.uint8, 3),
    "names": (b"cell", h5py.ref_dtype, 2),
}
OPTIONAL = {
    "rawDepths": (b"single", np.float32, 3),
    "accelData": (b"single", np.float32, 2),
    "scenes": (b"cell", h5py.ref_dtype, 2),
    "sceneTypes": (b"cell", h5py.ref_dtype, 2),
    "rawDepthFilenames": (b"cell", h5py.ref_dtype, 2),
    "rawRgbFilenames": (b"cell", h5py.ref_dtype, 2),
}
CELLS_PER_FRAME = ("scenes", "sceneTypes", "rawDepthFilenames", "rawRgbFilenames")
LAYOUT_KEYS = ("#refs#", "#subsystem#", "accelData", "depths", "images", "instances", "labels", "names",
               "namesToIds", "rawDepthFilenames", "rawDepths", "rawRgbFilenames", "sceneTypes", "scenes")


# ---------------------------------------------------------------------------------------------
# objects from a frame's label + instance maps (shared with the synthetic scenes)

def objects_from_maps(labels: np.ndarray, instances: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(instance_map H×W int32, label ids (n,), instance numbers (n,)) of the unique (label, instance)
    pairs with label > 0, in (label, instance) order. One bincount over the frame."""
    key = labels.astype(np.int32) * 256 + instances.astype(np.int32)
    counts = np.bincount(key.ravel(), minlength=256)
    present = np.nonzero(counts[256:])[0] + 256
    lut = np.zeros(counts.size, dtype=np.int32)
    lut[present] = np.arange(1, present.size + 1, dtype=np.int32)
    return lut[key], present // 256, present % 256


# ---------------------------------------------------------------------------------------------
# reader

def _refuse(path: Path, problem: str) -> UserError:
    return UserError(f"{path} is not an NYU labeled file in the layout of LAYOUT.md: {problem}.")


def _decode_char(ds: h5py.Dataset) -> str:
    data = np.asarray(ds[()])
    if ds.attrs.get("MATLAB_empty") or data.dtype != np.uint16:
        return ""  # MATLAB writes empty strings as uint64 [0 0] with MATLAB_empty
    return "".join(map(chr, data.ravel(order="F")))


class NyuLabeledFile:
    """An open labeled ``.mat``: ``len(f)`` frames, ``f.frame(k)`` reads 1-based frame ``k``."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_file():
            raise UserError(f"NYU labeled file {self.path} does not exist.")
        with open(self.path, "rb") as fh:
            head = fh.read(128)
        if head.startswith(b"MATLAB 5.0 MAT-file"):
            raise _refuse(self.path, "it is a MATLAB v5 file, not MATLAB 7.3 (HDF5)")
        if not head.startswith(b"MATLAB 7.3 MAT-file") or head[126:128] not in (b"IM", b"MI"):
            raise _refuse(self.path, "it lacks the 512-byte MATLAB 7.3 header")
        try:
            self.h5 = h5py.File(self.path, "r")
        except OSError as err:
            raise UserError(f"{self.path} is corrupt: HDF5 cannot open it ({err}).") from None
        try:
            self._check()
        except Exception:
            self.h5.close()
            raise
        self._names: dict[int, str] = {}
        self._cells: dict[str, np.ndarray] = {}

    def _check(self) -> None:
        f, path = self.h5, self.path
        if f.userblock_size != USERBLOCK:
            raise _refuse(path, f"its HDF5 user block is {f.userblock_size} bytes, not {USERBLOCK}")
        missing = [k for k in ("#refs#", *REQUIRED) if k not in f]
        if missing:
            raise _refuse(path, f"it lacks {', '.join(missing)}")
        for key, (cls, dtype, ndim) in {**REQUIRED, **{k: v for k, v in OPTIONAL.items() if k in f}}.items():
            ds = f[key]
            if not isinstance(ds, h5py.Dataset):
                raise _refuse(path, f"{key} is not a dataset")
            if ds.attrs.get("MATLAB_class") != cls:
                raise _refuse(path, f"{key} has MATLAB_class {ds.attrs.get('MATLAB_class')!r}, expected {cls!r}")
            if ds.dtype != np.dtype(dtype) or ds.ndim != ndim:
                raise _refuse(path, f"{key} is {ds.dtype} with {ds.ndim} dimensions, expected {np.dtype(dtype)} with {ndim}")
        n, c3, w, h = f["images"].shape
        if c3 != 3:
            raise _refuse(path, f"images has shape {f['images'].shape}, expected (N, 3, W, H)")
        for key in ("depths", "labels", "instances", "rawDepths"):
            if key in f and f[key].shape != (n, w, h):
                raise UserError(f"{path}: {key} has shape {f[key].shape} but images imply {(n, w, h)}; the sizes do not match.")
        if 1 not in f["names"].shape:
            raise _refuse(path, f"names has shape {f['names'].shape}, expected (1, C)")
        for key in CELLS_PER_FRAME:
            if key in f and f[key].size != n:
                raise UserError(f"{path}: {key} has {f[key].size} entries for {n} frames; the sizes do not match.")
        if "accelData" in f and f["accelData"].shape != (4, n):
            raise UserError(f"{path}: accelData has shape {f['accelData'].shape}, expected {(4, n)}.")
        self.n_frames, self.width, self.height = n, w, h
        self._name_refs = f["names"][()].ravel()

    def __len__(self) -> int:
        return self.n_frames

    def __enter__(self) -> "NyuLabeledFile":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.h5.close()

    @property
    def n_classes(self) -> int:
        return int(self._name_refs.size)

    def name(self, label: int) -> str:
        """Class name of label id ``label`` (1-based), decoded from ``#refs#`` once."""
        if label not in self._names:
            try:
                self._names[label] = _decode_char(self.h5[self._name_refs[label - 1]])
            except (OSError, ValueError, KeyError) as err:
                raise UserError(f"{self.path} is corrupt: names entry {label} cannot be read ({err}).") from None
        return self._names[label]

    def names(self) -> list[str]:
        """All class names (label id k = position k-1); ``namesToIds`` is ``{n: k+1}``."""
        return [self.name(k) for k in range(1, self.n_classes + 1)]

    def _cell(self, key: str, index: int) -> str | None:
        if key not in self.h5:
            return None
        if key not in self._cells:
            self._cells[key] = self.h5[key][()].ravel()
        try:
            return _decode_char(self.h5[self._cells[key][index]])
        except (OSError, ValueError, KeyError) as err:
            raise UserError(f"{self.path} is corrupt: {key} entry {index + 1} cannot be read ({err}).") from None

    def frame(self, number: int, depth: str = "filled") -> Scene:
        """Frame ``number`` (1-based, as NYU numbers them) as a Scene."""
        if depth not in ("filled", "raw"):
            raise UserError(f"depth must be 'filled' or 'raw', not {depth!r}.")
        if not 1 <= number <= self.n_frames:
            raise UserError(f"Frame {number} is outside 1..{self.n_frames} of {self.path}.")
        i, f = number - 1, self.h5
        key = "depths" if depth == "filled" or "rawDepths" not in f else "rawDepths"
        try:
            rgb = np.ascontiguousarray(f["images"][i].transpose(2, 1, 0))
            depth_m = np.ascontiguousarray(f[key][i].T)
            labels = f["labels"][i].T
            instances = f["instances"][i].T
            accel = f["accelData"][:, i].tolist() if "accelData" in f else None
        except (OSError, ValueError) as err:
            raise UserError(f"{self.path} is corrupt: frame {number} cannot be read ({err}).") from None
        top = int(labels.max()) if labels.size else 0
        if top > self.n_classes:
            raise UserError(f"{self.path}: frame {number} has label {top} but names holds only {self.n_classes}.")
        instance_map, label_ids, inst_ids = objects_from_maps(labels, instances)
        objects = [SceneObject(id=k + 1, label=self.name(int(lab))) for k, lab in enumerate(label_ids)]
        scene = Scene(
            scene_id=f"{number:04d}", width=self.width, height=self.height, objects=objects,
            instance_map=instance_map, rgb=rgb, depth_m=depth_m, intrinsics=NYU_RGB,
            meta={"source": "nyu_mat", "path": str(self.path), "frame": number, "depth": depth,
                  "scene": self._cell("scenes", i), "scene_type": self._cell("sceneTypes", i),
                  "accel": accel, "class_ids": label_ids.tolist(), "instances": inst_ids.tolist()},
        )
        return attach_geometry(scene)

    def iter_frames(self, frames: Sequence[int] | None = None, depth: str = "filled") -> Iterator[Scene]:
        for number in (frames if frames else range(1, self.n_frames + 1)):
            yield self.frame(int(number), depth=depth)


def iter_labeled_mat(path: str | Path, frames: Sequence[int] | None = None, depth: str = "filled") -> Iterator[Scene]:
    """Scenes of a labeled ``.mat``, lazily, frame by frame (``frames``: 1-based numbers).

    The file is opened and checked at once (a wrong file fails here, not at the first frame)."""
    f = NyuLabeledFile(path)
    if frames:
        bad = [n for n in frames if not 1 <= n <= len(f)]
        if bad:
            f.close()
            raise UserError(f"Frame {bad[0]} is outside 1..{len(f)} of {f.path}.")

    def scenes() -> Iterator[Scene]:
        with f:
            yield from f.iter_frames(frames, depth=depth)

    return scenes()


# ---------------------------------------------------------------------------------------------
# writer

@dataclass
class LabeledFrame:
    """One frame to write: H×W×3 uint8 RGB, H×W metres, H×W uint16 labels (ids into ``names``),
    H×W uint8 instance numbers; raw depth defaults to the depth."""

    rgb: np.ndarray
    depth_m: np.ndarray
    labels: np.ndarray
    instances: np.ndarray
    raw_depth_m: np.ndarray | None = None
    scene: str = "scene_0001"
    scene_type: str = "unknown"
    accel: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    raw_depth_filename: str = ""
    raw_rgb_filename: str = ""


class _Refs:
    """Writes MATLAB char arrays into ``#refs#`` under MATLAB-style names (a, b, …, z, ba, …)."""

    def __init__(self, h5: h5py.File):
        self.group = h5.create_group("#refs#")
        self.count = 0

    def _next(self) -> str:
        n, out = self.count, ""
        while True:
            out = chr(ord("a") + n % 26) + out
            n //= 26
            if n == 0:
                break
        self.count += 1
        return out

    def char(self, text: str):
        codes = np.array([[ord(ch)] for ch in text], dtype=np.uint16).reshape(len(text), 1)
        if codes.size == 0:   # MATLAB's empty char: uint64 [0 0] flagged MATLAB_empty
            ds = self.group.create_dataset(self._next(), data=np.zeros(2, dtype=np.uint64))
            ds.attrs["MATLAB_class"] = np.bytes_(b"char")
            ds.attrs["MATLAB_empty"] = np.uint8(1)
            return ds.ref
        if int(codes.max()) > 0xFFFF:
            raise UserError(f"{text!r} has characters outside MATLAB's 16-bit char range.")
        ds = self.group.create_dataset(self._next(), data=codes)
        ds.attrs["MATLAB_class"] = np.bytes_(b"char")
        ds.attrs["MATLAB_int_decode"] = np.int32(2)
        return ds.ref


def _cell(h5: h5py.File, refs: _Refs, key: str, texts: Sequence[str]) -> None:
    ds = h5.create_dataset(key, (1, len(texts)), dtype=h5py.ref_dtype)
    ds[0, :] = [refs.char(t) for t in texts]
    ds.attrs["MATLAB_class"] = np.bytes_(b"cell")


def _var(h5: h5py.File, key: str, data: np.ndarray, cls: bytes, compress: bool) -> None:
    chunks = (1, *data.shape[1:]) if data.ndim >= 3 else None
    ds = h5.create_dataset(key, data=data, chunks=chunks, compression="gzip" if compress and chunks else None,
                           compression_opts=4 if compress and chunks else None)
    ds.attrs["MATLAB_class"] = np.bytes_(cls)


def write_labeled_mat(path: str | Path, frames: Sequence[LabeledFrame], names: Sequence[str], *,
                      compress: bool = True) -> Path:
    """Write ``frames`` as a MATLAB 7.3 file in the NYU labeled layout; label k = ``names[k-1]``."""
    path = Path(path)
    if not frames:
        raise UserError("write_labeled_mat needs at least one frame.")
    if not names or any(not n for n in names):
        raise UserError("write_labeled_mat needs a non-empty name for every class id.")
    h, w = frames[0].labels.shape
    for k, fr in enumerate(frames, start=1):
        shapes = {"rgb": fr.rgb.shape, "depth_m": fr.depth_m.shape, "labels": fr.labels.shape,
                  "instances": fr.instances.shape}
        if fr.rgb.shape != (h, w, 3) or any(s != (h, w) for n, s in shapes.items() if n != "rgb") \
                or (fr.raw_depth_m is not None and fr.raw_depth_m.shape != (h, w)):
            raise UserError(f"Frame {k} to write has sizes {shapes}, not all {w}x{h}.")
        if int(fr.labels.max()) > len(names):
            raise UserError(f"Frame {k} to write has label {int(fr.labels.max())} but only {len(names)} names.")
    stack = lambda get, dtype: np.stack([np.asarray(get(fr), dtype=dtype).T for fr in frames])
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    with h5py.File(tmp, "w", userblock_size=USERBLOCK, libver="earliest") as h5:
        refs = _Refs(h5)
        _var(h5, "images", np.stack([np.asarray(fr.rgb, dtype=np.uint8).transpose(2, 1, 0) for fr in frames]),
             b"uint8", compress)
        _var(h5, "depths", stack(lambda fr: fr.depth_m, np.float32), b"single", compress)
        _var(h5, "rawDepths", stack(lambda fr: fr.depth_m if fr.raw_depth_m is None else fr.raw_depth_m, np.float32),
             b"single", compress)
        _var(h5, "labels", stack(lambda fr: fr.labels, np.uint16), b"uint16", compress)
        _var(h5, "instances", stack(lambda fr: fr.instances, np.uint8), b"uint8", compress)
        _var(h5, "accelData", np.array([fr.accel for fr in frames], dtype=np.float32).T, b"single", compress)
        _cell(h5, refs, "names", list(names))
        _cell(h5, refs, "scenes", [fr.scene for fr in frames])
        _cell(h5, refs, "sceneTypes", [fr.scene_type for fr in frames])
        _cell(h5, refs, "rawDepthFilenames", [fr.raw_depth_filename for fr in frames])
        _cell(h5, refs, "rawRgbFilenames", [fr.raw_rgb_filename for fr in frames])
        # containers.Map is an opaque MCOS object; readers rebuild it from names (LAYOUT.md).
        ids = h5.create_dataset("namesToIds", data=np.array([[0xDD000000], [2], [1], [1], [1], [1]], dtype=np.uint32))
        ids.attrs["MATLAB_class"] = np.bytes_(b"containers.Map")
        ids.attrs["MATLAB_object_decode"] = np.int32(3)
        sub = h5.create_group("#subsystem#")
        mcos = sub.create_dataset("MCOS", data=np.zeros((1, 1), dtype=np.uint8))
        mcos.attrs["MATLAB_class"] = np.bytes_(b"FileWrapper__")
    with open(tmp, "r+b") as fh:
        fh.write(HEADER_TEXT.ljust(116, b" ") + b" " * 8 + b"\x00\x02" + b"IM")
    tmp.replace(path)
    return path
