"""perception: depth masks, the class map, fusion with dataset labels, robot frames and scene JSON round trips."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from estimator.geometry import NYU_RGB, attach_geometry
from estimator.scene import Scene, SceneObject
from estimator.scoring import Scorer
from estimator.sources import load_scenes
from estimator_fakes import KITCHEN
from perception.classes import load_class_map, normal
from perception.fusion import fuse
from perception.masks import depth_mask
from perception.runtime import Detection
from perception.scenes import load_frames, robot_frame, write_scene_json
from warehouse.errors import UserError

VOCAB = frozenset({"stove", "towel", "chair", "cabinet", "table", "microwave"})


def class_map(tmp_path):
    path = tmp_path / "map.csv"
    path.write_text("detector_class,object\noven,stove\nchair,chair\nmicrowave,microwave\nperson,\n")
    return load_class_map(path, vocabulary=VOCAB)


def test_depth_mask_keeps_the_object_and_drops_what_is_behind_it():
    depth = np.full((40, 40), 3.0, np.float32)
    depth[10:30, 12:28] = 1.0                        # the object, in front of a wall at 3 m
    mask, shaped = depth_mask(depth, (5, 5, 35, 35))
    assert shaped and mask.sum() == 20 * 16
    assert mask[5:25, 7:23].all()                    # its pixels, in box coordinates
    whole, shaped = depth_mask(None, (0, 0, 10, 10))
    assert not shaped and whole.all()
    holes, shaped = depth_mask(np.zeros((20, 20), np.float32), (0, 0, 20, 20))
    assert not shaped and holes.all()                # no valid depth: the box


def test_the_shipped_class_map_covers_coco_and_names_only_prior_objects():
    table = load_class_map()
    assert len(table.sha256) == 64
    for coco, obj in (("oven", "stove"), ("microwave", "microwave"), ("knife", "knife"), ("dining table", "table"),
                      ("refrigerator", "refridgerator"), ("hair drier", "hair dryer"), ("scissors", "scissor")):
        assert table.object(coco) == obj
    assert table.object("person") is None and table.object("giraffe") is None
    assert table.object("Stove") == "stove"          # a class that is itself a prior object
    assert normal("Dining_Table") == normal("diningtable")


def test_class_map_files_are_checked(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("detector_class,object\noven,unicorn\n")
    with pytest.raises(UserError, match="not a prior vocabulary object"):
        load_class_map(bad, vocabulary=VOCAB)
    wrong = tmp_path / "wrong.csv"
    wrong.write_text("a,b\n1,2\n")
    with pytest.raises(UserError, match="columns detector_class,object"):
        load_class_map(wrong, vocabulary=VOCAB)


def labelled_scene() -> Scene:
    """A cabinet (coarse) under a stove, a chair, a table; depth 2 m except the stove front at 1.5 m."""
    h, w = 60, 80
    inst = np.zeros((h, w), np.int32)
    inst[10:50, 5:40] = 1                            # cabinet, where the stove stands
    inst[20:50, 45:60] = 2                           # chair
    inst[20:40, 62:78] = 3                           # table
    depth = np.full((h, w), 2.0, np.float32)
    depth[15:45, 10:35] = 1.5
    objects = [SceneObject(id=1, label="cabinet"), SceneObject(id=2, label="chair"), SceneObject(id=3, label="table")]
    return attach_geometry(Scene("s1", w, h, objects, inst, np.zeros((h, w, 3), np.uint8), depth, NYU_RGB))


def test_fusion_turns_coarse_regions_into_objects_merges_duplicates_and_lists_the_rest(tmp_path):
    scene = labelled_scene()
    dets = [Detection("oven", 0.8, (8, 12, 38, 48)), Detection("chair", 0.7, (44, 18, 61, 51)),
            Detection("person", 0.6, (0, 0, 10, 10)), Detection("microwave", 0.5, (62, 20, 78, 40))]
    fused = fuse(scene, dets, class_map(tmp_path))
    fates = [(d["detector_class"], d["fate"]) for d in fused.meta["detections"]]
    assert fates == [("oven", "object"), ("chair", "merged"), ("person", "unmapped"), ("microwave", "covered")]
    labels = {o.id: o.label for o in fused.objects}
    assert labels == {1: "cabinet", 2: "chair", 3: "table", 4: "stove"}
    stove = next(o for o in fused.objects if o.label == "stove")
    assert stove.pixels == 36 * 30                   # the cabinet's pixels inside the oven's box
    assert stove.centroid_m is not None and stove.centroid_m[2] == pytest.approx(1.5)
    cabinet = next(o for o in fused.objects if o.label == "cabinet")
    assert cabinet.pixels == 40 * 35 - 36 * 30
    k = fused.objects.index(stove) + 1
    assert (fused.instance_map == k).sum() == stove.pixels
    assert fused.objects[1].pixels == 30 * 15         # the chair keeps its dataset pixels


def test_a_robot_frame_without_labels_gets_its_objects_from_the_detector(tmp_path):
    folder = tmp_path / "frame"
    folder.mkdir()
    cv2.imwrite(str(folder / "rgb.png"), np.zeros((60, 80, 3), np.uint8))
    depth = np.full((60, 80), 20000, np.uint16)
    depth[15:45, 10:35] = 15000
    cv2.imwrite(str(folder / "depth_u16_1e-4m.png"), depth)
    with pytest.raises(UserError, match="holds no frame"):
        list(load_scenes(folder))                    # without a detector a frame needs labels
    scene = next(load_frames(folder))
    assert scene.objects == [] and scene.rgb is not None
    fused = fuse(scene, [Detection("oven", 0.8, (8, 12, 38, 48))], class_map(tmp_path))
    assert [o.label for o in fused.objects] == ["stove"] and fused.objects[0].pixels == 30 * 25
    on_board = fuse(robot_frame(scene.rgb, scene.depth_m), [Detection("oven", 0.8, (8, 12, 38, 48))],
                    class_map(tmp_path))                 # the same frame from arrays, no disk
    np.testing.assert_array_equal(on_board.instance_map, fused.instance_map)
    assert on_board.objects[0].centroid_m == pytest.approx(fused.objects[0].centroid_m)


def test_scene_json_from_fusion_scores_exactly_like_the_scene_in_memory(tmp_path):
    scene = labelled_scene()
    scene.objects[1].label = "towel"                 # beside the stove: the fused scene propagates
    fused = fuse(scene, [Detection("oven", 0.8, (8, 12, 38, 48))], class_map(tmp_path))
    out = write_scene_json([fused], tmp_path / "out" / "scenes.json", detector={"name": "fake"},
                           class_map=class_map(tmp_path))
    assert out["scenes"] == 1 and out["fates"] == {"object": 1}
    doc = json.loads((tmp_path / "out" / "scenes.json").read_text())
    assert doc["detector"] == {"name": "fake"} and doc["scenes"][0]["objects"][-1]["origin"] == "detector"
    back = next(load_scenes(tmp_path / "out" / "scenes.json"))
    assert [o.label for o in back.objects] == [o.label for o in fused.objects]
    np.testing.assert_array_equal(back.instance_map, fused.instance_map)
    np.testing.assert_array_equal(back.depth_m, fused.depth_m)
    scorer = Scorer(KITCHEN, modes=("damped",), threshold=0.5)
    a, b = scorer.score(fused), scorer.score(back)
    for t in KITCHEN.types:
        np.testing.assert_array_equal(a.primary.heatmaps[t], b.primary.heatmaps[t])
    with pytest.raises(UserError, match="must name a .json file"):
        write_scene_json([fused], tmp_path / "x.txt", detector={}, class_map=class_map(tmp_path))


def test_detecting_ahead_on_a_second_thread_gives_the_same_scenes_in_the_same_order(tmp_path):
    from perception.scenes import detect_scenes

    class Fake:
        def __init__(self):
            self.seen = []

        def detect(self, rgb, where="frame"):
            self.seen.append(where)
            return [Detection("oven", 0.8, (8, 12, 38, 48))] if "s2" in where else []

    scenes = []
    for k in range(4):
        s = labelled_scene()
        s.scene_id = f"s{k}"
        scenes.append(s)
    table = class_map(tmp_path)
    ahead = list(detect_scenes(scenes, Fake(), table, ahead=True))
    plain = list(detect_scenes(scenes, Fake(), table, ahead=False))
    assert [s.scene_id for s in ahead] == [s.scene_id for s in plain] == ["s0", "s1", "s2", "s3"]
    assert [[o.label for o in s.objects] for s in ahead] == [[o.label for o in s.objects] for s in plain]
    assert "stove" in [o.label for o in ahead[2].objects]
