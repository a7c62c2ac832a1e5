"""Frame folders: the real NYU frames 1 and 1407, user frames with a frame.json sidecar, refusals."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from estimator.frames import components_per_class, load_frame_folder
from estimator.geometry import NYU_RGB
from estimator.sources import load_scenes
from warehouse.errors import UserError


def _check_consistent(scene):
    assert scene.instance_map.shape == (scene.height, scene.width)
    counts = np.bincount(scene.instance_map.ravel(), minlength=len(scene.objects) + 1)[1:]
    assert counts.tolist() == [o.pixels for o in scene.objects]
    for k, o in enumerate(scene.objects, start=1):
        x0, y0, x1, y1 = o.bbox
        ys, xs = np.nonzero(scene.instance_map == k)
        assert (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1) == (x0, y0, x1, y1)


def test_real_frame_1_full_size_nyu40(nyu_frames):
    scene = load_frame_folder(nyu_frames / "0001")
    assert (scene.width, scene.height, scene.scene_id, scene.meta["frame"]) == (640, 480, "0001", 1)
    assert scene.intrinsics == NYU_RGB and scene.meta["crop_offset"] == [0, 0]
    assert scene.rgb.shape == (480, 640, 3) and scene.depth_m.dtype == np.float32
    labels = set(scene.labels)
    assert {"wall", "floor", "cabinet", "chair", "counter", "refridgerator", "ceiling"} <= labels
    assert all(o.depth_valid and o.pixels >= 64 for o in scene.objects)
    assert all(1.5 < o.centroid_m[2] < 4.0 for o in scene.objects)   # a kitchenette, 2-3.5 m away
    floor = [o for o in scene.objects if o.label == "floor"]
    ceiling = [o for o in scene.objects if o.label == "ceiling"]
    assert min(o.centroid_m[1] for o in floor) > max(o.centroid_m[1] for o in ceiling) + 1.5  # y points down
    _check_consistent(scene)


def test_real_frame_1407_is_the_gupta_crop(nyu_frames):
    scene = load_frame_folder(nyu_frames / "1407")
    assert (scene.width, scene.height) == (560, 425)
    assert scene.meta["crop_offset"] == [40, 45] and scene.meta["label_set"] == "nyu13"
    assert scene.intrinsics.cx == pytest.approx(NYU_RGB.cx - 40) and scene.intrinsics.cy == pytest.approx(NYU_RGB.cy - 45)
    full = cv2.imread(str(nyu_frames / "1407" / "label13.png"), cv2.IMREAD_UNCHANGED)
    assert np.array_equal(scene.instance_map > 0, components_mask(full[45:470, 40:600]))
    assert {"chair", "table", "floor", "wall"} <= set(scene.labels)
    table = max((o for o in scene.objects if o.label == "table"), key=lambda o: o.pixels)
    assert 2.0 < table.centroid_m[2] < 3.5 and abs(table.centroid_m[0]) < 0.6
    _check_consistent(scene)


def components_mask(labels):
    instance_map, _, _, _ = components_per_class(labels)
    return instance_map > 0


def test_raw_depth_has_holes_but_centroids_survive(nyu_frames):
    raw = load_frame_folder(nyu_frames / "0001", depth="raw")
    filled = load_frame_folder(nyu_frames / "0001")
    assert (raw.depth_m == 0).any() and raw.meta["depth"] == "raw"
    assert [o.label for o in raw.objects] == [o.label for o in filled.objects]
    big = [(r, f) for r, f in zip(raw.objects, filled.objects) if f.pixels > 5000]
    for r, f in big:
        assert r.depth_valid   # holes move x/y to the measured part (the fridge's top is missing) …
        assert abs(r.centroid_m[2] - f.centroid_m[2]) < 0.3   # … but the distance roughly agrees


def test_a_folder_of_frames_and_frame_selection(nyu_frames):
    scenes = list(load_scenes(nyu_frames))
    assert [s.scene_id for s in scenes] == ["0001", "1407"]
    assert [s.scene_id for s in load_scenes(nyu_frames, frames="1407")] == ["1407"]
    with pytest.raises(UserError, match="None of the frames"):
        load_scenes(nyu_frames, frames="5-6")


def _write_frame(folder, *, labels, depth_mm=None, rgb=None, sidecar=None, label_name="labels.png"):
    folder.mkdir(parents=True, exist_ok=True)
    h, w = labels.shape[:2]
    rgb = np.full((h, w, 3), 120, np.uint8) if rgb is None else rgb
    cv2.imwrite(str(folder / "rgb.png"), rgb)
    depth_mm = np.full((h, w), 2000, np.uint16) if depth_mm is None else depth_mm
    cv2.imwrite(str(folder / "depth.png"), depth_mm)
    cv2.imwrite(str(folder / label_name), labels)
    if sidecar is not None:
        (folder / "frame.json").write_text(json.dumps(sidecar))
    return folder


def test_own_frame_with_sidecar_894_classes_and_components(tmp_path):
    names = tmp_path / "names.txt"
    names.write_text("\n".join(f"class{k}" for k in range(1, 300)) + "\nknife\n")   # id 300 = knife
    labels = np.zeros((40, 50), np.uint16)
    labels[2:10, 2:12] = 300          # two knives: separate components of one class
    labels[20:30, 30:45] = 300
    labels[35, 0] = 300               # a speck
    labels[12:18, 2:40] = 5
    depth = np.full((40, 50), 1500, np.uint16)
    depth[20:30, 30:45] = 0           # the second knife has no depth
    side = {"depth": "depth.png", "depth_scale_m": 0.001, "intrinsics": {"fx": 50.0, "fy": 50.0, "cx": 25.0, "cy": 20.0},
            "scene_id": "mine", "frame": 7, "min_area": 4, "scene_type": "kitchen"}
    folder = _write_frame(tmp_path / "f", labels=labels, depth_mm=depth, sidecar=side)
    scene = load_frame_folder(folder, classes=names)
    assert scene.scene_id == "mine" and scene.meta["frame"] == 7 and scene.meta["scene_type"] == "kitchen"
    assert scene.labels == ["class5", "knife", "knife"]
    first, second = scene.objects[1:]
    assert first.bbox == (2, 2, 12, 10) and first.depth_valid and first.centroid_m[2] == pytest.approx(1.5)
    assert second.bbox == (30, 20, 45, 30) and not second.depth_valid and second.centroid_m is None
    assert scene.instance_map[35, 0] == 0   # the speck stays background
    assert [s.scene_id for s in load_scenes(tmp_path, frames=[7], classes=names)] == ["mine"]


def test_sidecar_crop_offset_crops_bigger_labels_and_shifts_intrinsics(tmp_path):
    labels = np.zeros((30, 40), np.uint8)
    labels[10:20, 10:20] = 2
    folder = tmp_path / "f"
    _write_frame(folder, labels=labels, sidecar={"depth_scale_m": 0.001, "crop_offset": [5, 8]}, label_name="label40.png")
    cv2.imwrite(str(folder / "rgb.png"), np.zeros((20, 30, 3), np.uint8))
    cv2.imwrite(str(folder / "depth.png"), np.full((20, 30), 1000, np.uint16))
    scene = load_frame_folder(folder)
    assert (scene.width, scene.height) == (30, 20)
    assert scene.intrinsics.cx == pytest.approx(NYU_RGB.cx - 5) and scene.intrinsics.cy == pytest.approx(NYU_RGB.cy - 8)
    assert scene.labels == ["floor"] and scene.objects[0].bbox == (5, 2, 15, 12)


def test_empty_label_image_gives_an_empty_scene(tmp_path):
    folder = _write_frame(tmp_path / "f", labels=np.zeros((8, 8), np.uint8), label_name="label13.png",
                          sidecar={"depth_scale_m": 0.001})
    scene = load_frame_folder(folder)
    assert scene.objects == [] and not scene.instance_map.any()


@pytest.mark.parametrize("case, match", [
    ("no_classes", "pass --classes"),
    ("colour_label", "colour image"),
    ("size_mismatch", "image sizes differ"),
    ("no_scale", "depth scale"),
    ("unknown_key", "unknown key"),
    ("id_beyond_table", "class id 41"),
    ("label_size", "give crop_offset"),
    ("bad_intrinsics", "intrinsics must give"),
    ("bad_offset", "crop_offset must be"),
    ("bad_scale", "positive number"),
    ("no_raw", "no raw depth"),
])
def test_bad_frame_folders_are_refused_in_one_sentence(tmp_path, case, match):
    folder = tmp_path / "f"
    labels = np.ones((10, 12), np.uint8)
    if case == "no_classes":
        _write_frame(folder, labels=labels, sidecar={"depth_scale_m": 0.001})
    elif case == "colour_label":
        _write_frame(folder, labels=np.dstack([labels, labels * 2, labels]), label_name="label40.png",
                     sidecar={"depth_scale_m": 0.001})
    elif case == "size_mismatch":
        _write_frame(folder, labels=labels, label_name="label40.png", depth_mm=np.ones((9, 12), np.uint16),
                     sidecar={"depth_scale_m": 0.001})
    elif case == "no_scale":
        _write_frame(folder, labels=labels, label_name="label40.png")
    elif case == "unknown_key":
        _write_frame(folder, labels=labels, label_name="label40.png", sidecar={"depth_scale": 0.001})
    elif case == "id_beyond_table":
        _write_frame(folder, labels=labels * 41, label_name="label40.png", sidecar={"depth_scale_m": 0.001})
    elif case == "label_size":
        _write_frame(folder, labels=np.ones((11, 12), np.uint8), label_name="label40.png",
                     sidecar={"depth_scale_m": 0.001})
        cv2.imwrite(str(folder / "rgb.png"), np.zeros((10, 12, 3), np.uint8))
        cv2.imwrite(str(folder / "depth.png"), np.ones((10, 12), np.uint16))
    elif case == "bad_intrinsics":
        _write_frame(folder, labels=labels, label_name="label40.png", sidecar={"depth_scale_m": 0.001, "intrinsics": {"fx": 1}})
    elif case == "bad_offset":
        _write_frame(folder, labels=labels, label_name="label40.png", sidecar={"depth_scale_m": 0.001, "crop_offset": [1.5, 2]})
    elif case == "bad_scale":
        _write_frame(folder, labels=labels, label_name="label40.png", sidecar={"depth_scale_m": "mm"})
    elif case == "no_raw":
        _write_frame(folder, labels=labels, label_name="label40.png", sidecar={"depth_scale_m": 0.001})
    with pytest.raises(UserError, match=match) as err:
        load_frame_folder(folder, depth="raw" if case == "no_raw" else "filled")
    assert "\n" not in str(err.value)


def test_depth_scale_is_read_from_the_file_name(tmp_path):
    folder = _write_frame(tmp_path / "f", labels=np.full((10, 10), 2, np.uint8), label_name="label40.png")
    (folder / "depth.png").rename(folder / "depth_u16_1e-4m.png")
    cv2.imwrite(str(folder / "depth_u16_1e-4m.png"), np.full((10, 10), 25000, np.uint16))
    scene = load_frame_folder(folder)
    assert scene.depth_m[0, 0] == pytest.approx(2.5) and scene.objects[0].centroid_m[2] == pytest.approx(2.5)
