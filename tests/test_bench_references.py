"""The benchmark's references agree with the project's implementations on small inputs, so
that every ratio the harness reports compares like with like."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from bench.references import algorithm1, heatmap, priors_pandas
from bench.timing import interleave
from bench.workloads import scenes


def _graph(rng, n):
    w = rng.uniform(0.0, 0.8, (n, n))
    np.fill_diagonal(w, 0.0)
    return rng.uniform(0.0, 1.0, n), w


@pytest.mark.parametrize("n", [1, 2, 5, 12])
def test_pure_python_algorithm1_matches_the_project_per_scene_propagation(n):
    from estimator.propagation import propagate_paper

    rng = np.random.default_rng(n)
    for _ in range(5):
        risk, w = _graph(rng, n)
        ours, sweeps = algorithm1.propagate(risk.tolist(), w.tolist(), np.zeros((n, n)).tolist())
        theirs = propagate_paper(risk, w)
        assert sweeps == theirs.iterations
        np.testing.assert_allclose(ours, theirs.final, atol=1e-12)


def test_algorithm1_hand_case_and_ties():
    # two nodes: the low one jumps to just under the high one in one sweep (Δ is a weighted
    # mean, ε keeps it a hair below), then the per-sweep min-max pins it back to 0 — forever
    r, sweeps = algorithm1.propagate([0.2, 0.8], [[0, 0.5], [0.5, 0]], [[0, 0.0], [0.0, 0]])
    assert r == pytest.approx([0.0, 1.0]) and sweeps == algorithm1.MAX_ITERATIONS
    # equal priors: nothing is higher, nothing moves, and min-max of equal values keeps them
    assert algorithm1.propagate([0.4, 0.4], [[0, 1], [1, 0]], [[0, 0], [0, 0]]) == ([0.4, 0.4], 1)
    assert algorithm1.minmax([0.3, 0.3]) == [0.3, 0.3]


def test_distance_matrix_unknown_centroid_carries_no_weight():
    d = algorithm1.distance_matrix([(0, 0, 0), (3, 4, 0), None])
    assert d[0][1] == 1.0 and d[0][2] == 1.0 and d[2][2] == 0.0
    assert algorithm1.distance_matrix([(1, 1, 1), (1, 1, 1)]) == [[0.0, 0.0], [0.0, 0.0]]


def test_batched_suite_agrees_with_per_scene_and_pure_python():
    import torch

    from bench.suites import batched

    torch.set_num_threads(1)
    batch = scenes.graphs(6, 7, 3, seed=3)
    w = batched.weights(batch)
    per_scene, together = batched.per_scene(batch, w), batched.batched(batch, w)
    np.testing.assert_allclose(together, per_scene, atol=1e-9)
    for s in range(2):
        r, _ = algorithm1.propagate(batch["initial"][s, :, 0].tolist(), w[s, 0].tolist(),
                                    np.zeros((7, 7)).tolist())
        np.testing.assert_allclose(r, per_scene[s, :, 0], atol=1e-12)


def test_reference_heatmap_paints_smooths_and_normalises():
    inst = np.zeros((40, 50), dtype=np.int32)
    inst[5:15, 5:15] = 1
    inst[20:30, 30:45] = 2
    m = heatmap.heatmap(inst, [0.25, 0.5])
    assert m.dtype == np.float32 and m.shape == inst.shape
    assert m.max() == pytest.approx(1.0) and m.min() >= 0.0
    assert m[25, 37] > m[10, 10] > m[0, 49]
    painted = heatmap.paint(inst, [0.25, 0.5])
    assert painted[10, 10] == 0.25 and painted[25, 37] == 0.5 and painted[0, 0] == 0.0


# The paper's worked example: towel+stove in 10 reports, 6 of them fires; plus 90 reports of knives
# (80 cuts), 100 reports in all
WORKED_OBJECTS = ([(f"r{i}", "towel") for i in range(10)] + [(f"r{i}", "stove") for i in range(10)]
                  + [(f"x{i}", "knife") for i in range(90)])
WORKED_TYPES = [(f"r{i}", "fire") for i in range(6)] + [(f"x{i}", "cut") for i in range(80)]
WORKED_SINGLES = dict(min_share=0.2, objects=["knife", "stove", "towel", "ladder"])


def test_pandas_priors_paper_worked_example():
    objects = pd.DataFrame(WORKED_OBJECTS, columns=["report_id", "object"])
    types = pd.DataFrame(WORKED_TYPES, columns=["report_id", "accident_type"])
    pairs = priors_pandas.pair_risk(objects, types, ("cut", "fire", "fall"))
    fire = pairs[pairs["accident_type"] == "fire"].iloc[0]
    assert (fire["object_a"], fire["object_b"], fire["count"], fire["total"]) == ("stove", "towel", 6, 10)
    assert fire["phi"] == pytest.approx(7 / 13)
    singles = priors_pandas.object_risk(objects, types, 100, ("cut", "fire", "fall"), **WORKED_SINGLES)
    knife = singles[(singles["object"] == "knife") & (singles["accident_type"] == "cut")].iloc[0]
    assert knife["risk"] == pytest.approx(81 / 93) and knife["risk_raw"] == pytest.approx(80 / 90)
    towel = singles[singles["object"] == "towel"].iloc[0]
    assert towel["excluded"] and towel["exclusion_reason"] == "share 0.100000 below min_share 0.2"
    ladder = singles[singles["object"] == "ladder"].iloc[0]
    assert ladder["excluded"] and ladder["exclusion_reason"] == "no reports" and pd.isna(ladder["risk_raw"])
    assert len(singles) == 12


def test_compare_reports_differences_and_accepts_identical_tables():
    a = pd.DataFrame({"k": ["x", "y"], "n": [1, 2], "v": [0.5, 0.25]})
    assert priors_pandas.compare(a, a.iloc[::-1].copy(), ["k"]) == []
    b = a.assign(v=[0.5, 0.26])
    assert priors_pandas.compare(a, b, ["k"]) and "v: 1 rows differ" in priors_pandas.compare(a, b, ["k"])[0]


def test_interleave_alternates_and_takes_medians():
    calls = []
    result = interleave(("ref", lambda: calls.append("A")), ("new", lambda: calls.append("B")),
                        repetitions=4, warmup=1)
    assert calls == ["A", "B", "A", "B", "B", "A", "A", "B", "B", "A"]
    summary = result.summary()
    assert summary["repetitions"] == 4 and set(summary["median_s"]) == {"ref", "new"}
    assert summary["ratio"] == pytest.approx(result.median("ref") / result.median("new"))


def test_reference_heatmap_matches_the_project_heatmaps():
    from estimator.heatmaps import heatmap as project_heatmap

    rng = np.random.default_rng(5)
    scene = scenes.frame(rng, n_objects=9, width=120, height=90)
    risks = rng.uniform(0, 1, (len(scene.objects), 3))
    for t in range(3):
        np.testing.assert_allclose(heatmap.heatmap(scene.instance_map, risks[:, t]),
                                   project_heatmap(scene.instance_map, risks[:, t], "max"), atol=1e-5)


def test_priors_pandas_equals_duckdb_on_the_generated_seed(monkeypatch, tmp_path):
    """Without ../shared/data the seed is the demo generator's yearly-style export (profile
    ``neiss``); the pandas tables still equal the project's, and the facts say where data came from."""
    from bench.sizes import SIZES
    from bench.suites import priors
    from bench.workloads import neiss

    monkeypatch.setattr(neiss, "SHARED_NEISS", tmp_path / "absent")
    workload = priors.prepare(SIZES["smoke"])
    try:
        assert workload.facts["profile"] == "neiss" and "synthetic" in workload.facts["seed"]
        agreement = priors.agreement(workload)
    finally:
        workload.close()
    assert agreement["identical"], agreement["problems"]
    assert agreement["object_rows"] > 0 and agreement["pair_rows"] > 0


