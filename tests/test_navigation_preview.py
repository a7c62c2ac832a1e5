"""The costmap preview has a scale bar: a round length drawn at the grid's own pixels per metre."""
from __future__ import annotations

import numpy as np
import pytest

from navigation.grid import scene_costmap
from estimator.scale_bar import bar_length
from navigation.preview import cell_px, preview, topdown
from navigation_scenes import box_scene


@pytest.mark.parametrize("resolution", [0.02, 0.05, 0.1])
def test_the_preview_has_a_bar_of_a_round_length(resolution):
    scene = box_scene()
    heat = np.where(scene.instance_map == 1, 0.8, 0.0).astype(np.float32)
    cm = scene_costmap(scene, {"fire": heat, "cut": np.zeros_like(heat)}, resolution=resolution, keepout_threshold=0.5)
    px_per_m = cell_px(cm) / resolution
    metres, length = bar_length(px_per_m)
    assert metres in (0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0) and 20 <= length <= 160
    assert abs(length - metres * px_per_m) <= 0.5
    picture = preview(cm)
    tile = topdown(cm, "fire")
    strip = picture[tile.shape[0] + 22:tile.shape[0] + 22 + 22]            # under the tiles (and their titles)
    dark = (strip.max(axis=2) < 60)
    row = dark[12]                                                          # the bar's middle line
    xs = np.flatnonzero(row[:200])
    assert xs.size and xs[0] == 8 and xs[-1] - xs[0] + 1 == length          # as long as it says
