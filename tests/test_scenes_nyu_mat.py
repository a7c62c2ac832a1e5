"""The NYU labeled .mat: writer → reader round trip, the exact layout, and refusals."""
from __future__ import annotations

import h5py
import numpy as np
import pytest

from estimator.geometry import NYU_RGB
from estimator.nyu_mat import LAYOUT_KEYS, LabeledFrame, NyuLabeledFile, objects_from_maps, write_labeled_mat
from estimator.sources import load_scenes
from warehouse.errors import UserError

H, W = 24, 32
NAMES = ["floor", "knife", "stove", "towel"]


def _frames(n=3):
    rng = np.random.default_rng(3)
    frames = []
    for k in range(n):
        labels = np.zeros((H, W), np.uint16)
        inst = np.zeros((H, W), np.uint8)
        labels[16:, :] = 1
        inst[16:, :] = 1
        labels[2:8, 2:10] = 2            # two knives: (2, 1) and (2, 2)
        inst[2:8, 2:6] = 1
        inst[2:8, 6:10] = 2
        labels[10:14, 20:30] = 3 + (k % 2)   # stove or towel
        inst[10:14, 20:30] = 1
        depth = np.full((H, W), 2.0 + k, np.float32)
        raw = depth.copy()
        raw[:, :4] = 0.0
        frames.append(LabeledFrame(rgb=rng.integers(0, 256, (H, W, 3), dtype=np.uint8), depth_m=depth,
                                   labels=labels, instances=inst, raw_depth_m=raw, scene=f"kitchen_{k:04d}",
                                   scene_type="kitchen", accel=(0.1 * k, 0.0, 0.0, 1.0)))
    return frames


@pytest.fixture
def mat(tmp_path):
    return write_labeled_mat(tmp_path / "small.mat", _frames(), NAMES)


def test_round_trip(mat):
    frames = _frames()
    with NyuLabeledFile(mat) as f:
        assert len(f) == 3 and f.names() == NAMES
        for number in (1, 2, 3):
            scene = f.frame(number)
            src = frames[number - 1]
            assert scene.scene_id == f"{number:04d}" and scene.meta["frame"] == number
            assert np.array_equal(scene.rgb, src.rgb) and np.array_equal(scene.depth_m, src.depth_m)
            assert scene.meta["scene"] == src.scene and scene.meta["scene_type"] == "kitchen"
            assert scene.meta["accel"] == pytest.approx(list(src.accel))
            assert scene.intrinsics == NYU_RGB
            # unique (label, instance) pairs in MATLAB unique-rows order, (0,0) dropped
            assert scene.labels == ["floor", "knife", "knife", ["stove", "towel"][(number - 1) % 2]]
            assert list(zip(scene.meta["class_ids"], scene.meta["instances"]))[:3] == [(1, 1), (2, 1), (2, 2)]
            assert [o.pixels for o in scene.objects] == [8 * W, 24, 24, 40]
            assert scene.objects[1].bbox == (2, 2, 6, 8) and scene.objects[2].bbox == (6, 2, 10, 8)
            assert all(o.depth_valid and o.centroid_m[2] == pytest.approx(2.0 + number - 1) for o in scene.objects)


def test_frames_are_one_based_and_raw_depth_is_selectable(mat):
    scenes = list(load_scenes(mat, frames="2-3"))
    assert [s.meta["frame"] for s in scenes] == [2, 3]
    raw = next(load_scenes(mat, frames=[1], depth="raw"))
    assert (raw.depth_m[:, :4] == 0).all() and raw.meta["depth"] == "raw"
    with pytest.raises(UserError, match="outside 1..3"):
        load_scenes(mat, frames="4")


def test_the_file_is_in_the_exact_layout(mat):
    head = mat.read_bytes()[:128]
    assert head.startswith(b"MATLAB 7.3 MAT-file") and head[124:128] == b"\x00\x02IM"
    with h5py.File(mat, "r") as f:
        assert f.userblock_size == 512
        assert sorted(f.keys()) == sorted(LAYOUT_KEYS)
        assert f["images"].shape == (3, 3, W, H) and f["images"].dtype == np.uint8
        assert f["depths"].shape == (3, W, H) and f["depths"].dtype == np.float32
        assert f["labels"].dtype == np.uint16 and f["instances"].dtype == np.uint8
        assert f["accelData"].shape == (4, 3) and f["names"].shape == (1, len(NAMES))
        assert f["names"].attrs["MATLAB_class"] == b"cell" and f["images"].attrs["MATLAB_class"] == b"uint8"
        assert f["depths"].attrs["MATLAB_class"] == b"single"
        char = f[f["names"][0][1]]
        assert char.parent.name == "/#refs#" and char.dtype == np.uint16 and char.shape == (5, 1)
        assert char.attrs["MATLAB_class"] == b"char" and char.attrs["MATLAB_int_decode"] == 2
        # the recipes of public loaders (LAYOUT.md) work on it
        assert "".join(chr(c[0]) for c in f[f["names"][0][2]]) == "stove"
        assert f[f["names"][0][3]][()].tobytes().decode("utf-16") == "towel"
        frame = _frames()[1]
        assert np.array_equal(f["images"][1].transpose(2, 1, 0), frame.rgb)
        assert np.array_equal(f["depths"][1].T, frame.depth_m) and np.array_equal(f["labels"][1].T, frame.labels)
        assert f["namesToIds"].attrs["MATLAB_class"] == b"containers.Map"


