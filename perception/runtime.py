"""Running an ONNX detector (ONNX Runtime, CPU): letterbox → model → decoder → NMS → boxes in image pixels."""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import onnxruntime as ort

from warehouse.errors import UserError

from .classes import classes_from_metadata
from .decoders import LAYOUTS, decode, guess_layout
from .models import ModelFile

DEFAULT_INPUT = (640, 640)   # for models whose input size is not fixed
NMS_IOU = 0.45
THREADS = 1                  # ONNX Runtime threads: detection runs beside fusion and scoring (perception.scenes)


def open_session(model_path: str | Path, threads: int | None = None):
    """An ``onnxruntime.InferenceSession`` on the CPU; one sentence when the file is no loadable model."""
    options = ort.SessionOptions()
    options.log_severity_level = 3
    options.intra_op_num_threads = threads or THREADS
    options.inter_op_num_threads = 1
    try:
        return ort.InferenceSession(str(model_path), options, providers=["CPUExecutionProvider"])
    except Exception as err:  # onnxruntime raises its own (unexported) error types for any bad file
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise UserError(f"{model_path} cannot be loaded as an ONNX model ({first[:160]}).") from None


def model_classes(model_path: str | Path) -> list[str] | None:
    """The class names an ONNX model's metadata carries, or None."""
    return classes_from_metadata(dict(open_session(model_path).get_modelmeta().custom_metadata_map), model_path)


@dataclass(frozen=True)
class Detection:
    """One detected object: the detector's class name, its score and its box in image pixels."""

    detector_class: str
    score: float
    box: tuple[float, float, float, float]     # x0, y0, x1, y1


class Detector:
    """A loaded model with its classes, threshold and input size; ``detect(rgb)`` on one H×W×3 uint8 frame."""

    def __init__(self, model: ModelFile, *, classes: list[str] | None = None, threshold: float | None = None,
                 input_size: tuple[int, int] | None = None, layout: str | None = None, threads: int | None = None,
                 nms_iou: float = NMS_IOU):
        self.model = model
        self.threads = threads or THREADS
        self.session = open_session(model.path, self.threads)
        inputs = self.session.get_inputs()
        if len(inputs) != 1:
            raise UserError(f"{model.path} takes {len(inputs)} inputs; a detector takes one image.")
        self._input = inputs[0]
        self._nhwc, fixed = _input_layout(self._input, model.path)
        self.input_size = _input_size(fixed, input_size or model.input_size, model.path)
        self._uint8 = "uint8" in self._input.type
        meta = dict(self.session.get_modelmeta().custom_metadata_map)
        self.classes = list(classes) if classes is not None else classes_from_metadata(meta, model.path)
        if self.classes is None:
            raise UserError(f"{model.path} carries no class names in its metadata; pass --classes FILE (one name a line).")
        self.classes_sha256 = hashlib.sha256("\n".join(self.classes).encode("utf-8")).hexdigest()
        self._outputs = [(o.name, tuple(o.shape)) for o in self.session.get_outputs()]
        self.layout = layout or meta.get("layout") or guess_layout(self._outputs, len(self.classes))
        if self.layout not in LAYOUTS:
            raise UserError(f"Detector layout {self.layout!r} is not one of {', '.join(LAYOUTS)}.")
        self._check_class_count()
        self.class_offset = int(meta.get("class_offset", 1 if self.layout == "ssd" else 0))
        self.threshold = float(threshold if threshold is not None else (model.threshold if model.threshold is not None else 0.25))
        if not 0.0 < self.threshold <= 1.0:
            raise UserError(f"--threshold {self.threshold} must be in (0, 1].")
        self.nms_iou = nms_iou
        self._pad = int(meta.get("letterbox_pad", 114))

    def _check_class_count(self) -> None:
        if self.layout == "ssd":
            return
        extra = 5 if self.layout == "yolov5" else 4
        shape = self._outputs[0][1]
        sizes = [s for s in (shape[-1:] if self.layout == "yolov5" else shape[1:3]) if isinstance(s, int)]
        if sizes and len(self.classes) + extra not in sizes:
            scored = sizes[0] if self.layout == "yolov5" else min(sizes)
            raise UserError(f"{self.model.path} scores {scored - extra} classes but {len(self.classes)} class names "
                            "were given; the class file must list one name per class.")

    def lineage(self) -> dict:
        """What ``run.json`` records of the detector (DESIGN §6)."""
        return {"name": self.model.name, "sha256": self.model.sha256, "classes_sha256": self.classes_sha256,
                "threshold": self.threshold, "input_size": list(self.input_size), "layout": self.layout,
                "nms_iou": self.nms_iou, "runtime": "onnxruntime", "threads": self.threads, **({"source": self.model.source} if self.model.source else {})}

    def detect(self, rgb: np.ndarray, where: str = "frame") -> list[Detection]:
        """Detections in one RGB frame, best first, after the threshold and per-class NMS."""
        if rgb is None:
            raise UserError(f"{where} has no RGB image; a detector needs one.")
        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise UserError(f"{where}: the detector takes an H×W×3 8-bit RGB image, not {rgb.dtype} {list(rgb.shape)}.")
        tensor, scale, (dx, dy) = self._letterbox(rgb)
        try:
            raw = self.session.run(None, {self._input.name: tensor})
        except Exception as err:  # shape/type mismatches inside the model
            first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
            raise UserError(f"{self.model.path} cannot take {where}'s image ({first[:160]}).") from None
        cand = decode(self.layout, raw, [n for n, _ in self._outputs], self.input_size,
                      threshold=self.threshold, n_classes=len(self.classes), class_offset=self.class_offset)
        if len(cand.scores) == 0:
            return []
        bad = (cand.classes < 0) | (cand.classes >= len(self.classes))
        if bad.any():
            raise UserError(f"{self.model.path} gave class index {int(cand.classes[bad][0])}, outside the "
                            f"{len(self.classes)} class names.")

        xywh = np.concatenate([cand.boxes[:, :2], cand.boxes[:, 2:] - cand.boxes[:, :2]], axis=1)
        keep = cv2.dnn.NMSBoxesBatched(xywh.tolist(), cand.scores.tolist(), cand.classes.tolist(),
                                       self.threshold, self.nms_iou)
        keep = sorted(np.asarray(keep, dtype=np.int64).reshape(-1).tolist(), key=lambda i: -cand.scores[i])
        h, w = rgb.shape[:2]
        out = []
        for i in keep:
            x0, y0, x1, y1 = cand.boxes[i]
            box = (float(np.clip((x0 - dx) / scale, 0, w)), float(np.clip((y0 - dy) / scale, 0, h)),
                   float(np.clip((x1 - dx) / scale, 0, w)), float(np.clip((y1 - dy) / scale, 0, h)))
            if box[2] - box[0] >= 1 and box[3] - box[1] >= 1:
                out.append(Detection(self.classes[int(cand.classes[i])], float(cand.scores[i]), box))
        return out

    def _letterbox(self, rgb: np.ndarray):
        """Resize keeping the aspect ratio into the input size, centred on a grey canvas."""
        w_in, h_in = self.input_size
        h, w = rgb.shape[:2]
        scale = min(w_in / w, h_in / h)
        nw, nh = max(1, round(w * scale)), max(1, round(h * scale))
        dx, dy = (w_in - nw) // 2, (h_in - nh) // 2
        canvas = np.full((h_in, w_in, 3), self._pad, dtype=np.uint8)
        canvas[dy:dy + nh, dx:dx + nw] = cv2.resize(rgb, (nw, nh), interpolation=cv2.INTER_LINEAR)
        tensor = canvas[None] if self._nhwc else canvas.transpose(2, 0, 1)[None]
        tensor = np.ascontiguousarray(tensor) if self._uint8 else tensor.astype(np.float32) * np.float32(1 / 255)
        return tensor, scale, (dx, dy)


