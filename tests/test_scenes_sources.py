"""load_scenes picks the loader by what the source is; parse_frames reads 1-based frame lists."""
from __future__ import annotations

import json

import pytest

from estimator.scene import Scene
from estimator.sources import load_scenes, parse_frames, source_kind
from warehouse.errors import UserError


@pytest.mark.parametrize("spec, expected", [
    ("1-3,5", [1, 2, 3, 5]), ("7", [7]), (" 2 - 4 , 3 ", [2, 3, 4]), ("", None), (None, None),
    (4, [4]), ([3, 1, 3], [1, 3]),
])
def test_parse_frames(spec, expected):
    assert parse_frames(spec) == expected


@pytest.mark.parametrize("spec", ["0", "3-1", "a", "1,,2", "1-2-3", "-4"])
def test_parse_frames_refuses_nonsense(spec):
    with pytest.raises(UserError, match="frame"):
        parse_frames(spec)


def test_dispatch_by_source(tmp_path):
    js = tmp_path / "s.json"
    js.write_text(json.dumps({"scenes": [{"scene_id": "a", "width": 4, "height": 4, "objects": []}]}))
    assert source_kind(js) == "scene_json" and source_kind(tmp_path) == "frames"
    assert [s.scene_id for s in load_scenes(str(js))] == ["a"]
    scenes = [Scene("x", 2, 2), Scene("y", 2, 2)]
    assert [s.scene_id for s in load_scenes(scenes, frames="2")] == ["y"]
    assert [s.scene_id for s in load_scenes(scenes[0])] == ["x"]


def test_bad_sources_are_refused(tmp_path):
    with pytest.raises(UserError, match="does not exist"):
        load_scenes(tmp_path / "nothing.mat")
    other = tmp_path / "scene.txt"
    other.write_text("x")
    with pytest.raises(UserError, match="neither a .mat"):
        load_scenes(other)
    with pytest.raises(UserError, match="holds no frame"):
        load_scenes(tmp_path)
    js = tmp_path / "s.json"
    js.write_text(json.dumps({"scenes": []}))
    with pytest.raises(UserError, match="do not apply to a scene json"):
        load_scenes(js, depth="raw")
    assert list(load_scenes(js, depth=None)) == []


def test_scene_from_arrays_components_and_instances():
    import numpy as np

    from estimator.sources import scene_from_arrays

    labels = np.zeros((20, 30), np.uint16)
    labels[2:10, 2:12] = 2
    labels[12:18, 15:28] = 2
    instances = np.zeros_like(labels, dtype=np.uint8)
    instances[labels == 2] = 1
    depth = np.full((20, 30), 2.0, np.float32)
    by_cc = scene_from_arrays(labels, names=["stove", "towel"], depth_m=depth, min_area=1)
    assert by_cc.labels == ["towel", "towel"] and all(o.depth_valid for o in by_cc.objects)
    by_inst = scene_from_arrays(labels, names=["stove", "towel"], instances=instances, depth_m=depth)
    assert by_inst.labels == ["towel"] and by_inst.objects[0].pixels == 80 + 78
    assert scene_from_arrays(np.zeros((4, 4), np.uint8), names="nyu40").objects == []
    with pytest.raises(UserError, match="sizes must match"):
        scene_from_arrays(labels, names=["a", "b"], depth_m=depth[:-1])
    with pytest.raises(UserError, match="class id 2"):
        scene_from_arrays(labels, names=["a"])
