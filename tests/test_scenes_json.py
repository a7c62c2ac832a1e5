"""Scene JSON (DESIGN §6): masks or boxes, with or without depth, centroids without depth, refusals."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from estimator.scene_json import iter_scene_json
from estimator.sources import load_scenes
from warehouse.errors import UserError

INTR = {"fx": 100.0, "fy": 100.0, "cx": 20.0, "cy": 15.0}


def _write(tmp_path, scenes):
    path = tmp_path / "scenes.json"
    path.write_text(json.dumps({"scenes": scenes}))
    return path


def test_masks_boxes_and_depth(tmp_path):
    mask = np.zeros((30, 40), np.uint8)
    mask[5:10, 5:15] = 255
    cv2.imwrite(str(tmp_path / "m1.png"), mask)
    depth = np.full((30, 40), 20000, np.uint16)   # 2 m at 1e-4 m per unit
    depth[20:, :] = 0
    cv2.imwrite(str(tmp_path / "d.png"), depth)
    path = _write(tmp_path, [{
        "scene_id": "s1", "width": 40, "height": 30, "intrinsics": INTR, "depth_png": "d.png",
        "depth_scale_m": 0.0001,
        "objects": [
            {"id": 1, "label": "counter", "score": 0.8, "bbox": [0, 0, 40, 20]},
            {"id": 2, "label": "knife", "score": 0.9, "bbox": [5, 5, 15, 10], "mask_png": "m1.png"},
            {"id": "t", "label": "towel", "bbox": [0, 22, 10, 30]},
        ]}])
    (scene,) = load_scenes(path)
    counter, knife, towel = scene.objects
    assert scene.scene_id == "s1" and scene.depth_m[0, 0] == pytest.approx(2.0)
    assert knife.pixels == 50 and counter.pixels == 800 - 50   # the smaller knife stays on top
    assert knife.centroid_m[2] == pytest.approx(2.0) and knife.depth_valid and knife.score == 0.9
    assert knife.centroid_m[0] == pytest.approx((9.5 + 1 - 20) * 2.0 / 100, abs=0.011)
    assert not towel.depth_valid and towel.centroid_m is None and towel.id == "t"
    assert scene.instance_map[7, 7] == 2 and scene.instance_map[25, 5] == 3


def test_centroids_need_no_depth_and_no_masks(tmp_path):
    path = _write(tmp_path, [{"scene_id": "c", "width": 640, "height": 480,
                              "objects": [{"id": 1, "label": "stove", "centroid_m": [0.1, 0.2, 2.5]},
                                          {"id": 2, "label": "towel", "centroid_m": [0.3, 0.2, 2.5], "bbox": [10, 10, 20, 20]}]}])
    (scene,) = load_scenes(path)
    assert scene.depth_m is None
    assert [o.centroid_m for o in scene.objects] == [(0.1, 0.2, 2.5), (0.3, 0.2, 2.5)]
    assert all(o.depth_valid for o in scene.objects)
    assert scene.objects[0].pixels == 0 and scene.objects[1].pixels == 100


def test_empty_scene_and_selection_by_position(tmp_path):
    path = _write(tmp_path, [{"scene_id": "a", "width": 8, "height": 6, "objects": []},
                             {"scene_id": "b", "width": 8, "height": 6}])
    scenes = list(iter_scene_json(path))
    assert [s.scene_id for s in scenes] == ["a", "b"] and all(s.objects == [] for s in scenes)
    assert [s.scene_id for s in load_scenes(path, frames="2")] == ["b"]


def test_size_from_the_rgb_image(tmp_path):
    cv2.imwrite(str(tmp_path / "rgb.png"), np.zeros((12, 16, 3), np.uint8))
    path = _write(tmp_path, [{"scene_id": "r", "rgb_png": "rgb.png", "objects": [{"label": "cup", "bbox": [1, 1, 4, 4]}]}])
    (scene,) = load_scenes(path)
    assert (scene.width, scene.height) == (16, 12) and scene.rgb.shape == (12, 16, 3)
    assert scene.objects[0].id == 1


@pytest.mark.parametrize("scene, match", [
    ({"width": 8, "height": 6, "objects": [{"label": "cup"}]}, "cannot be placed"),
    ({"width": 8, "height": 6, "objects": [{"id": 1, "bbox": [0, 0, 2, 2]}]}, "non-empty \"label\""),
    ({"width": 8, "height": 6, "objects": [{"label": "cup", "bbox": [0, 0, 2]}]}, "bbox must be"),
    ({"width": 8, "height": 6, "objects": [{"label": "cup", "bbox": [9, 9, 12, 12]}]}, "is empty inside"),
    ({"width": 8, "height": 6, "depth_png": "d.png", "objects": []}, "no depth_scale_m"),
    ({"width": 8, "height": 6, "depth_png": "d.png", "depth_scale_m": 0.001, "objects": []}, "is 4x4 but the scene is 8x6"),
    ({"width": 8, "height": 6, "objects": [{"label": "cup", "mask_png": "d.png"}]}, "is 4x4 but the scene is 8x6"),
    ({"width": 8, "height": 6, "objects": [{"label": "cup", "centroid_m": [1, 2]}]}, "centroid_m must be"),
    ({"width": 8, "height": 6, "objects": [{"id": 1, "label": "a", "bbox": [0, 0, 1, 1]}, {"id": 1, "label": "b", "bbox": [0, 0, 1, 1]}]}, "unique"),
    ({"objects": []}, "neither width/height"),
    ({"width": 8, "height": 6, "depth_png": "d.png", "depth_scale_m": -1, "objects": []}, "must be positive"),
    ({"width": 8, "height": 6, "intrinsics": {"fx": 0, "fy": 1, "cx": 0, "cy": 0}, "objects": []}, "must be positive"),
    ({"width": 8, "height": 6, "objects": [{"label": "cup", "mask_png": "nope.png"}]}, "does not exist"),
    ({"width": 8, "height": 6, "objects": [{"label": "cup", "mask_png": "junk.png"}]}, "not a readable image"),
    ({"width": 8, "height": 6, "intrinsics": {"fx": 1}, "objects": []}, "intrinsics need"),
])
def test_bad_scenes_are_refused_in_one_sentence(tmp_path, scene, match):
    cv2.imwrite(str(tmp_path / "d.png"), np.ones((4, 4), np.uint16))
    (tmp_path / "junk.png").write_bytes(b"\x89PNG truncated")
    path = _write(tmp_path, [scene])
    with pytest.raises(UserError, match=match) as err:
        list(load_scenes(path))
    assert "\n" not in str(err.value)


def test_bad_files_are_refused(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(UserError, match="not valid JSON"):
        load_scenes(bad)
    bad.write_text(json.dumps([1, 2]))
    with pytest.raises(UserError, match="must hold"):
        load_scenes(bad)
    with pytest.raises(UserError, match="does not exist"):
        load_scenes(tmp_path / "missing.json")
