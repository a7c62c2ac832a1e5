"""perception: model loading, the three output decoders, letterboxing, NMS, and the Darknet conversion."""
from __future__ import annotations

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from perception.darknet import darknet_to_onnx
from perception.models import ModelFile, resolve_model, sha256_file
from perception.runtime import Detector, parse_input_size
from perception_fakes import constant_model, write_tiny_darknet, yolov5_rows
from warehouse.errors import UserError

NAMES = "{0: 'cup', 1: 'knife'}"


def detector(path, **kw) -> Detector:
    return Detector(ModelFile(name=path.name, path=path, sha256=sha256_file(path)), **kw)


def test_yolov5_layout_boxes_come_back_in_image_pixels_through_the_letterbox(tmp_path):
    # a 128×64 image letterboxed into 64×64: scale 0.5, 16 px of padding above and below
    out = yolov5_rows([(32, 32, 16, 8, 0.9, 1, 0.8), (10, 30, 4, 4, 0.1, 0, 0.9)], n_classes=2)
    det = detector(constant_model(tmp_path / "v5.onnx", {"output0": out}, metadata={"names": NAMES}))
    assert det.layout == "yolov5" and det.classes == ["cup", "knife"] and det.input_size == (64, 64)
    found = det.detect(np.zeros((64, 128, 3), np.uint8))
    assert len(found) == 1                               # the second row scores 0.09 < 0.25
    d = found[0]
    assert d.detector_class == "knife" and d.score == pytest.approx(0.72)
    assert d.box == pytest.approx((48.0, 24.0, 80.0, 40.0))


def test_yolov8_layout_is_transposed_and_has_no_objectness(tmp_path):
    out = np.zeros((1, 6, 3), np.float32)               # [1, 4 + C, N]
    out[0, :, 0] = (20, 20, 10, 10, 0.1, 0.6)
    out[0, :, 1] = (40, 40, 8, 8, 0.7, 0.2)
    out[0, :, 2] = (41, 41, 8, 8, 0.65, 0.0)            # overlaps the second: NMS keeps the better one
    det = detector(constant_model(tmp_path / "v8.onnx", {"output0": out}, metadata={"names": NAMES}))
    assert det.layout == "yolov8"
    found = det.detect(np.zeros((64, 64, 3), np.uint8))
    assert [(d.detector_class, round(d.score, 2)) for d in found] == [("cup", 0.7), ("knife", 0.6)]
    assert found[0].box == pytest.approx((36, 36, 44, 44))


def test_ssd_layout_tf_names_normalised_yxyx_and_one_based_classes(tmp_path):
    outputs = {"detection_boxes": np.array([[[0.25, 0.5, 0.75, 1.0], [0, 0, 0.1, 0.1]]], np.float32),
               "detection_scores": np.array([[0.9, 0.8]], np.float32),
               "detection_classes": np.array([[2, 1]], np.float32),
               "num_detections": np.array([1], np.float32)}
    path = constant_model(tmp_path / "ssd.onnx", outputs, input_shape=(1, 64, 64, 3), input_type=2)  # uint8 NHWC
    det = detector(path, classes=["cup", "knife"])
    assert det.layout == "ssd"
    found = det.detect(np.zeros((64, 64, 3), np.uint8))
    assert len(found) == 1 and found[0].detector_class == "knife"        # num_detections = 1
    assert found[0].box == pytest.approx((32, 16, 64, 48))


def test_class_names_from_a_file_must_match_the_model(tmp_path):
    path = constant_model(tmp_path / "v5.onnx", {"output0": yolov5_rows([(1, 1, 1, 1, 1, 0, 1)], 2)})
    with pytest.raises(UserError, match="carries no class names"):
        detector(path)
    with pytest.raises(UserError, match="scores 2 classes but 3 class names"):
        detector(path, classes=["a", "b", "c"], layout="yolov5")
    with pytest.raises(UserError, match="C = 4 class names"):
        detector(path, classes=["a", "b", "c", "d"])
    assert detector(path, classes=["a", "b"]).classes == ["a", "b"]


