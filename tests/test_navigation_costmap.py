"""Navigation: floor plane, top-down grids, map_server files (decoded as map_server does)."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import yaml
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from estimator.scoring import Scorer
from estimator_fakes import FakePrior
from navigation.files import write_costmaps
from navigation.floor import plane_from_camera
from navigation.grid import costmap, floor_plane, map_axes, scene_costmap
from navigation_scenes import BOX, BOX_CENTRE, HEIGHT, PITCH, box_scene, hole_centre_on_floor, rays
from warehouse.errors import UserError

RISK = 0.8


def box_maps(scene, value=RISK):
    heat = np.where(scene.instance_map == 1, value, 0.0).astype(np.float32)
    return {"fire": heat, "cut": np.zeros_like(heat)}


def near(grid, row, col, k=1):
    return grid[max(row - k, 0):row + k + 1, max(col - k, 0):col + k + 1]


def test_floor_from_labels_is_the_generated_plane():
    plane = floor_plane(box_scene())
    assert plane.source == "floor-label" and plane.residual_m < 1e-4
    assert plane.camera_height_m == pytest.approx(HEIGHT, abs=1e-3)
    assert plane.pitch_deg == pytest.approx(PITCH, abs=0.05) and abs(plane.roll_deg) < 0.05


def test_floor_by_ransac_without_labels_then_camera_pose():
    plane = floor_plane(box_scene(floor_label=None))
    assert plane.source == "ransac" and plane.camera_height_m == pytest.approx(HEIGHT, abs=0.01)
    wall = box_scene(floor_label=None)
    wall.depth_m = np.full_like(wall.depth_m, 2.0)          # a wall facing the camera: no floor anywhere
    with pytest.raises(UserError, match="shows no floor.*--camera-height"):
        floor_plane(wall)
    given = floor_plane(wall, camera_height=HEIGHT, camera_pitch=PITCH)
    assert given.source == "camera-height" and given.residual_m is None
    assert given.normal == pytest.approx(plane_from_camera(HEIGHT, PITCH).normal)


def test_object_cell_holds_its_risk_and_cells_without_depth_are_unknown():
    scene = box_scene()
    cm = scene_costmap(scene, box_maps(scene), resolution=0.05)
    row, col = cm.cell_of(*BOX_CENTRE)
    assert np.nanmax(near(cm.risk["fire"], int(row), int(col))) == pytest.approx(RISK)
    assert np.all(np.isnan(cm.risk["fire"]) == ~cm.seen)
    hole_row, hole_col = cm.cell_of(*hole_centre_on_floor())
    assert np.isnan(cm.risk["fire"][hole_row, hole_col]) and cm.points[hole_row, hole_col] == 0
    seen = cm.seen & (cm.risk["fire"] < RISK)
    assert seen.sum() > 100 and np.all(cm.risk["fire"][seen] == 0)      # free floor: seen, no risk
    assert np.all(cm.risk["cut"][cm.seen] == 0)


@settings(max_examples=8, deadline=None)
@given(height=st.floats(0.8, 1.8), pitch=st.floats(5.0, 35.0), x=st.floats(-0.6, 0.6), y=st.floats(2.0, 3.5),
       risk=st.floats(0.05, 1.0))
@example(height=1.75, pitch=5.0, x=0.0, y=2.0, risk=1.0)    # the box below the field of view: skipped
def test_any_box_cell_holds_its_risk(height, pitch, x, y, risk):
    scene = box_scene(height=height, pitch=pitch, box=((x - 0.2, x + 0.2), (y - 0.2, y + 0.2), 0.4), hole=False)
    assume(_sees_box_centre(scene, height, pitch, x, y))    # a camera high and level may look over a near box
    cm = scene_costmap(scene, box_maps(scene, risk))
    assert cm.plane.camera_height_m == pytest.approx(height, abs=1e-3)
    row, col = cm.cell_of(x, y)
    assert np.nanmax(near(cm.risk["fire"], int(row), int(col))) == pytest.approx(risk, abs=1e-6)
    assert np.nanmax(cm.risk["fire"]) == pytest.approx(risk, abs=1e-6)


def _sees_box_centre(scene, height, pitch, x, y, within=0.05) -> bool:
    """Whether some pixel of the box lands within ``within`` m (map x, y) of the box's centre."""
    hits = (rays() @ map_axes(plane_from_camera(height, pitch))) * scene.depth_m[..., None]
    on_box = scene.instance_map == 1
    return bool(np.any(np.hypot(hits[..., 0][on_box] - x, hits[..., 1][on_box] - y) < within))


