"""The Scorer: one frame's arrays in, per-object risks, maps, explanations and decisions out."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from estimator.propagation import propagate
from estimator.scene import Scene, SceneObject
from estimator.scoring import Scorer, final_risks, heatmaps_after
from estimator_fakes import KITCHEN, random_scene
from warehouse.errors import UserError

LABELS = ["knife", "stove", "towel", "cutting board", "chair", "lamp", "unicorn"]


def kitchen_scene() -> Scene:
    """A towel right beside the stove, the chair far away."""
    inst = np.zeros((60, 80), np.int32)
    inst[10:20, 10:20] = 1
    inst[10:20, 22:32] = 2
    inst[40:50, 60:70] = 3
    objects = [SceneObject(1, "stove", centroid_m=(0.0, 0.0, 1.0), pixels=100),
               SceneObject(2, "towel", centroid_m=(0.1, 0.0, 1.0), pixels=100),
               SceneObject(3, "chair", centroid_m=(2.0, 0.0, 3.0), pixels=100),
               SceneObject(4, "unicorn", bbox=(0, 50, 10, 60), centroid_m=(0.0, 0.0, 2.0))]
    return Scene("kitchen", 80, 60, objects, instance_map=inst)


def test_towel_next_to_stove_gains_fire_risk_and_the_edge_says_why():
    result = Scorer(KITCHEN).score(kitchen_scene())
    fire = result.types.index("fire")
    for mode in ("paper", "damped"):
        m = result.modes[mode]
        assert m.risk_final[1, fire] > m.risk_initial[1, fire]
        why = result.explain(2, "fire", mode)
        assert why[0]["from_object"] == 1 and why[0]["label"] == "stove" and why[0]["contribution"] > 0
    d = result.modes["damped"]
    assert d.risk_initial[1, fire] == KITCHEN.risk("towel", "fire")        # absolute prior, not rescaled
    rise = d.risk_final[1, fire] - d.risk_initial[1, fire]
    assert sum(e["contribution"] for e in result.explain(2, "fire", "damped")) == pytest.approx(rise)


def test_unknown_labels_are_kept_excluded_with_reason():
    result = Scorer(KITCHEN).score(kitchen_scene())
    assert result.excluded.tolist() == [False, False, False, True]
    assert result.reasons[3] == "not in prior vocabulary"
    rows = [r for r in result.object_rows() if r["object_id"] == 4]
    assert len(rows) == 3 and all(r["excluded"] and r["risk_final"] is None and r["prior"] is None for r in rows)


def test_share_excluded_objects_keep_their_prior_and_take_no_part():
    rng = np.random.default_rng(2)
    scene = random_scene(rng, ["lamp", "stove", "towel", "chair", "knife"])
    result = Scorer(KITCHEN).score(scene)
    assert result.excluded.tolist() == [True, False, False, False, False] and "min_share" in result.reasons[0]
    for m in result.modes.values():
        np.testing.assert_array_equal(m.risk_final[0], KITCHEN.risk_matrix(["lamp"])[0])
        assert len(m.edges) and not np.any(m.edges.source == 0) and not np.any(m.edges.target == 0)


def test_per_object_risks_are_the_propagation_of_the_nodes():
    rng = np.random.default_rng(4)
    scene = random_scene(rng, LABELS * 2)
    scorer = Scorer(KITCHEN)
    result = scorer.score(scene)
    nodes = np.flatnonzero(~result.excluded)
    prepared = scorer._prepare(scene)
    for mode in ("paper", "damped"):
        w = prepared.graph.weights(mode)
        for a in range(3):
            expected = propagate(mode, prepared.graph.prior_risk[:, a], w[a]).final
            np.testing.assert_allclose(result.modes[mode].risk_final[nodes, a], expected, atol=1e-12)


def test_maps_decisions_and_scene_type():
    scene = kitchen_scene()
    result = Scorer(KITCHEN, threshold=0.3).score(scene)
    d = result.modes["damped"]
    assert set(d.heatmaps) == set(d.heatmaps_initial) == {"cut", "fire", "fall"}
    for name, m in d.heatmaps.items():
        assert m.shape == (60, 80) and m.dtype == np.float32 and 0 <= m.min() and m.max() <= 1
        assert d.max_risk[name] == pytest.approx(float(m.max()))
        assert d.risky[name] == (d.max_risk[name] > 0.3)
    assert d.scene_type == max(d.max_risk, key=d.max_risk.get)
    assert d.heatmaps["fire"][52:58, 2:8].max() == 0           # the unknown object's box is not painted
    p = result.modes["paper"]
    assert max(p.heatmaps["fire"].max(), 0) == pytest.approx(1.0)   # paper maps are relative
    assert final_risks(result, "damped")["fire"][3] == 0.0
    assert heatmaps_after(result, "paper", ["fire"])["fire"] is p.heatmaps["fire"]


def test_objects_without_masks_are_painted_as_boxes():
    scene = kitchen_scene()
    scene.instance_map = None
    scene.objects[0].bbox = (10, 10, 20, 20)
    result = Scorer(KITCHEN, modes=("damped",)).score(scene)
    fire = result.primary.heatmaps["fire"]
    assert fire[15, 15] > 0.3 and fire[45, 65] == 0


def test_empty_scene_gives_an_empty_result():
    result = Scorer(KITCHEN).score(Scene("empty", 32, 24))
    assert result.object_rows() == [] and result.edge_rows() == []
    assert all(not v for v in result.primary.risky.values()) and result.primary.scene_type is None
    assert result.primary.heatmaps["fire"].shape == (24, 32)
    unknown_only = Scorer(KITCHEN).score(Scene("u", 0, 0, [SceneObject(1, "unicorn")]))
    assert unknown_only.primary.heatmaps == {} and unknown_only.primary.max_risk["cut"] == 0.0


def test_score_many_equals_score_for_every_backend():
    rng = np.random.default_rng(7)
    scenes = [random_scene(rng, list(rng.choice(LABELS, size=int(rng.integers(0, 9)))), scene_id=f"s{i}")
              for i in range(7)]
    scorer = Scorer(KITCHEN)
    single = [scorer.score(s) for s in scenes]
    for backend in ("torch", "frame", "auto"):
        many = scorer.score_many(scenes, backend=backend, batch_size=3)
        assert [r.scene_id for r in many] == [s.scene_id for s in scenes]
        for a, b in zip(single, many):
            for mode in scorer.modes:
                np.testing.assert_allclose(a.modes[mode].risk_final, b.modes[mode].risk_final, atol=1e-7)
                for name in a.types:
                    np.testing.assert_allclose(a.modes[mode].heatmaps[name], b.modes[mode].heatmaps[name], atol=1e-6)
                assert a.modes[mode].risky == b.modes[mode].risky


@pytest.mark.parametrize("change, message", [
    (lambda s: setattr(s, "instance_map", np.zeros((5, 5), np.int32)), "instance map is 5×5"),
    (lambda s: setattr(s, "depth_m", np.zeros((60, 81), np.float32)), "depth map is 60×81"),
    (lambda s: setattr(s, "rgb", np.zeros((60, 80), np.uint8)), "RGB image is 60×80"),
    (lambda s: s.instance_map.__setitem__((0, 0), 9), "ids outside 0..4"),
    (lambda s: setattr(s, "instance_map", s.instance_map.astype(np.float32)), "integer ids"),
])
def test_mismatched_arrays_give_one_clear_sentence(change, message):
    scene = kitchen_scene()
    change(scene)
    with pytest.raises(UserError, match=message):
        Scorer(KITCHEN).score(scene)


def test_bad_parameters_are_user_errors():
    with pytest.raises(UserError, match="mode"):
        Scorer(KITCHEN, modes=("jacobi",))
    with pytest.raises(UserError, match="threshold"):
        Scorer(KITCHEN, threshold=2)
    with pytest.raises(UserError, match="heatmap"):
        Scorer(KITCHEN, maps="some")


def test_centroids_come_from_depth_when_not_given():
    from estimator.scene import Intrinsics

    scene = kitchen_scene()
    depth = np.full((60, 80), 2.0, np.float32)
    depth[40:50, 60:70] = 0.0                            # the chair has no valid depth
    scene.depth_m, scene.intrinsics = depth, Intrinsics(50.0, 50.0, 40.0, 30.0)
    for obj in scene.objects:
        obj.centroid_m = None
    result = Scorer(KITCHEN, modes=("damped",)).score(scene)
    assert np.isfinite(result.centroids[:2]).all() and result.centroids[0, 2] == pytest.approx(2.0)
    assert np.isnan(result.centroids[2]).all()
    rows = {r["object_id"]: r for r in result.object_rows() if r["accident_type"] == "fire"}
    assert rows[1]["z"] == pytest.approx(2.0) and rows[3]["depth_valid"] is False and rows[3]["z"] is None
    assert result.centroids[0, 0] < result.centroids[1, 0]   # the towel is right of the stove


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10**6), n=st.integers(0, 10))
def test_scored_risks_and_maps_stay_in_unit_interval_and_batched_agrees(seed, n):
    rng = np.random.default_rng(seed)
    scene = random_scene(rng, list(rng.choice(LABELS, size=n)), with_masks=bool(seed % 2))
    scorer = Scorer(KITCHEN)
    one, = scorer.score_many([scene], backend="torch")
    ref = scorer.score(scene)
    for mode in scorer.modes:
        for r in (one, ref):
            m = r.modes[mode]
            finite = m.risk_final[~np.isnan(m.risk_final)]
            assert np.all((finite >= 0) & (finite <= 1))
            assert all(0 <= h.min() and h.max() <= 1 for h in m.heatmaps.values())
        np.testing.assert_allclose(one.modes[mode].risk_final, ref.modes[mode].risk_final, atol=1e-7)
        d = ref.modes["damped"]
        assert np.all(np.nan_to_num(d.risk_final - d.risk_initial) >= -1e-15)


def test_damped_is_the_primary_mode_by_default_and_paper_is_scored_beside_it():
    from estimator.propagation import DEFAULT_MODES
    from flows.cli.score import parse_modes

    assert DEFAULT_MODES == ("damped", "paper") and parse_modes(()) == DEFAULT_MODES
    result = Scorer(KITCHEN).score(kitchen_scene())
    assert list(result.modes) == ["damped", "paper"] and result.primary.mode == "damped"
    assert result.params["modes"] == ["damped", "paper"]


@pytest.mark.parametrize("maps", ["all", "none"])
def test_a_scene_of_excluded_objects_only_is_never_risky(maps):
    inst = np.zeros((24, 32), np.int32)
    inst[4:12, 4:12] = 1
    inst[14:20, 20:30] = 2
    scene = Scene("lamps", 32, 24, [SceneObject(1, "lamp", centroid_m=(0.0, 0.0, 1.0), pixels=64),
                                    SceneObject(2, "unicorn", centroid_m=(0.5, 0.0, 1.0), pixels=60)],
                  instance_map=inst)
    result = Scorer(KITCHEN, threshold=0.0, maps=maps).score(scene)   # threshold 0: anything painted would count
    assert result.excluded.tolist() == [True, True]
    for m in result.modes.values():
        assert m.max_risk == {"cut": 0.0, "fire": 0.0, "fall": 0.0}
        assert not any(m.risky.values()) and m.scene_type is None
        assert all(r["risky"] is False and r["max_risk"] == 0.0 for r in result.scene_rows(m.mode))
    if maps == "all":   # the excluded lamp is still painted with its prior, for the picture
        assert result.modes["paper"].heatmaps["fall"].max() == pytest.approx(1.0)
        assert 0 < result.modes["damped"].heatmaps["fall"][8, 8] <= 0.5   # absolute: at most its prior


def test_a_scene_with_one_kept_object_is_still_decided():
    scene = Scene("one", 32, 24, [SceneObject(1, "chair", bbox=(2, 2, 20, 20), centroid_m=(0.0, 0.0, 1.0))])
    d = Scorer(KITCHEN, modes=("damped",), threshold=0.5).score(scene).primary
    assert d.risky == {"cut": False, "fire": False, "fall": True} and d.scene_type == "fall"


def test_paper_ties_at_the_peak_go_to_the_highest_mean_as_in_the_evaluation():
    from estimator.decisions import highest_activation, map_mean
    from evaluation.evaluate import _by_activation

    rng = np.random.default_rng(11)
    for k in range(5):
        scene = random_scene(rng, ["knife", "stove", "towel", "chair", "cutting board"], scene_id=f"t{k}")
        p = Scorer(KITCHEN, modes=("paper",)).score(scene).primary
        assert all(v == 1.0 for v in p.max_risk.values())            # every paper map peaks at exactly 1
        means = {t: map_mean(p.heatmaps[t]) for t in p.heatmaps}
        assert all(abs(means[t] - float(p.heatmaps[t].mean())) < 1e-6 for t in means)
        assert p.scene_type == max(means, key=means.get)
        assert p.scene_type == _by_activation(p.heatmaps, list(p.heatmaps))
        assert p.scene_type == highest_activation(p.heatmaps, p.max_risk, means)
