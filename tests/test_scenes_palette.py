"""Label PNGs with a palette (Pascal-VOC style: class ids stored as palette indices, shown in colour)
are read by index; a true colour label PNG is still refused."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
from PIL import Image

from estimator.frames import load_frame_folder, read_label_png
from test_scenes_frames import _write_frame
from warehouse.errors import UserError


def _voc_palette() -> list[int]:
    """The VOC colour map (bit-interleaved), 256 entries: id 5 is (0, 128, 128), id 7 (128, 128, 128)."""
    out = []
    for i in range(256):
        r = g = b = 0
        c = i
        for j in range(8):
            r |= ((c >> 0) & 1) << (7 - j)
            g |= ((c >> 1) & 1) << (7 - j)
            b |= ((c >> 2) & 1) << (7 - j)
            c >>= 3
        out += [r, g, b]
    return out


def test_a_palette_label_png_gives_its_indices(tmp_path):
    labels = np.zeros((30, 40), np.uint8)
    labels[2:12, 3:15] = 5           # chair in the 40-class table
    labels[15:25, 20:35] = 7         # table
    folder = _write_frame(tmp_path / "f", labels=labels, label_name="label40.png", sidecar={"depth_scale_m": 0.001})
    image = Image.fromarray(labels, mode="P")
    image.putpalette(_voc_palette())
    image.save(folder / "label40.png")
    assert cv2.imread(str(folder / "label40.png"), cv2.IMREAD_UNCHANGED).ndim == 3   # what OpenCV makes of it
    assert np.array_equal(read_label_png(folder / "label40.png"), labels)
    scene = load_frame_folder(folder)
    assert sorted(scene.labels) == ["chair", "table"]
    assert [o.bbox for o in sorted(scene.objects, key=lambda o: o.bbox)] == [(3, 2, 15, 12), (20, 15, 35, 25)]


def test_a_colour_label_png_is_still_refused(tmp_path):
    path = tmp_path / "label40.png"
    cv2.imwrite(str(path), np.dstack([np.ones((4, 4), np.uint8), np.full((4, 4), 2, np.uint8), np.ones((4, 4), np.uint8)]))
    with pytest.raises(UserError, match="colour image"):
        read_label_png(path)
