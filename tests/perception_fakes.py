"""Tiny ONNX detectors with known outputs, and Darknet files, made by the tests themselves."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from onnx import TensorProto, helper, numpy_helper


def constant_model(path: Path, outputs: dict[str, np.ndarray], *, input_shape=(1, 3, 64, 64),
                   input_type=TensorProto.FLOAT, metadata: dict[str, str] | None = None) -> Path:
    """An ONNX model whose outputs are the given arrays, whatever the image (it still reads the input)."""
    nodes, inits, outs = [], [], []
    cast = "x"
    if input_type != TensorProto.FLOAT:
        nodes.append(helper.make_node("Cast", ["x"], ["xf"], to=TensorProto.FLOAT))
        cast = "xf"
    nodes.append(helper.make_node("ReduceMean", [cast], ["m"], keepdims=0))
    nodes.append(helper.make_node("Mul", ["m", "zero"], ["z"]))
    inits.append(numpy_helper.from_array(np.array(0, dtype=np.float32), "zero"))
    for name, value in outputs.items():
        value = np.asarray(value)
        inits.append(numpy_helper.from_array(value.astype(np.float32), f"{name}_c"))
        if value.dtype.kind in "iu":
            nodes.append(helper.make_node("Add", [f"{name}_c", "z"], [f"{name}_f"]))
            nodes.append(helper.make_node("Cast", [f"{name}_f"], [name], to=TensorProto.INT64))
            outs.append(helper.make_tensor_value_info(name, TensorProto.INT64, list(value.shape)))
        else:
            nodes.append(helper.make_node("Add", [f"{name}_c", "z"], [name]))
            outs.append(helper.make_tensor_value_info(name, TensorProto.FLOAT, list(value.shape)))
    graph = helper.make_graph(nodes, "fake_detector", [helper.make_tensor_value_info("x", input_type, list(input_shape))],
                              outs, inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    for key, value in (metadata or {}).items():
        model.metadata_props.add(key=key, value=value)
    path.write_bytes(model.SerializeToString())
    return path


def yolov5_rows(rows: list[tuple], n_classes: int) -> np.ndarray:
    """``[(cx, cy, w, h, obj, class_index, p), …]`` → a ``[1, N, 5 + C]`` YOLOv5 output."""
    out = np.zeros((1, len(rows), 5 + n_classes), dtype=np.float32)
    for i, (cx, cy, w, h, obj, c, p) in enumerate(rows):
        out[0, i, :5] = (cx, cy, w, h, obj)
        out[0, i, 5 + c] = p
    return out


TINY_CFG = """[net]
width=64
height=64
channels=3

[convolutional]
batch_normalize=1
filters=4
size=3
stride=1
pad=1
activation=leaky

[maxpool]
size=2
stride=2

[convolutional]
size=1
stride=1
pad=1
filters=21
activation=linear

[yolo]
mask=0,1,2
anchors=4,6, 10,12, 20,24
classes=2
num=3
"""


def write_tiny_darknet(folder: Path, seed: int = 0) -> tuple[Path, Path, dict]:
    """A two-conv YOLO cfg and random weights in Darknet's format; returns (cfg, weights, arrays)."""
    rng = np.random.default_rng(seed)
    arrays = {"beta": rng.normal(size=4), "gamma": rng.uniform(0.5, 1.5, 4), "mean": rng.normal(size=4),
              "var": rng.uniform(0.5, 2.0, 4), "w1": rng.normal(scale=0.3, size=(4, 3, 3, 3)),
              "b2": rng.normal(size=21), "w2": rng.normal(scale=0.3, size=(21, 4, 1, 1))}
    header = np.array([0, 2, 0], dtype=np.int32).tobytes() + np.array([0], dtype=np.int64).tobytes()
    body = np.concatenate([arrays[k].ravel() for k in ("beta", "gamma", "mean", "var", "w1", "b2", "w2")])
    cfg, weights = folder / "tiny.cfg", folder / "tiny.weights"
    cfg.write_text(TINY_CFG)
    weights.write_bytes(header + body.astype(np.float32).tobytes())
    return cfg, weights, {k: v.astype(np.float32) for k, v in arrays.items()}
