"""The measurement scripts of bench/tools (their figures are in docs/estimator.md) measure what they say."""
from __future__ import annotations

import time

from bench.tools import estimator_speed as speed
from bench.tools import propagation_findings as findings
from estimator.scoring import Scorer


def test_synthetic_frames_score():
    prior = speed.SyntheticPrior(labels=10)
    frame = speed.synthetic_frame(prior, objects=6, width=80, height=60)
    result = Scorer(prior).score(frame)
    assert len(result.objects) == 6 and result.primary.heatmaps["fire"].shape == (60, 80)
    assert result.primary.heatmaps["fire"].max() > 0


def test_timed_reports_the_wall_and_cpu_time_of_the_work():
    slept = speed._timed(lambda: time.sleep(0.02), 3)
    assert 20 <= slept["best_ms"] <= slept["median_ms"] < 1000
    assert slept["cpu_median_ms"] < 10                                   # sleeping costs no CPU
    spun = speed._timed(lambda: sum(range(300_000)), 3)
    assert spun["cpu_median_ms"] > slept["cpu_median_ms"] and spun["cpu_median_ms"] > 1   # busy work is CPU time


def test_timing_functions_on_a_small_workload():
    # best of 5 on a 160x120 frame: twelve blurred maps against none stays apart under load
    frames = speed.frame_timings(5, objects=6, width=160, height=120, frames=1)
    assert set(frames) == {"damped, 3 maps after", "paper, 3 maps after", "paper+damped, 12 maps before/after",
                           "paper+damped, propagation only"}
    assert all(v["best_ms"] > 0 for v in frames.values())
    # twelve maps cost more than none
    assert frames["paper+damped, 12 maps before/after"]["best_ms"] > frames["paper+damped, propagation only"]["best_ms"]
    parts = speed.component_timings(1)
    assert set(parts) == {"lookup_paint_ms", "gaussian_blur_ms", "paper_kernel_3_types_ms", "damped_3_types_ms", "graph_ms"}
    assert all(v > 0 for v in parts.values())
    batched = speed.batched_timings(20, 8, 2)
    for mode in ("paper", "damped"):
        row = batched[mode]
        assert row["batched_cpu_s"] > 0 and row["per_scene_loop_cpu_s"] > 0
        assert row["speedup"] > 0
    assert batched["paper"]["compiled_kernel_loop_cpu_s"] > 0


def test_findings_figures():
    sizes = findings.per_size(sizes=(2, 4), scenes=10)
    assert sizes["2"]["paper_some_node_lost_over_0.05_share"] == 0.0     # two nodes never change
    assert sizes["4"]["damped_smallest_change"] >= 0.0                     # damped never loses risk
    assert sizes["4"]["paper_converged_share"] == 0.0
    edge = findings.edge_size()
    assert abs(edge["0.0001"]["paper"][1] - edge["1.0"]["paper"][1]) < 1e-3   # weights cancel
    assert edge["0.0001"]["damped"][0] < edge["1.0"]["damped"][0]             # edge size matters
    level = findings.scale()
    assert level["as is"]["paper_max"] == level["ten times safer"]["paper_max"] == 1.0
    assert level["ten times safer"]["damped_max"] < level["as is"]["damped_max"]


def test_ingest_floor_times_each_step_twice(tmp_path):
    from bench.ingest_floor import steps

    csv = tmp_path / "reports.csv"
    csv.write_text("Narrative,Diagnosis,Product_1\n" + "".join(f"PT FELL {i},59,464\n" for i in range(200)))
    rows = steps(csv, tmp_path / "floor")
    assert [r["step"] for r in rows[:4]] == [r["step"] for r in rows[4:]] and len(rows) == 8
    assert all(r["wall_s"] >= 0 and r["cpu_s"] >= 0 for r in rows)
    assert not (tmp_path / "floor").exists()            # the durable copy is removed afterwards
