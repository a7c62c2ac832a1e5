"""``homerisk export costmap``: a run scored from a frame folder, exported through the CLI."""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
import yaml
from click.testing import CliRunner

from estimator.runs import write_run
from estimator.scoring import Scorer
from estimator.sources import load_scenes
from estimator_fakes import FakePrior
from flows.cli import cli
from navigation.export import export_run
from navigation_scenes import box_scene
from warehouse.errors import UserError

PRIOR = FakePrior({"table": {"cut": 0.2, "fire": 0.1, "fall": 0.7}, "floor": {"cut": 0.0, "fire": 0.0, "fall": 0.3}})


def write_frame(folder, scene):
    """The generated frame as a frame folder (NYU-40 labels: the box is a table, id 7; floor 2)."""
    folder.mkdir(parents=True)
    cv2.imwrite(str(folder / "rgb.png"), scene.rgb)
    cv2.imwrite(str(folder / "depth_u16_1e-4m.png"), np.rint(scene.depth_m * 1e4).astype(np.uint16))
    labels = np.choose(scene.instance_map, [0, 7, 2]).astype(np.uint8)
    cv2.imwrite(str(folder / "label40.png"), labels)
    (folder / "frame.json").write_text(json.dumps({"frame": 1}))
    return folder


@pytest.fixture
def run_home(home, tmp_path):
    source = write_frame(tmp_path / "frames" / "0001", box_scene(hole=False))
    scorer = Scorer(PRIOR, modes=("damped", "paper"), threshold=0.45)
    results = [scorer.score(s) for s in load_scenes(source)]
    run_dir = write_run(home / "scores", results, prior_version="v-test", params=scorer.params, source=str(source))
    return home, run_dir


def test_export_writes_masks_for_each_type_and_prints_one_json_object(run_home, tmp_path):
    home, run_dir = run_home
    out = tmp_path / "masks"
    res = CliRunner().invoke(cli, ["export", "costmap", "--run", "latest", "--types", "fall,cut", "--mode", "paper",
                                   "--resolution", "0.1", "--out", str(out), "--home", str(home), "--json"])
    assert res.exit_code == 0, res.output
    got = json.loads(res.stdout)
    assert got["run"] == run_dir.name and got["mode"] == "paper" and got["types"] == ["fall", "cut"]
    (scene,) = got["scenes"]
    assert scene["scene_id"] == "0001" and scene["plane"]["source"] == "floor-label"
    assert scene["plane"]["camera_height_m"] == pytest.approx(1.3, abs=0.01) and scene["keepout_threshold"] == 0.45
    names = {f["path"].rsplit("/", 1)[1] for f in got["files"]}
    assert names == {f"0001_{t}_{kind}" for t in ("fall", "cut") for kind in
                     ("speed.png", "speed.yaml", "keepout.pgm", "keepout.yaml")} | {"costmap.npz", "preview.png"}
    meta = yaml.safe_load((out / "0001" / "0001_fall_keepout.yaml").read_text())
    assert meta["resolution"] == 0.1 and meta["mode"] == "trinary" and meta["image"] == "0001_fall_keepout.pgm"
    assert json.loads((out / "export.json").read_text())["files"] == got["files"]
    keepout = cv2.imread(str(out / "0001" / "0001_fall_keepout.pgm"), cv2.IMREAD_UNCHANGED)
    assert set(np.unique(keepout)) <= {0, 205, 254} and (keepout == 0).any()   # the table and floor reach 0.45
    res = CliRunner().invoke(cli, ["export", "costmap", "--run", run_dir.name, "--home", str(home)])
    assert res.exit_code == 0 and "floor from floor-label" in res.stdout
    assert (run_dir / "costmap" / "0001" / "0001_cut_speed.png").is_file()   # default: into the run


def test_bad_inputs_are_one_sentence_and_write_nothing(run_home, tmp_path):
    home, run_dir = run_home
    out = tmp_path / "masks"
    runner = CliRunner()
    for args, message in ((["--run", "nope"], "Run 'nope' was found neither"),
                          (["--run", "latest", "--resolution", "0"], "--resolution 0 must be a positive"),
                          (["--run", "latest", "--resolution", "-1"], "--resolution -1"),
                          (["--run", "latest", "--types", "fire,burn"], "--types burn was not scored"),
                          (["--run", "latest", "--scene", "0002"], "Scene '0002' is not in run"),
                          (["--run", "latest", "--mode", "jacobi"], "has no mode 'jacobi'"),
                          (["--run", "latest", "--camera-height", "1.2"], "go together")):
        res = runner.invoke(cli, ["export", "costmap", *args, "--out", str(out), "--home", str(home)])
        assert res.exit_code == 1, (args, res.output)
        assert message in res.stderr and "Traceback" not in res.output and res.stderr.count("\n") == 1
    assert not out.exists()


def test_no_depth_and_no_floor_without_camera_height_write_nothing(home, tmp_path):
    scene = box_scene(floor_label=None, hole=False)
    scene.depth_m = np.full_like(scene.depth_m, 2.0)            # a wall facing the camera
    source = write_frame(tmp_path / "frames" / "0001", scene)
    (source / "label40.png").unlink()
    cv2.imwrite(str(source / "label40.png"), np.where(scene.instance_map == 1, 7, 0).astype(np.uint8))
    results = [Scorer(PRIOR, modes=("damped",)).score(s) for s in load_scenes(source)]
    run_dir = write_run(home / "scores", results, prior_version="v-test", params={}, source=str(source))
    with pytest.raises(UserError, match="shows no floor") as err:
        export_run(run_dir, tmp_path / "out")
    assert str(err.value).count(". ") == 0 and not (tmp_path / "out").exists()
    done = export_run(run_dir, tmp_path / "out2", camera_height=1.3, camera_pitch=15.0)
    assert done["scenes"][0]["plane"]["source"] == "camera-height"
    (source / "depth_u16_1e-4m.png").unlink()                   # the source lost its depth
    with pytest.raises(UserError, match="^Scene 0001 has no depth, so it has no floor to draw a map on.$"):
        export_run(run_dir, tmp_path / "out3")
    assert not (tmp_path / "out3").exists()


def test_report_shows_the_top_down_map_beside_the_heatmaps(run_home):
    from reports import charts
    from reports.run_section import run_content

    _, run_dir = run_home
    content, pictures = run_content(run_dir)
    (picture,) = [p for p in pictures if p.name == "scene_0001"]
    grid = cv2.imdecode(np.frombuffer(picture.data, np.uint8), cv2.IMREAD_COLOR)
    tile = charts.PANEL[1] + charts.TITLE_PX
    assert grid.shape[0] == 4 * tile + 30            # before, after ×2 modes, top-down; then the legend
    bottom = grid[3 * tile + charts.TITLE_PX:4 * tile, charts.PANEL[0] + 6:]   # the type columns' top-down row
    assert (bottom.std(axis=(0, 1)) > 10).all()       # a picture, not the empty "no floor map" tile
