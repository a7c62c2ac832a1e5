"""Bounds and non-finite input in scene sources (issue 17): one sentence, documented limits, and a
warning when no object has a valid depth."""
from __future__ import annotations

import json
import os
import resource
import sys
import tempfile
import time
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest

from estimator.scene import NoDepthWarning
from estimator.scene_json import MAX_OBJECTS, iter_scene_json
from estimator.sources import MAX_FRAME, load_scenes, parse_frames
from evaluation.annotations import read_annotations
from warehouse.errors import UserError

INTR = {"fx": 100.0, "fy": 100.0, "cx": 20.0, "cy": 15.0}
NAN, INF = float("nan"), float("inf")


def scene(**changes):
    base = {"scene_id": "s", "width": 40, "height": 30, "intrinsics": dict(INTR),
            "objects": [{"id": 1, "label": "stove", "bbox": [2, 2, 10, 10], "centroid_m": [0.0, 0.0, 1.0]}]}
    for key, value in changes.items():
        if key.startswith("o_"):
            base["objects"][0][key[2:]] = value
        elif key.startswith("i_"):
            base["intrinsics"][key[2:]] = value
        else:
            base[key] = value
    return base


def load(tmp_path, spec):
    path = tmp_path / "scenes.json"
    path.write_text(json.dumps({"scenes": [spec]}))     # NaN / Infinity as Python's json writes them
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NoDepthWarning)
        return list(iter_scene_json(path))


@pytest.mark.parametrize("changes, match", [
    ({"o_bbox": [NAN, 0, 5, 5]}, "bbox must be a finite number"),
    ({"o_bbox": [0, 0, INF, 5]}, "bbox must be a finite number"),
    ({"width": NAN}, "width must be a finite number"),
    ({"width": 1e9}, "width must be a whole number of pixels from 1 to"),
    ({"height": 2.5}, "height must be a whole number"),
    ({"width": 16000, "height": 16000}, "more than the 16,777,216 pixels"),
    ({"o_id": [1, 2]}, "has id \\[1, 2\\]; an id must be an integer or a non-empty string"),
    ({"o_id": None}, "an id must be an integer"),
    ({"o_score": INF}, "score must be a finite number"),
    ({"o_centroid_m": [0.0, NAN, 1.0]}, "centroid_m must be a finite number"),
    ({"i_fx": NAN}, "fx must be a finite number"),
    ({"depth_png": "d.png", "depth_scale_m": NAN}, "depth_scale_m must be a finite number"),
    ({"depth_png": "d.png", "depth_scale_m": 0}, "depth_scale_m must be positive"),
])
def test_non_finite_and_out_of_range_scene_json_is_one_sentence(tmp_path, changes, match):
    cv2.imwrite(str(tmp_path / "d.png"), np.full((30, 40), 1000, np.uint16))
    with pytest.raises(UserError, match=match) as err:
        load(tmp_path, scene(**changes))
    assert "\n" not in str(err.value)