def test_resample_gives_new_unique_ids(tmp_path):
    from bench.workloads import neiss

    seed_csv = tmp_path / "seed.csv"
    pd.DataFrame({"CPSC_Case_Number": ["1", "2", "x"], "Narrative": ["A", "B", "bad id"]}).to_csv(seed_csv, index=False)
    out = neiss.resample(neiss.Seed(seed_csv, "neiss-decoded", None, "test"), 50, tmp_path / "out.csv")
    rows = pd.read_csv(out, dtype=str)
    assert len(rows) == 50 and rows["CPSC_Case_Number"].is_unique
    assert set(rows["Narrative"]) <= {"A", "B"}


def test_pandas_product_keywords_longest_wins():
    from bench.references import profile_pandas

    export = {
        "products": pd.DataFrame({"report_id": ["r1", "r2", "r3"], "position": [1, 1, 1],
                                  "product_name": ["RANGES OR OVENS, NOT SPECIFIED", "OVENS, NOT SPECIFIED", "KNIVES"],
                                  "product_code": pd.array([pd.NA, pd.NA, 464], dtype="Int64")}),
        "reports": pd.DataFrame({"report_id": ["r1", "r2", "r3"], "narrative": ["", "CUT WITH SCISSORS", ""]}),
    }
    vocab = [("stove", "product_keyword", "ranges or ovens"), ("oven", "product_keyword", "ovens"),
             ("knife", "product_code", "464"), ("scissor", "narrative_keyword", "Scissors")]
    got = set(map(tuple, profile_pandas.report_objects(export, vocab).to_numpy()))
    assert got == {("r1", "stove"), ("r2", "oven"), ("r3", "knife"), ("r2", "scissor")}