def _input_layout(inp, path) -> tuple[bool, tuple[int | None, int | None]]:
    """(NHWC?, (width, height) if fixed) from the input's shape: ``[1, 3, H, W]`` or ``[1, H, W, 3]``."""
    shape = list(inp.shape)
    if len(shape) != 4:
        raise UserError(f"{path} takes an input of shape {shape}; a detector takes one image [1, 3, H, W] or [1, H, W, 3].")
    fixed = lambda v: v if isinstance(v, int) and v > 0 else None  # noqa: E731
    if shape[1] == 3:
        return False, (fixed(shape[3]), fixed(shape[2]))
    if shape[3] == 3:
        return True, (fixed(shape[2]), fixed(shape[1]))
    raise UserError(f"{path} takes {shape}; a detector takes a 3-channel image [1, 3, H, W] or [1, H, W, 3].")


def _input_size(fixed: tuple[int | None, int | None], wanted: tuple[int, int] | None, path) -> tuple[int, int]:
    if fixed[0] and fixed[1]:
        if wanted and tuple(wanted) != fixed:
            raise UserError(f"{path} takes {fixed[0]}x{fixed[1]} images, not --input-size {wanted[0]}x{wanted[1]}; "
                            "export it at that size.")
        return fixed  # type: ignore[return-value]
    return tuple(wanted) if wanted else DEFAULT_INPUT  # type: ignore[return-value]


def parse_input_size(spec: str | None) -> tuple[int, int] | None:
    """``--input-size 416x416`` → (416, 416)."""
    if not spec:
        return None
    parts = spec.lower().replace(" ", "").split("x")
    if len(parts) != 2 or not all(p.isdigit() for p in parts) or not all(16 <= int(p) <= 4096 for p in parts):
        raise UserError(f"--input-size {spec!r} must be WIDTHxHEIGHT in pixels, e.g. 416x416 (16 to 4096 each).")
    return int(parts[0]), int(parts[1])
