"""Property (issue 17): any scene JSON and any frame folder gives a complete run or one sentence
(a UserError without a line break), never another exception."""
from __future__ import annotations

import json
import os
import shutil
import tempfile
import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from estimator.runs import read_run, write_run
from estimator.scene import NoDepthWarning
from estimator.scoring import Scorer
from estimator.sources import load_scenes
from evaluation_fakes import FAKE_REPORTS, publish_fake_prior
from priors.store import PriorStore
from warehouse.errors import UserError

EXAMPLES = int(os.environ.get("HOMERISK_PROPERTY_EXAMPLES", "60"))   # more: HOMERISK_PROPERTY_EXAMPLES=400
SETTINGS = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                        HealthCheck.function_scoped_fixture])
numbers = st.one_of(st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0, 1, 2, 40, 30, 1e9, -1, 0.5]))
scalars = st.one_of(st.none(), st.booleans(), numbers, st.text(max_size=5))
junk = st.recursive(scalars, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                     st.dictionaries(st.text(max_size=4), inner, max_size=3)), max_leaves=6)


def maybe(strategy):
    """Mostly a value of the right kind, sometimes anything at all."""
    return st.one_of(strategy, strategy, strategy, strategy, junk)


box = st.lists(numbers, min_size=4, max_size=4)
objects = st.fixed_dictionaries(
    {"label": maybe(st.sampled_from(["stove", "towel", "knife", "sofa", " "]))},
    optional={"id": maybe(st.integers(0, 5)), "score": maybe(numbers), "bbox": maybe(box),
              "centroid_m": maybe(st.lists(numbers, min_size=3, max_size=3)),
              "mask_png": maybe(st.sampled_from(["m.png", "missing.png"]))})
scenes = st.fixed_dictionaries(
    {"objects": maybe(st.lists(maybe(objects), max_size=4)), "width": maybe(st.sampled_from([40, 40, 0, 39.5, 1e9])),
     "height": maybe(st.sampled_from([30, 30, -3, 1e9]))},
    optional={"scene_id": maybe(st.text(min_size=1, max_size=6)),
              "intrinsics": maybe(st.fixed_dictionaries({"fx": numbers, "fy": numbers, "cx": numbers, "cy": numbers})),
              "depth_png": maybe(st.sampled_from(["d.png", "rgb.png", "missing.png"])),
              "depth_scale_m": maybe(numbers), "rgb_png": maybe(st.sampled_from(["rgb.png", "d.png"]))})


@pytest.fixture(scope="module")
def scorer(tmp_path_factory):
    priors = tmp_path_factory.mktemp("priors")
    publish_fake_prior(priors, FAKE_REPORTS)
    return Scorer(PriorStore(priors).load("latest"))


def run_or_one_sentence(source, scorer: Scorer) -> str:
    """``"run"`` (a complete run was written) or ``"sentence"`` (one refused in one sentence)."""
    scores = Path(tempfile.mkdtemp(prefix="homerisk-prop-"))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NoDepthWarning)
            path = write_run(scores, (scorer.score(s) for s in load_scenes(source)),
                             prior_version=scorer.prior.version, params={}, source=str(source))
        run = read_run(path)
        assert run.meta["scenes"] == len(run.meta["scene_ids"])
        for sid in run.meta["scene_ids"]:
            assert run.heatmaps(sid)
        return "run"
    except UserError as err:
        assert str(err) and "\n" not in str(err), str(err)
        return "sentence"
    finally:
        shutil.rmtree(scores, ignore_errors=True)


def _images(folder: Path) -> None:
    cv2.imwrite(str(folder / "d.png"), np.full((30, 40), 1500, np.uint16))
    cv2.imwrite(str(folder / "rgb.png"), np.full((30, 40, 3), 90, np.uint8))
    mask = np.zeros((30, 40), np.uint8)
    mask[3:12, 4:20] = 255
    cv2.imwrite(str(folder / "m.png"), mask)


#: Inputs that are plainly valid: each must give a run (a loader that refused everything would pass otherwise).
VALID_SCENES = [{"scene_id": "s1", "width": 40, "height": 30, "depth_png": "d.png", "depth_scale_m": 0.001,
                 "intrinsics": {"fx": 50, "fy": 50, "cx": 20, "cy": 15},
                 "objects": [{"id": 1, "label": "stove", "bbox": [2, 2, 20, 20], "mask_png": "m.png"},
                             {"id": 2, "label": "towel", "bbox": [22, 3, 30, 25], "centroid_m": [0.2, 0.0, 1.5]}]}]


@SETTINGS
@given(spec=st.one_of(st.lists(maybe(scenes), max_size=3), st.lists(scenes, min_size=1, max_size=3), junk),
       valid=st.just(False))
@example(spec=VALID_SCENES, valid=True)
def test_any_scene_json_gives_a_run_or_one_sentence(tmp_path, scorer, spec, valid):
    folder = Path(tempfile.mkdtemp(dir=tmp_path))
    _images(folder)
    path = folder / "scenes.json"
    path.write_text(json.dumps({"scenes": spec} if isinstance(spec, list) else spec))
    outcome = run_or_one_sentence(path, scorer)
    assert outcome == "run" or not valid


sidecars = st.fixed_dictionaries({}, optional={
    "frame": maybe(st.integers(-2, 3000)), "depth_scale_m": maybe(numbers), "min_area": maybe(st.integers(-1, 500)),
    "intrinsics": maybe(st.fixed_dictionaries({"fx": numbers, "fy": numbers, "cx": numbers, "cy": numbers})),
    "crop_offset": maybe(st.lists(st.integers(-1, 50), min_size=2, max_size=2)),
    "label_set": maybe(st.sampled_from(["nyu40", "nyu13", "nyu894", "names.txt"])), "scene_id": maybe(st.text(max_size=4)),
    "depth": maybe(st.sampled_from(["d.png", "missing.png"])), "labels": maybe(st.sampled_from(["label40.png", "nope.png"]))})


@SETTINGS
@given(labels=st.lists(st.integers(0, 45), min_size=1, max_size=6), size=st.sampled_from([(30, 40), (8, 8), (1, 1)]),
       depth=st.sampled_from(["none", "mm", "zero"]), sidecar=st.one_of(st.none(), sidecars, junk), valid=st.just(False))
@example(labels=[0, 11, 11, 21], size=(30, 40), depth="mm", sidecar=None, valid=True)   # plainly valid: must give a run
def test_any_frame_folder_gives_a_run_or_one_sentence(tmp_path, scorer, labels, size, depth, sidecar, valid):
    folder = Path(tempfile.mkdtemp(dir=tmp_path))
    h, w = size
    image = np.array(labels, np.uint8)[np.arange(h * w) % len(labels)].reshape(h, w)
    cv2.imwrite(str(folder / "label40.png"), image)
    if depth != "none":
        cv2.imwrite(str(folder / ("depth_mm.png" if depth == "mm" else "d.png")),
                    np.full((h, w), 2000 if depth == "mm" else 0, np.uint16))
    if sidecar is not None:
        (folder / "frame.json").write_text(json.dumps(sidecar))
    outcome = run_or_one_sentence(folder, scorer)
    assert outcome == "run" or not valid
