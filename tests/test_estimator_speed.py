"""The timing and findings scripts run (their figures are in docs/estimator.md)."""
from __future__ import annotations

import json

from estimator import findings, speed


def test_speed_script_runs_on_a_small_workload(capsys, monkeypatch):
    monkeypatch.setattr(speed, "frame_timings", lambda repeats: speed.__dict__["_frame"](1))
    monkeypatch.setitem(speed.__dict__, "_frame", _small_frames)
    monkeypatch.setattr(speed, "batched_timings", lambda *a: _real_batched(20, 8, 2))
    speed.main(["--quick"])
    out = json.loads(capsys.readouterr().out)
    assert out["propagation"]["paper"]["batched_s"] > 0 and out["propagation"]["damped"]["speedup"] > 0
    assert set(out["frame_timings"] if "frame_timings" in out else out["frame_640x480_25_objects"])


_real_batched = speed.batched_timings


def _small_frames(repeats):
    from estimator.scoring import Scorer

    prior = speed.SyntheticPrior(labels=10)
    frame = speed.synthetic_frame(prior, objects=6, width=80, height=60)
    result = Scorer(prior).score(frame)
    assert len(result.objects) == 6 and result.primary.heatmaps["fire"].shape == (60, 80)
    return {"tiny": {"median_ms": 1.0, "best_ms": 1.0}}


def test_findings_figures():
    sizes = findings.per_size(sizes=(2, 4), scenes=10)
    assert sizes["2"]["paper_some_node_lost_over_0.05_share"] == 0.0     # two nodes never change
    assert sizes["4"]["damped_smallest_change"] >= 0.0                     # damped never loses risk
    edge = findings.edge_size()
    assert edge["0.0001"]["paper"][1] == edge["1.0"]["paper"][1] or abs(edge["0.0001"]["paper"][1] - 0.5) < 1e-3
    assert edge["0.0001"]["damped"][0] < edge["1.0"]["damped"][0]
    level = findings.scale()
    assert level["as is"]["paper_max"] == level["ten times safer"]["paper_max"] == 1.0
    assert level["ten times safer"]["damped_max"] < level["as is"]["damped_max"]