def test_objects_from_maps_drops_background():
    labels = np.array([[0, 0, 3], [3, 1, 1]], np.uint16)
    inst = np.array([[0, 2, 1], [2, 1, 1]], np.uint8)
    instance_map, label_ids, inst_ids = objects_from_maps(labels, inst)
    assert label_ids.tolist() == [1, 3, 3] and inst_ids.tolist() == [1, 1, 2]
    assert instance_map.tolist() == [[0, 0, 2], [3, 1, 1]]


def test_an_empty_frame_has_no_objects(tmp_path):
    fr = _frames(1)[0]
    fr.labels[:] = 0
    fr.instances[:] = 0
    path = write_labeled_mat(tmp_path / "e.mat", [fr], NAMES)
    (scene,) = load_scenes(path)
    assert scene.objects == [] and not scene.instance_map.any()


def _expect_refusal(path, match):
    with pytest.raises(UserError, match=match) as err:
        list(load_scenes(path))
    assert "\n" not in str(err.value)


def test_refuses_plain_hdf5_and_v5_files(tmp_path):
    plain = tmp_path / "plain.mat"
    with h5py.File(plain, "w") as f:
        f["images"] = np.zeros((1, 3, 4, 4), np.uint8)
    _expect_refusal(plain, "512-byte MATLAB 7.3 header")
    v5 = tmp_path / "v5.mat"
    from scipy.io import savemat
    savemat(v5, {"trainNdxs": np.arange(3)})
    _expect_refusal(v5, "MATLAB v5")
    text = tmp_path / "text.mat"
    text.write_text("hello")
    _expect_refusal(text, "MATLAB 7.3 header")


@pytest.mark.parametrize("change, match", [
    ("drop_labels", "lacks labels"),
    ("drop_refs", "lacks #refs#"),
    ("class_attr", "MATLAB_class"),
    ("dtype", "expected uint16"),
    ("depth_shape", "sizes do not match"),
    ("scenes_count", "sizes do not match"),
    ("images_channels", r"expected \(N, 3, W, H\)"),
])
def test_refuses_files_outside_the_layout(mat, change, match):
    with h5py.File(mat, "r+") as f:
        if change == "drop_labels":
            del f["labels"]
        elif change == "drop_refs":
            f.move("#refs#", "refs")
        elif change == "class_attr":
            f["depths"].attrs["MATLAB_class"] = np.bytes_(b"double")
        elif change == "dtype":
            data = f["labels"][()].astype(np.int32)
            del f["labels"]
            f["labels"] = data
            f["labels"].attrs["MATLAB_class"] = np.bytes_(b"uint16")
        elif change == "depth_shape":
            del f["depths"]
            f["depths"] = np.zeros((3, W, H - 1), np.float32)
            f["depths"].attrs["MATLAB_class"] = np.bytes_(b"single")
        elif change == "scenes_count":
            refs = f["scenes"][()][:, :2]
            del f["scenes"]
            f.create_dataset("scenes", data=refs, dtype=h5py.ref_dtype)
            f["scenes"].attrs["MATLAB_class"] = np.bytes_(b"cell")
        elif change == "images_channels":
            del f["images"]
            f["images"] = np.zeros((3, 4, W, H), np.uint8)
            f["images"].attrs["MATLAB_class"] = np.bytes_(b"uint8")
    _expect_refusal(mat, match)


def test_refuses_a_truncated_file(mat, tmp_path):
    data = mat.read_bytes()
    cut = tmp_path / "cut.mat"
    cut.write_bytes(data[: len(data) // 2])
    _expect_refusal(cut, "corrupt")


def test_refuses_labels_beyond_the_names(tmp_path):
    fr = _frames(1)[0]
    path = write_labeled_mat(tmp_path / "x.mat", [fr], NAMES)
    with h5py.File(path, "r+") as f:
        f["labels"][0, 0, 0] = 9
    _expect_refusal(path, "label 9 but names holds only 4")


def test_writer_refuses_mismatched_sizes(tmp_path):
    fr = _frames(1)[0]
    fr.depth_m = fr.depth_m[:-1]
    with pytest.raises(UserError, match="not all"):
        write_labeled_mat(tmp_path / "bad.mat", [fr], NAMES)
    with pytest.raises(UserError, match="only 1 names"):
        write_labeled_mat(tmp_path / "bad.mat", _frames(1), NAMES[:1])
    assert not (tmp_path / "bad.mat").exists()
