"""Issue 27 item 4: an image is bounded from its header before anything decodes it. The attack: a
frame folder of 20,000 × 20,000 PNGs (2.3 MB on disk) decoded to 4.6 GB before a MemoryError; a
65,536 px PNG gave OpenCV's "Assertion failed pixels <= CV_IO_MAX_IMAGE_PIXELS"."""
from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from estimator import frames
from estimator.images import MAX_PIXELS, MAX_SIDE, image_size
from estimator.sources import load_scenes
from warehouse.errors import UserError


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def huge_png(path: Path, width: int, height: int, bit_depth: int = 8) -> Path:
    """A grey PNG whose header says ``width`` × ``height``; its data is a few compressed rows (a bomb in miniature)."""
    ihdr = struct.pack(">IIBBBBB", width, height, bit_depth, 0, 0, 0, 0)
    rows = zlib.compress(b"\x00" * (1 + width * bit_depth // 8) * 4)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", rows) + _chunk(b"IEND", b""))
    return path


@pytest.fixture
def no_decoding(monkeypatch):
    """Fail the test if OpenCV is asked to decode: the refusal must come from the header alone."""
    def refuse(*args, **kwargs):
        raise AssertionError(f"cv2.imread decoded {args[0]}")
    monkeypatch.setattr(frames.cv2, "imread", refuse)


@pytest.mark.parametrize("width, height", [(20000, 20000), (65536, 64), (MAX_SIDE + 1, 1), (4097, 4096)])
def test_a_frame_folder_with_a_huge_label_png_is_refused_from_its_header(tmp_path, no_decoding, width, height):
    folder = tmp_path / "frame"
    folder.mkdir()
    label = huge_png(folder / "label40.png", width, height)
    with pytest.raises(UserError) as err:
        list(load_scenes(folder))
    message = str(err.value)
    assert str(label) in message and f"{MAX_SIDE:,} px a side" in message and f"{MAX_PIXELS:,} pixels" in message
    assert f"{width:,} x {height:,}" in message and "\n" not in message


def test_a_bomb_beyond_pillows_own_limit_is_refused_naming_the_file(tmp_path, no_decoding):
    path = huge_png(tmp_path / "bomb.png", 65536, 65536)
    with pytest.raises(UserError, match=r"Image .*bomb\.png is 65,536 x 65,536 pixels, above the limit of 16,384 px a side"):
        image_size(path)


def test_scene_json_takes_its_size_from_the_header_and_refuses_a_huge_image(tmp_path, no_decoding):
    huge_png(tmp_path / "d.png", 20000, 20000, bit_depth=16)
    (tmp_path / "scenes.json").write_text(json.dumps({"scenes": [
        {"scene_id": "s1", "depth_png": "d.png", "depth_scale_m": 0.001, "objects": []}]}))
    with pytest.raises(UserError, match=r"d\.png is 20,000 x 20,000 pixels, above the limit"):
        list(load_scenes(tmp_path / "scenes.json"))


def test_images_within_the_limit_still_load(tmp_path):
    folder = tmp_path / "frame"
    folder.mkdir()
    labels = np.zeros((48, 64), np.uint8)
    labels[10:30, 10:40] = 5
    cv2.imwrite(str(folder / "label40.png"), labels)
    assert image_size(folder / "label40.png") == (64, 48)
    (scene,) = load_scenes(folder, min_area=1)
    assert (scene.width, scene.height) == (64, 48) and len(scene.objects) == 1


def test_a_file_that_is_no_image_is_one_sentence(tmp_path):
    (tmp_path / "label40.png").write_bytes(b"not a png at all")
    with pytest.raises(UserError, match="is not a readable image"):
        list(load_scenes(tmp_path))
