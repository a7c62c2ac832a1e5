"""Demo scenes: deterministic, metric, hazards in context, and a .mat that reads back identically."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from demo_data import scenes as synthetic
from estimator.geometry import NYU_RGB, back_project
from estimator.sources import load_scenes


@pytest.fixture(scope="module")
def scenes():
    return synthetic.demo_scenes()


def _by_label(scene, label):
    return [o for o in scene.objects if o.label == label]


def _dist(a, b):
    return float(np.linalg.norm(np.subtract(a.centroid_m, b.centroid_m)))


def test_six_nyu_sized_scenes_with_nyu_names(scenes):
    assert [s.scene_id for s in scenes] == ["0001", "0002", "0003", "0004", "0005", "0006"]
    for s in scenes:
        assert (s.width, s.height) == (640, 480) and s.rgb.shape == (480, 640, 3) and s.intrinsics == NYU_RGB
        assert set(s.labels) <= set(synthetic.DEMO_CLASSES) and {"floor", "wall"} <= set(s.labels)
        assert all(o.depth_valid for o in s.objects)
        assert s.rgb.std() > 20   # shaded shapes, not a blank image


def test_rendering_is_deterministic():
    room = synthetic._rooms()[1]
    a, b = synthetic.render_room(room), synthetic.render_room(room)
    assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.depth_m, b.depth_m) and np.array_equal(a.labels, b.labels)


def test_depth_is_a_metric_room_seen_from_1_35_m(scenes):
    s = scenes[0]
    floor = _by_label(s, "floor")[0]
    pts = back_project(s.depth_m, s.intrinsics)[s.instance_map == s.objects.index(floor) + 1]
    centre = pts.mean(axis=0)
    normal = np.linalg.svd(pts - centre, full_matrices=False)[2][2]
    normal *= np.sign(normal[1])
    th = np.deg2rad(synthetic.CAMERA_PITCH_DEG)
    assert normal == pytest.approx([0.0, np.cos(th), np.sin(th)], abs=1e-3)
    assert abs(centre @ normal) == pytest.approx(synthetic.CAMERA_HEIGHT_M, abs=1e-3)


def test_hazards_are_in_context(scenes):
    by_id = {s.scene_id: s for s in scenes}
    expected = {"0001": ("fire", "towel", "stove", 0.6), "0002": ("cut", "knife", "counter", 1.0),
                "0003": ("fall", "wire", "floor", 1.0), "0004": ("fire", "candle", "curtain", 1.0),
                "0005": ("fall", "rug", "stairs", 1.5)}
    for sid, (kind, hazard, context, near) in expected.items():
        truth = synthetic.demo_hazards(sid)
        assert truth["risk"] and truth["type"] == kind and truth["regions"]
        objs = {o["role"]: o for o in truth["hazards"][0]["objects"]}
        assert objs["hazard"]["label"] == hazard and objs["context"]["label"] == context
        scene = by_id[sid]
        h, c = scene.objects[objs["hazard"]["object_id"] - 1], scene.objects[objs["context"]["object_id"] - 1]
        assert (h.label, c.label) == (hazard, context)
        assert _dist(h, min(_by_label(scene, context), key=lambda o: _dist(h, o))) < near
        # the polygons cover the hazard object's pixels
        drawn = np.zeros((480, 640), np.uint8)
        cv2.fillPoly(drawn, [np.array(p, np.int32) for p in truth["regions"]], 1)
        mask = scene.instance_map == objs["hazard"]["object_id"]
        assert drawn[mask].mean() > 0.98
    safe = synthetic.demo_hazards("0006")
    assert not safe["risk"] and safe["type"] == "none" and safe["regions"] == []
    with pytest.raises(KeyError):
        synthetic.demo_hazards("9999")


def test_demo_mat_reads_back_as_the_same_scenes(tmp_path, scenes):
    path = synthetic.write_demo_mat(tmp_path / "demo.mat")
    loaded = list(load_scenes(path))
    assert len(loaded) == len(scenes)
    for a, b in zip(loaded, scenes):
        assert a.scene_id == b.scene_id and a.labels == b.labels and a.meta["scene"] == b.meta["scene"]
        assert np.array_equal(a.instance_map, b.instance_map) and np.array_equal(a.rgb, b.rgb)
        assert [o.centroid_m for o in a.objects] == [o.centroid_m for o in b.objects]
    raw = next(load_scenes(path, frames="2", depth="raw"))
    knife = _by_label(raw, "knife")[0]
    assert knife.depth_valid and (raw.depth_m[raw.instance_map == raw.objects.index(knife) + 1] == 0).any()
    windows = _by_label(next(load_scenes(path, frames="1", depth="raw")), "window")
    assert windows and not any(w.depth_valid for w in windows)   # glass: no raw depth at all


def test_demo_class_ids_are_the_nyu_894_ids(nyu_classes):
    names = (nyu_classes / "nyu894_names.txt").read_text().splitlines()
    for name, cid in synthetic.DEMO_CLASSES.items():
        assert names[cid - 1].strip() == name