def test_polars_product_keywords_longest_wins():
    import polars as pl

    from bench.references import priors_polars

    export = {
        "products": pl.DataFrame({"report_id": ["r1", "r2", "r3"],
                                  "product_code": pl.Series([None, None, 464], dtype=pl.Int64),
                                  "product_name": ["RANGES OR OVENS, NOT SPECIFIED", "OVENS, NOT SPECIFIED", "KNIVES"]}),
        "reports": pl.DataFrame({"report_id": ["r1", "r2", "r3"], "narrative": ["", "CUT WITH SCISSORS", ""]}),
    }
    vocab = [("stove", "product_keyword", "ranges or ovens"), ("oven", "product_keyword", "ovens"),
             ("knife", "product_code", "464"), ("scissor", "narrative_keyword", "Scissors")]
    got = set(priors_polars.report_objects(export, vocab).iter_rows())
    assert got == {("r1", "stove"), ("r2", "oven"), ("r3", "knife"), ("r2", "scissor")}


def test_polars_priors_paper_worked_example():
    import polars as pl

    from bench.references import priors_polars

    objects = pl.DataFrame(WORKED_OBJECTS, schema=["report_id", "object"], orient="row")
    types = pl.DataFrame(WORKED_TYPES, schema=["report_id", "accident_type"], orient="row")
    pairs = priors_polars.pair_risk(objects, types, ("cut", "fire", "fall"))
    fire = pairs[pairs["accident_type"] == "fire"].iloc[0]
    assert (fire["object_a"], fire["object_b"], fire["count"], fire["total"]) == ("stove", "towel", 6, 10)
    assert fire["phi"] == pytest.approx(7 / 13)
    singles = priors_polars.object_risk(objects, types, 100, ("cut", "fire", "fall"), **WORKED_SINGLES)
    expected = priors_pandas.object_risk(objects.to_pandas(), types.to_pandas(), 100, ("cut", "fire", "fall"),
                                         **WORKED_SINGLES)
    assert priors_pandas.compare(expected, singles, ["object", "accident_type"]) == []


def test_priors_suite_refuses_to_time_sides_that_disagree(monkeypatch):
    from bench.sizes import SIZES
    from bench.suites import Disagreement
    from bench.suites import priors

    built = priors.priors_polars.build

    def off_by_one(*args, **kwargs):
        singles, pairs = built(*args, **kwargs)
        singles.loc[0, "count"] += 1
        return singles, pairs

    timed = []
    monkeypatch.setattr(priors.priors_polars, "build", off_by_one)
    monkeypatch.setattr(priors, "timed", lambda *a, **k: timed.append(1))
    with pytest.raises(Disagreement, match="polars: count: 1 rows differ"):
        priors.run(SIZES["smoke"])
    assert timed == []


