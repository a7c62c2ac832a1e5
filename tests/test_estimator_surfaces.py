"""Surfaces (priors.roles): context for others, never painted, never deciding alone; ``paint``
restores objects-only behaviour exactly (paper mode = Algorithm 1 to 1e-6). Per-type thresholds."""
from __future__ import annotations

import numpy as np
import pytest

from estimator.decisions import THRESHOLD_QUANTILE, calibrated, prior_thresholds, read_thresholds, write_thresholds
from estimator.scene import Scene, SceneObject
from estimator.scoring import Scorer
from estimator_fakes import TYPES, FakePrior
from test_estimator_propagation import algorithm1
from warehouse.errors import UserError

ROOM = FakePrior(
    risks={
        "floor": {"cut": 0.10, "fire": 0.01, "fall": 0.89},
        "wall": {"cut": 0.19, "fire": 0.01, "fall": 0.39},
        "chair": {"cut": 0.16, "fire": 0.01, "fall": 0.69},
        "knife": {"cut": 0.93, "fire": 0.01, "fall": 0.06},
        "rug": {"cut": 0.10, "fire": 0.01, "fall": 0.86},
    },
    pairs={("chair", "floor"): {"cut": 0.1, "fire": 0.1, "fall": 0.8},
           ("floor", "wall"): {"cut": 0.2, "fire": 0.1, "fall": 0.7}},
)


def room(labels=("floor", "wall", "chair", "knife")) -> Scene:
    inst = np.zeros((40, 60), np.int32)
    boxes = [(30, 40, 0, 60), (0, 10, 0, 60), (15, 28, 5, 15), (18, 22, 40, 50), (28, 32, 20, 30)]
    objects = []
    for k, label in enumerate(labels):
        y0, y1, x0, x1 = boxes[k]
        inst[y0:y1, x0:x1] = k + 1
        objects.append(SceneObject(k + 1, label, centroid_m=(0.3 * k, 0.1 * k, 2.0), pixels=(y1 - y0) * (x1 - x0)))
    return Scene("room", 60, 40, objects, instance_map=inst)


def test_surfaces_give_context_receive_none_and_are_not_painted():
    scene = room()
    result = Scorer(ROOM).score(scene)
    assert result.roles == ["surface", "surface", "object", "object"]
    fall = TYPES.index("fall")
    for mode, m in result.modes.items():
        assert len(m.edges) == 0 or not np.isin(m.edges.target, [0, 1]).any()   # nothing flows into a surface
        assert m.heatmaps["fall"][35, 55] == 0 and m.heatmaps["fall"][5, 30] == 0   # floor and wall: not painted
    d = result.modes["damped"]
    np.testing.assert_array_equal(d.risk_final[:2], d.risk_initial[:2])            # surfaces keep their prior
    assert d.risk_final[2, fall] > ROOM.risk("chair", "fall")                        # the floor raises the chair
    assert result.explain(3, "fall", "damped")[0]["role"] == "surface"
    rows = {r["label"]: r["role"] for r in result.object_rows()}
    assert rows == {"floor": "surface", "wall": "surface", "chair": "object", "knife": "object"}


def test_surfaces_never_decide_a_scene_on_their_own():
    scene = room(("floor", "wall"))
    for maps in ("all", "none"):
        result = Scorer(ROOM, threshold=0.5, maps=maps).score(scene)
        for m in result.modes.values():
            assert not any(m.risky.values()) and m.scene_type is None and set(m.max_risk.values()) == {0.0}
        painted = Scorer(ROOM, threshold=0.5, maps=maps, surfaces="paint").score(scene)
        assert painted.primary.risky["fall"]                                       # before: the floor alone decided


def test_paint_is_the_behaviour_without_roles_and_paper_stays_algorithm1():
    scene = room(("floor", "wall", "chair", "knife", "rug"))
    scorer = Scorer(ROOM, surfaces="paint")
    result = scorer.score(scene)
    prepared = scorer._prepare(scene)
    w = prepared.graph.weights("paper")
    for a in range(len(TYPES)):
        expected = algorithm1(list(prepared.graph.prior_risk[:, a]), w[a].tolist())
        np.testing.assert_allclose(result.modes["paper"].risk_final[:, a], expected, atol=1e-6)
    assert result.modes["paper"].heatmaps["fall"][35, 55] > 0                       # the floor is painted