def test_bad_models_and_images_are_one_sentence(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with pytest.raises(UserError, match="not an ONNX model"):
        resolve_model(text, tmp_path)
    fake = tmp_path / "broken.onnx"
    fake.write_bytes(b"\x08" + b"\xff" * 40)
    with pytest.raises(UserError, match="cannot be loaded as an ONNX model"):
        detector(fake, classes=["a"])
    with pytest.raises(UserError, match="neither a model name"):
        resolve_model(tmp_path / "nothing.onnx", tmp_path)
    odd = constant_model(tmp_path / "odd.onnx", {"logits": np.zeros((1, 10), np.float32)})
    with pytest.raises(UserError, match="No decoder knows"):
        detector(odd, classes=["a"])
    grey = constant_model(tmp_path / "grey.onnx", {"output0": yolov5_rows([(1, 1, 1, 1, 1, 0, 1)], 1)},
                          input_shape=(1, 1, 64, 64))
    with pytest.raises(UserError, match="3-channel image"):
        detector(grey, classes=["a"])
    ok = detector(constant_model(tmp_path / "ok.onnx", {"output0": yolov5_rows([(1, 1, 1, 1, 1, 0, 1)], 1)}),
                  classes=["a"])
    with pytest.raises(UserError, match="8-bit RGB"):
        ok.detect(np.zeros((64, 64), np.uint8))
    with pytest.raises(UserError, match="no RGB image"):
        ok.detect(None)
    with pytest.raises(UserError, match="takes 64x64 images"):
        detector(tmp_path / "ok.onnx", classes=["a"], input_size=(32, 32))
    with pytest.raises(UserError, match="WIDTHxHEIGHT"):
        parse_input_size("big")


def _darknet_reference(x: np.ndarray, a: dict) -> np.ndarray:
    """The tiny cfg's forward pass written out in torch, the way Darknet computes it."""
    t = torch.from_numpy(x)
    y = F.conv2d(t, torch.from_numpy(a["w1"]), padding=1)
    scale = torch.from_numpy(a["gamma"] / (np.sqrt(a["var"]) + 1e-6))
    y = (y - torch.from_numpy(a["mean"])[:, None, None]) * scale[:, None, None] + torch.from_numpy(a["beta"])[:, None, None]
    y = F.leaky_relu(y, 0.1)
    y = F.max_pool2d(F.pad(y, (0, 1, 0, 1), value=-np.inf), 2, 2)
    y = F.conv2d(y, torch.from_numpy(a["w2"]), torch.from_numpy(a["b2"]))           # 1, 21, 32, 32
    y = y.reshape(1, 3, 7, 32, 32).permute(0, 1, 3, 4, 2)
    gy, gx = torch.meshgrid(torch.arange(32.0), torch.arange(32.0), indexing="ij")
    anchors = torch.tensor([[4.0, 6.0], [10.0, 12.0], [20.0, 24.0]])[None, :, None, None]
    xy = (torch.sigmoid(y[..., :2]) + torch.stack([gx, gy], -1)) * 2
    wh = torch.exp(y[..., 2:4]) * anchors
    return torch.cat([xy, wh, torch.sigmoid(y[..., 4:])], -1).reshape(1, -1, 7).numpy()


def test_darknet_conversion_matches_darknets_own_arithmetic_and_is_deterministic(tmp_path):
    import onnxruntime as ort

    cfg, weights, arrays = write_tiny_darknet(tmp_path)
    model = darknet_to_onnx(cfg, weights, ["cup", "knife"])
    again = darknet_to_onnx(cfg, weights, ["cup", "knife"])
    assert model.SerializeToString() == again.SerializeToString()
    session = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    x = np.random.default_rng(1).uniform(0, 1, (1, 3, 64, 64)).astype(np.float32)
    got = session.run(None, {"images": x})[0]
    assert got.shape == (1, 3 * 32 * 32, 7)
    np.testing.assert_allclose(got, _darknet_reference(x, arrays), rtol=1e-4, atol=1e-4)
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta["layout"] == "yolov5" and "knife" in meta["names"]


def test_darknet_files_that_do_not_belong_together_are_refused(tmp_path):
    cfg, weights, _ = write_tiny_darknet(tmp_path)
    short = tmp_path / "short.weights"
    short.write_bytes(weights.read_bytes()[:-40])
    with pytest.raises(UserError, match="fewer weights"):
        darknet_to_onnx(cfg, short, ["cup", "knife"])
    long = tmp_path / "long.weights"
    long.write_bytes(weights.read_bytes() + b"\0" * 8)
    with pytest.raises(UserError, match="more weights"):
        darknet_to_onnx(cfg, long, ["cup", "knife"])
    with pytest.raises(UserError, match="2 classes but 3 names"):
        darknet_to_onnx(cfg, weights, ["a", "b", "c"])