def test_competent_scoring_reference_steps_match_the_project():
    from bench.references import scoring_numpy
    from estimator.geometry import object_centroids
    from estimator.heatmaps import heatmap as project_heatmap

    rng = np.random.default_rng(9)
    scene = scenes.frame(rng, n_objects=12, width=160, height=120)
    ours = scoring_numpy.centroids(scene)
    theirs, _ = object_centroids(scene.instance_map, scene.depth_m, scene.intrinsics, len(scene.objects))
    np.testing.assert_array_equal(ours, theirs)       # the same medians of the same float64 values
    risks = rng.uniform(0, 1, len(scene.objects))
    np.testing.assert_allclose(scoring_numpy.heatmap(scene.instance_map.astype(np.uint8), risks),
                               project_heatmap(scene.instance_map, risks, "max"), atol=scoring_numpy.MAP_TOLERANCE)
    for n in (1, 2, 9):
        risk, w = _graph(rng, n)
        expected, _ = algorithm1.propagate(risk.tolist(), w.tolist(), np.zeros((n, n)).tolist())
        got = scoring_numpy.propagate(risk[None, :].copy(), w[None])[0]
        np.testing.assert_allclose(got, expected, atol=1e-12)


def test_batched_check_states_its_tolerances():
    from bench.suites import batched

    fine = {"max_abs_difference_after_5_sweeps": 1e-15, "rows_beyond_row_tolerance": 5, "rows": 3000,
            "max_abs_difference_numba_loop_vs_pure_python": 1e-14}
    assert batched.check(fine) == []
    assert "after 5 sweeps" in batched.check({**fine, "max_abs_difference_after_5_sweeps": 1e-9})[0]
    assert "31 of 3000 rows" in batched.check({**fine, "rows_beyond_row_tolerance": 31})[0]


TWO_THREADS = """
import hashlib, json, threading, time
from bench.timing import interleave

block = b"x" * 4_000_000

def spin(seconds):   # CPU work that releases the GIL (hashing a large buffer), so the watcher runs too
    end = time.thread_time() + seconds
    while time.thread_time() < end:
        hashlib.sha256(block).digest()

def two_threads():
    worker = threading.Thread(target=spin, args=(0.4,))
    worker.start()
    spin(0.4)
    worker.join()

print(json.dumps(interleave(("one", lambda: spin(0.4)), ("two", two_threads), repetitions=1, warmup=0).summary()))
"""


def test_timing_counts_cpu_of_every_thread_and_the_threads_that_worked():
    # in a fresh process: the watcher counts every thread of the process that worked, and the
    # suite's own process keeps threads of earlier tests that may wake during the call
    import json
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    out = subprocess.run([sys.executable, "-c", TWO_THREADS], cwd=root, capture_output=True, text=True, check=True)
    summary = json.loads(out.stdout)
    assert summary["threads"] == {"one": 1, "two": 2}
    assert summary["median_cpu_s"]["two"] > 1.6 * summary["median_cpu_s"]["one"] > 0.5


def test_one_cpu_pins_every_thread_and_gives_the_affinity_back():
    import os

    from bench import one_cpu

    before = os.sched_getaffinity(0)
    with one_cpu.pinned():
        assert len(os.sched_getaffinity(0)) == 1
    assert os.sched_getaffinity(0) == before


def test_real_frames_absent_say_so_instead_of_standing_in(tmp_path):
    from bench.workloads import nyu

    frames, why = nyu.frames(tmp_path / "no-such-folder")
    assert frames == [] and why.startswith("absent:") and "no-such-folder" in why


def test_a_calls_cpu_time_leaves_out_the_watchers_own():
    """The thread watcher's polling is the measurement's cost, not the call's: a call that only
    sleeps costs next to no CPU, however busily it is watched."""
    import time

    from bench import threads, timing

    class Busy(threads.Watcher):
        def __init__(self):
            super().__init__(period=0.0002)

    original, threads.Watcher = threads.Watcher, Busy
    try:
        record: dict = {}
        timing.time_once(lambda: time.sleep(0.5), record=record)
    finally:
        threads.Watcher = original
    assert record["cpu_s"] < 0.03, record