def test_on_board_costmap_of_a_scene_result():
    scene = box_scene()
    prior = FakePrior({"stove": {"cut": 0.1, "fire": 0.7, "fall": 0.05}, "floor": {"cut": 0.0, "fire": 0.0, "fall": 0.2}})
    result = Scorer(prior, modes=("damped",), threshold=0.4).score(scene)
    cm = costmap(result, scene, resolution=0.05)
    assert cm.types == ("cut", "fire", "fall") and cm.keepout_threshold == 0.4 and cm.mode == "damped"
    row, col = cm.cell_of(*BOX_CENTRE)
    stove = result.modes["damped"].risk_final[0, 1]
    assert np.nanmax(near(cm.risk["fire"], int(row), int(col))) == pytest.approx(stove, abs=1e-5)
    with pytest.raises(UserError, match="scored without maps"):
        costmap(Scorer(prior, modes=("damped",), maps="none").score(scene), scene)


def decode_like_map_server(yaml_path):
    """nav2_map_server map_io ``loadMapFromFile``: OccupancyGrid values (row 0 = the image's bottom)."""
    meta = yaml.safe_load(yaml_path.read_text())
    image = cv2.imread(str(yaml_path.parent / meta["image"]), cv2.IMREAD_UNCHANGED)
    colour = image[..., :3].astype(np.float64) if image.ndim == 3 else image[..., None].astype(np.float64)
    shade = colour.mean(axis=-1) / 255.0
    occ = shade if meta["negate"] else 1.0 - shade
    occupied, free = meta["occupied_thresh"], meta["free_thresh"]
    out = np.full(shade.shape, -1, np.int16)
    if meta["mode"] == "trinary":
        out[occ < free] = 0
        out[occupied < occ] = 100
    else:
        opaque = image[..., 3] == 255 if image.ndim == 3 and image.shape[2] == 4 else np.ones(shade.shape, bool)
        scaled = np.rint((occ - free) / (occupied - free) * 100.0)
        out = np.where(occupied < occ, 100, np.where(occ < free, 0, scaled)).astype(np.int16)
        out[~opaque] = -1
    return meta, out[::-1]                       # data[width·(height − y − 1) + x]: flip the rows


def test_round_trip_through_map_server_decoding(tmp_path):
    scene = box_scene()
    cm = scene_costmap(scene, box_maps(scene), resolution=0.04, keepout_threshold=0.5)
    manifest = write_costmaps([cm], tmp_path / "out")
    folder = tmp_path / "out" / "box"
    assert {f["path"] for f in manifest["files"]} >= {str(folder / n) for n in
                                                      ("box_fire_speed.png", "box_fire_speed.yaml", "box_fire_keepout.pgm",
                                                       "box_fire_keepout.yaml", "costmap.npz", "preview.png")}
    meta, speed = decode_like_map_server(folder / "box_fire_speed.yaml")
    assert meta["mode"] == "scale" and meta["negate"] == 0 and meta["occupied_thresh"] == 1.0 and meta["free_thresh"] == 0.0
    assert meta["resolution"] == 0.04 and len(meta["origin"]) == 3
    expected = np.where(cm.seen, np.rint(np.nan_to_num(cm.risk["fire"]) * 100), -1)[::-1]
    np.testing.assert_array_equal(speed, expected)                 # OccupancyGrid value = 100 × risk
    kmeta, keep = decode_like_map_server(folder / "box_fire_keepout.yaml")
    assert kmeta["mode"] == "trinary"
    np.testing.assert_array_equal(keep, np.where(cm.seen, np.where(np.nan_to_num(cm.risk["fire"]) >= 0.5, 100, 0), -1)[::-1])
    # the occupied cells, back to metres through the YAML's origin, land on the box
    j, i = np.nonzero(keep == 100)                               # j counts rows up from the origin
    x = kmeta["origin"][0] + (i + 0.5) * kmeta["resolution"]
    y = kmeta["origin"][1] + (j + 0.5) * kmeta["resolution"]
    assert abs(np.median(x) - BOX_CENTRE[0]) < 0.04 and abs(np.median(y) - BOX_CENTRE[1]) < 0.04
    with np.load(folder / "costmap.npz") as npz:
        on_floor = npz["map_to_camera"] @ np.array([np.median(x), np.median(y), 0.0, 1.0])
        np.testing.assert_allclose(npz["risk_fire"], cm.risk["fire"])
        assert str(npz["plane_source"]) == "floor-label" and npz["plane_residual_m"] < 1e-4
        row, col = cm.cell_of(*BOX_CENTRE)
        through_cells = npz["cell_to_camera"] @ np.array([col, row, 0.0, 1.0])
    (bx0, bx1), (by0, by1), _ = BOX
    inside = lambda p, pad=0.0: bx0 - pad <= p[0] <= bx1 + pad and by0 - pad <= p[1] <= by1 + pad  # noqa: E731
    for camera_point in (on_floor, through_cells):                 # camera frame (y down) → map: on the box
        assert inside(cm.to_map(camera_point[:3]))
    assert cm.to_map(on_floor[:3])[2] == pytest.approx(0.0, abs=1e-9)
    # and the box's own centroid (from its depth pixels) falls within a cell of its footprint
    assert inside(cm.to_map(np.array(scene.objects[0].centroid_m)), pad=0.04)
    assert cv2.imread(str(folder / "preview.png")).shape[0] > 100


