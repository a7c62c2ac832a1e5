"""``homerisk detect`` and ``homerisk score --detector``: a user's ONNX model, the shipped default, lineage, refusals."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from flows.cli import cli
from perception_fakes import constant_model, yolov5_rows
from test_estimator_cli import publish_kitchen


@pytest.fixture
def robot(tmp_path):
    """A robot's frame (RGB + depth, no labels) and a 64×64 YOLOv5-layout model that sees an oven and a person."""
    frame = tmp_path / "frames" / "0001"
    frame.mkdir(parents=True)
    cv2.imwrite(str(frame / "rgb.png"), np.full((48, 64, 3), 90, np.uint8))
    depth = np.full((48, 64), 3000, np.uint16)
    depth[10:40, 8:30] = 1500
    depth[12:30, 40:56] = 1600
    cv2.imwrite(str(frame / "depth_u16_mm.png"), depth)
    # 64×48 → 64×64: scale 1, 8 px of padding on top
    rows = [(19, 33, 22, 30, 0.9, 1, 0.9), (48, 29, 16, 18, 0.8, 0, 0.9), (48, 29, 16, 18, 0.6, 2, 0.9)]
    model = constant_model(tmp_path / "my.onnx", {"output0": yolov5_rows(rows, 3)})
    classes = tmp_path / "classes.txt"
    classes.write_text("towel\noven\nperson\n")
    return tmp_path / "frames", model, classes


def run(*args):
    return CliRunner().invoke(cli, [*map(str, args)])


def test_detect_with_a_users_model_writes_scene_json_and_lists_what_it_could_not_map(robot, home, tmp_path):
    frames, model, classes = robot
    out = tmp_path / "scenes.json"
    res = run("detect", frames, "--model", model, "--classes", classes, "--out", out, "--home", home, "--json")
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout)
    assert summary["scenes"] == 1 and summary["objects"] == 2
    assert summary["unmapped"] == {"person": 1} and summary["fates"] == {"object": 2, "unmapped": 1}
    assert summary["model"]["name"] == "my.onnx" and len(summary["model"]["sha256"]) == 64
    doc = json.loads(out.read_text())
    objects = doc["scenes"][0]["objects"]
    assert [(o["label"], o["detector_class"]) for o in objects] == [("stove", "oven"), ("towel", "towel")]
    assert objects[0]["centroid_m"][2] == pytest.approx(1.5) and (tmp_path / objects[0]["mask_png"]).is_file()
    human = run("detect", frames, "--model", model, "--classes", classes, "--out", out, "--home", home)
    assert human.exit_code == 0 and "unmapped classes (no prior object): person ×1" in human.output


def test_score_with_a_detector_records_its_lineage_in_the_run(robot, home):
    frames, model, classes = robot
    publish_kitchen(home / "priors")
    res = run("score", frames, "--detector", model, "--detector-classes", classes, "--detector-threshold", "0.3",
              "--mode", "damped", "--home", home, "--json")
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    meta = json.loads((home / "scores" / out["run"] / "run.json").read_text())
    lineage = meta["detector"]
    assert {"name", "sha256", "classes_sha256", "threshold", "input_size"} <= set(lineage)
    assert lineage["threshold"] == 0.3 and lineage["input_size"] == [64, 64] and lineage["unmapped"] == {"person": 1}
    assert meta["source"] == lineage["scenes_json"]          # reports and costmaps re-read the detected scenes
    objects = pq.read_table(home / "scores" / out["run"] / "objects.parquet").to_pandas()
    assert sorted(objects["label"].unique()) == ["stove", "towel"]
    # the report shows each scene's detections beside its maps
    from reports.build import write_report

    index = write_report(home / "priors", "v-kitchen", home / "reports", run_dir=home / "scores" / out["run"])
    html, md = index.read_text(), index.with_name("index.md").read_text()
    assert "Detections</b> by my.onnx" in html and "<td>person</td><td>—</td>" in html
    assert "| oven | stove | 0.81 | 8, 10, 30, 40 | object |" in md


def test_detector_mistakes_are_one_sentence(robot, home, tmp_path):
    frames, model, classes = robot
    short = tmp_path / "two.txt"
    short.write_text("towel\noven\n")
    for args, message in (
        (["detect", "--home", home], "needs a SOURCE"),
        (["detect", frames, "--model", model, "--home", home], "no class names in its metadata"),
        (["detect", frames, "--model", model, "--classes", short, "--home", home], "class names"),
        (["detect", frames, "--model", classes, "--home", home], "not an ONNX model"),
        (["detect", frames, "--model", "yolov99", "--home", home], "neither a model name"),
        (["detect", tmp_path / "nowhere", "--model", model, "--home", home], "does not exist"),
        (["detect", frames, "--model", model, "--classes", classes, "--input-size", "9x9", "--home", home], "WIDTHxHEIGHT"),
        (["score", frames, "--input-size", "416x416", "--home", home], "need --detector"),
    ):
        res = run(*args)
        assert res.exit_code != 0, args
        assert message in res.output and "Traceback" not in res.output, (args, res.output)


def test_detect_list_names_the_default_model_its_classes_licence_and_hash(home):
    res = run("detect", "--list", "--home", home, "--json")
    assert res.exit_code == 0, res.output
    default = next(m for m in json.loads(res.stdout)["models"] if m["default"])
    assert default["installed"], "the default model's package is missing: make test installs it"
    assert default["name"] == "yolov3-tiny-coco" and len(default["classes"]) == 80 and "oven" in default["classes"]
    assert "public domain" in default["licence"] and len(default["sha256"]) == 64


def test_the_default_model_finds_the_stove_the_labels_call_cabinet(nyu_frames, home):
    """NYU frame 0001 (a kitchenette): people mark the stove at x 410–510, y 285–475; NYU-40 says cabinet."""
    res = run("detect", nyu_frames / "0001", "--model", "default", "--home", home, "--json")
    assert res.exit_code == 0, res.output
    doc = json.loads(open(json.loads(res.stdout)["path"]).read())
    objects = {o["label"]: o for o in doc["scenes"][0]["objects"] if o["origin"] == "detector"}
    assert {"stove", "microwave"} <= set(objects)
    x0, y0, x1, y1 = objects["stove"]["bbox"]
    overlap = max(0, min(x1, 510) - max(x0, 410)) * max(0, min(y1, 475) - max(y0, 285))
    assert overlap >= 0.5 * (100 * 190)
    chairs = [d for d in doc["scenes"][0]["detections"] if d["detector_class"] == "chair"]
    assert chairs and all(d["fate"] == "merged" for d in chairs)   # the labelled chair is not doubled