def big_scene(n: int) -> dict:
    labels = ["stove", "towel", "knife", "counter", "rug"]
    objects = [{"id": i, "label": labels[i % 5], "bbox": [i % 600, (i // 600) * 10, i % 600 + 30, (i // 600) * 10 + 30],
                "centroid_m": [i % 37 * 0.1, i % 11 * 0.1, 2.0]} for i in range(n)]
    return scene(width=640, height=480, objects=objects)


def limit_figures(folder: Path, n: int = MAX_OBJECTS) -> dict:
    """Load and score one 640×480 scene of ``n`` objects: seconds and peak memory."""
    from estimator.scoring import Scorer
    from evaluation_fakes import FAKE_REPORTS, publish_fake_prior
    from priors.store import PriorStore

    publish_fake_prior(folder / "priors", FAKE_REPORTS)
    prior = PriorStore(folder / "priors").load("latest")
    start = time.perf_counter()
    [s] = load(folder, big_scene(n))
    loaded = time.perf_counter()
    result = Scorer(prior).score(s)
    done = time.perf_counter()
    return {"objects": len(result.objects), "load_s": round(loaded - start, 2), "score_s": round(done - loaded, 2),
            "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)}


def test_object_limit_is_stated_and_a_scene_at_the_limit_is_scored(tmp_path):
    with pytest.raises(UserError, match=f"{MAX_OBJECTS + 1:,} objects, more than the {MAX_OBJECTS:,}"):
        load(tmp_path, big_scene(MAX_OBJECTS + 1))
    figures = limit_figures(tmp_path)
    assert figures["objects"] == MAX_OBJECTS and figures["load_s"] < 10 and figures["score_s"] < 60


def test_a_frame_folder_with_too_many_components_is_one_sentence(tmp_path):
    labels = np.zeros((80, 80), np.uint8)
    labels[::2, ::2] = 11                                   # 1,600 one-pixel specks
    folder = tmp_path / "f"
    folder.mkdir()
    cv2.imwrite(str(folder / "label40.png"), labels)
    (folder / "frame.json").write_text(json.dumps({"min_area": 1}))
    with pytest.raises(UserError, match="1,600 objects .* raise min_area"):
        list(load_scenes(folder))


def test_no_valid_depth_warns(tmp_path):
    spec = scene()
    del spec["objects"][0]["centroid_m"]
    path = tmp_path / "scenes.json"
    path.write_text(json.dumps({"scenes": [spec]}))
    with pytest.warns(NoDepthWarning, match="no object has a valid depth"):
        list(iter_scene_json(path))
    path.write_text(json.dumps({"scenes": [scene()]}))
    with warnings.catch_warnings():
        warnings.simplefilter("error", NoDepthWarning)
        list(iter_scene_json(path))              # a centroid given: no warning


def _frame(folder, sidecar=None, depth=True):
    folder.mkdir(parents=True)
    labels = np.zeros((30, 40), np.uint8)
    labels[5:20, 5:20] = 11
    cv2.imwrite(str(folder / "label40.png"), labels)
    if depth:
        cv2.imwrite(str(folder / "depth_mm.png"), np.full((30, 40), 2000, np.uint16))
    if sidecar is not None:
        (folder / "frame.json").write_text(json.dumps(sidecar))
    return folder


@pytest.mark.parametrize("sidecar, match", [
    ({"frame": "abc"}, "frame must be a 1-based NYU frame number, not 'abc'"),
    ({"depth_scale_m": NAN}, "depth_scale_m .* must be a positive number"),
    ({"intrinsics": {"fx": "nan", "fy": 1, "cx": 1, "cy": 1}}, "intrinsics must be finite numbers"),
    ({"min_area": "abc"}, "min_area must be a non-negative whole number"),
])
def test_bad_frame_json_is_one_sentence(tmp_path, sidecar, match):
    folder = _frame(tmp_path / "f", sidecar)
    with pytest.raises(UserError, match=match):
        list(load_scenes(folder))


def test_a_frame_folder_without_depth_warns(tmp_path):
    with pytest.warns(NoDepthWarning, match="no object has a valid depth"):
        [s] = list(load_scenes(_frame(tmp_path / "f", depth=False)))
    assert s.objects and not any(o.depth_valid for o in s.objects)


def test_frame_selection_is_bounded(tmp_path):
    start = time.perf_counter()
    with pytest.raises(UserError, match=f"above {MAX_FRAME:,}"):
        parse_frames("1-99999999999")
    with pytest.raises(UserError, match="above"):
        parse_frames([1, 10**12])
    assert time.perf_counter() - start < 1
    assert parse_frames("1-3,7") == [1, 2, 3, 7]


def test_a_symlink_loop_as_source_is_one_sentence(tmp_path):
    os.symlink(tmp_path / "b", tmp_path / "a")
    os.symlink(tmp_path / "a", tmp_path / "b")
    with pytest.raises(UserError, match="symbolic link that leads nowhere"):
        load_scenes(tmp_path / "a")


def test_an_annotation_point_far_out_is_one_sentence(tmp_path):
    path = tmp_path / "a.jsonl"
    path.write_text(json.dumps({"scene_id": "s", "annotator": "a", "risk": True, "type": "cut",
                                "regions": [[[0, 0], [10**30, 0], [5, 5]]]}) + "\n")
    with pytest.raises(UserError, match="beyond 1,000,000 pixels"):
        read_annotations(path, ("cut", "fire", "fall"))


if __name__ == "__main__":     # python tests/test_scenes_limits.py [N]: the figures of docs/scenes.md
    sys.path.insert(0, str(Path(__file__).parent))
    print(json.dumps(limit_figures(Path(tempfile.mkdtemp()), int(sys.argv[1]) if len(sys.argv) > 1 else MAX_OBJECTS)))