def test_bad_inputs_one_sentence_each(tmp_path):
    scene = box_scene()
    maps = box_maps(scene)
    for kwargs, message in (({"resolution": 0}, "--resolution 0 must be a positive"),
                            ({"resolution": -0.1}, "--resolution -0.1"),
                            ({"max_height": 0}, "--max-height"),
                            ({"keepout_threshold": 1.5}, "--keepout-threshold 1.5 is outside")):
        with pytest.raises(UserError, match=message):
            scene_costmap(scene, maps, **kwargs)
    no_depth = box_scene()
    no_depth.depth_m = None
    with pytest.raises(UserError, match="has no depth"):
        scene_costmap(no_depth, maps)
    no_intrinsics = box_scene()
    no_intrinsics.intrinsics = None
    with pytest.raises(UserError, match="no camera intrinsics"):
        scene_costmap(no_intrinsics, maps)
    with pytest.raises(UserError, match="no map for fall"):
        scene_costmap(scene, maps, types=("fall",))
    assert not (tmp_path / "out").exists()


def test_real_frame_floor_fit_and_coverage(nyu_frames):
    from estimator.sources import load_scenes

    scene = next(iter(load_scenes(nyu_frames / "0001")))
    heat = np.zeros(scene.depth_m.shape, np.float32)
    cm = scene_costmap(scene, {"fall": heat})
    assert cm.plane.source == "floor-label" and cm.plane.residual_m < 0.03
    floor = np.isin(scene.instance_map, [i + 1 for i, o in enumerate(scene.objects) if o.label == "floor"])
    floor &= scene.depth_m > 0
    rows, cols = np.nonzero(floor)
    z = scene.depth_m[rows, cols].astype(np.float64)
    points = np.stack([(cols + 1 - scene.intrinsics.cx) * z / scene.intrinsics.fx,
                       (rows + 1 - scene.intrinsics.cy) * z / scene.intrinsics.fy, z], axis=1)
    on_map = cm.to_map(points)
    r, c = cm.cell_of(on_map[:, 0], on_map[:, 1])
    inside = (r >= 0) & (r < cm.shape[0]) & (c >= 0) & (c < cm.shape[1])
    assert inside.mean() > 0.99
    assert cm.seen[r[inside], c[inside]].mean() > 0.99            # the grid covers the visible floor


@settings(max_examples=25, deadline=None)
@given(height=st.floats(0.4, 2.5), pitch=st.floats(-20.0, 60.0), x=st.floats(-3, 3), y=st.floats(0, 6), z=st.floats(0, 2))
def test_map_and_camera_frames_are_inverse(height, pitch, x, y, z):
    from navigation.grid import Costmap, map_axes

    plane = plane_from_camera(height, pitch)
    cm = Costmap("s", ("fire",), 0.05, (-3.0, 0.0), {"fire": np.zeros((120, 120), np.float32)},
                 np.zeros((120, 120), np.int32), plane, map_axes(plane), 2.0, 0.5)
    camera = cm.map_to_camera @ np.array([x, y, z, 1.0])
    np.testing.assert_allclose(cm.to_map(camera[:3]), [x, y, z], atol=1e-9)
    row, col = cm.cell_of(x, y)
    cx, cy = cm.cell_centre(row, col)
    assert abs(cx - x) <= 0.025 + 1e-9 and abs(cy - y) <= 0.025 + 1e-9
    through = cm.cell_to_camera @ np.array([col, row, z, 1.0])
    np.testing.assert_allclose(cm.to_map(through[:3]), [cx, cy, z], atol=1e-9)


def test_a_failed_write_leaves_nothing(tmp_path, monkeypatch):
    from navigation import files

    scene = box_scene()
    cm = scene_costmap(scene, box_maps(scene))

    def broken(*_):
        raise OSError("disk full")

    monkeypatch.setattr(files, "preview", broken)
    with pytest.raises(OSError, match="disk full"):
        write_costmaps([cm], tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_keep_out_follows_the_scorers_per_type_thresholds():
    from navigation.files import keepout_image

    scene = box_scene()
    prior = FakePrior({"stove": {"cut": 0.1, "fire": 0.7, "fall": 0.05}, "floor": {"cut": 0.0, "fire": 0.0, "fall": 0.2}})
    levels = {"cut": 0.05, "fire": 0.9, "fall": 0.5}
    result = Scorer(prior, modes=("damped",), threshold=levels).score(scene)
    cm = costmap(result, scene, resolution=0.05)
    assert cm.keepout_threshold == levels and cm.keepout_level("cut") == 0.05
    row, col = cm.cell_of(*BOX_CENTRE)
    assert keepout_image(cm, "cut")[int(row), int(col)] == 0        # the stove's cut 0.1 ≥ 0.05: keep out
    assert keepout_image(cm, "fire")[int(row), int(col)] != 0       # its fire 0.7 < 0.9: not
    assert cm.summary()["keepout_cells"]["fire"] == 0