def test_batched_scoring_treats_surfaces_the_same():
    scenes = [room(), room(("wall", "floor", "knife", "chair", "rug"))]
    scorer = Scorer(ROOM)
    for backend in ("torch", "frame"):
        for one, many in zip([scorer.score(s) for s in scenes], scorer.score_many(scenes, backend=backend)):
            for mode in one.modes:
                np.testing.assert_allclose(many.modes[mode].risk_final, one.modes[mode].risk_final, atol=1e-7)
                assert many.modes[mode].risky == one.modes[mode].risky


def test_per_type_thresholds_come_from_the_prior_by_the_quantile_rule():
    values = prior_thresholds(ROOM, surfaces={"floor", "wall"})
    for name in TYPES:
        kept = [ROOM.risk(o, name) for o in ("chair", "knife", "rug")]
        assert values[name] == pytest.approx(np.quantile(kept, THRESHOLD_QUANTILE))
    scorer = Scorer(ROOM)
    assert scorer.threshold == values and scorer.params["threshold_rule"].startswith("prior quantile")
    assert Scorer(ROOM, threshold=0.3).threshold == {t: 0.3 for t in TYPES}
    result = scorer.score(room())
    for row in result.scene_rows():
        assert row["threshold"] == values[row["accident_type"]]
        assert row["risky"] == (row["max_risk"] > values[row["accident_type"]])


def test_thresholds_file_round_trip_and_bad_files(tmp_path):
    path = tmp_path / "t.json"
    write_thresholds(path, {"cut": 0.4, "fire": 0.2, "fall": 0.8}, annotations={"sha256": "x"})
    scorer = Scorer(ROOM, threshold=str(path))
    assert scorer.threshold == {"cut": 0.4, "fire": 0.2, "fall": 0.8}
    assert scorer.params["thresholds_file"]["annotations"] == {"sha256": "x"}
    (tmp_path / "bad.json").write_text('{"kind": "other"}')
    with pytest.raises(UserError, match="not a homerisk thresholds file"):
        read_thresholds(tmp_path / "bad.json", TYPES)
    write_thresholds(tmp_path / "short.json", {"cut": 0.4})
    with pytest.raises(UserError, match="no threshold for fire, fall"):
        Scorer(ROOM, threshold=str(tmp_path / "short.json"))
    with pytest.raises(UserError, match="surfaces"):
        Scorer(ROOM, surfaces="hide")


def test_calibrated_puts_each_threshold_at_one_half():
    assert calibrated(0.2, 0.2) == 0.5 and calibrated(0.0, 0.7) == 0.0 and calibrated(1.0, 0.7) == 1.0
    assert calibrated(0.35, 0.7) == pytest.approx(0.25) and calibrated(0.85, 0.7) == pytest.approx(0.75)
    assert calibrated(0.3, 0.5) == pytest.approx(0.3)          # threshold 0.5: the identity


def test_surface_findings_measure_map_mass_on_surfaces_and_the_hottest_objects():
    from bench.tools.surface_findings import scene_figures

    scene = room(("floor", "wall", "chair", "knife"))
    before = scene_figures(scene, Scorer(ROOM, surfaces="paint", threshold=0.5).score(scene))
    after = scene_figures(scene, Scorer(ROOM).score(scene))
    fall_before, fall_after = before["damped"]["fall"], after["damped"]["fall"]
    assert fall_before["surface_share"] > 0.5 and fall_after["surface_share"] < 0.1
    assert fall_before["top"][0] == {"label": "floor", "role": "surface", "value": pytest.approx(0.89, abs=5e-3)}
    assert fall_after["top"][0]["label"] == "chair" and fall_after["top"][0]["role"] == "object"
    assert fall_before["risky"] and fall_before["threshold"] == 0.5
