"""The orchestration's plain parts, without Prefect: settings, inbox rules, runners, chunks, summaries."""
from __future__ import annotations

import json
import pickle

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from flows import chunks
from flows.artifacts import artifact_key, build_summary, run_summary, top_risks
from flows.runners import RunnerSpec, parse_runner
from flows.settings import DEFAULT_CRON, inbox_exports, load_settings
from warehouse.errors import UserError
from warehouse.fetch import NEISS_URL_TEMPLATE
from warehouse.home import Home


def test_settings_defaults_file_and_environment(home, monkeypatch):
    for var in ("HOMERISK_NEISS_URL", "HOMERISK_REBUILD_CRON", "HOMERISK_REBUILD_SOURCES"):
        monkeypatch.delenv(var, raising=False)
    h = Home.resolve(home)
    s = load_settings(h)
    assert s.neiss_url == NEISS_URL_TEMPLATE and s.cron == DEFAULT_CRON and s.sources == ()
    (home / "homerisk.toml").write_text(
        '[fetch]\nneiss_url = "http://mirror/{year}.tsv"\nattempts = 2\n'
        '[rebuild]\nsources = ["neiss:2022", "http://x/y.csv"]\ncron = "30 1 * * 0"\n'
        '[rebuild.profiles]\n"export_*.csv" = "nite"\n[priors]\nk = 2.0\n')
    s = load_settings(h)
    assert s.neiss_url == "http://mirror/{year}.tsv" and s.fetch_policy.attempts == 2
    assert s.sources == ("neiss:2022", "http://x/y.csv") and s.cron == "30 1 * * 0" and s.build_params == {"k": 2.0}
    assert list(s.profile_rules)[0] == "export_*.csv"
    monkeypatch.setenv("HOMERISK_REBUILD_SOURCES", "neiss:2023")
    monkeypatch.setenv("HOMERISK_REBUILD_CRON", "0 4 * * *")
    s = load_settings(h)
    assert s.sources == ("neiss:2023",) and s.cron == "0 4 * * *"
    (home / "homerisk.toml").write_text("[rebuild\n")
    with pytest.raises(UserError, match="not valid TOML"):
        load_settings(h)


def test_inbox_profiles_by_sidecar_then_naming_rule(home):
    h = Home.resolve(home)
    h.inbox.mkdir()
    for name in ("neiss2021.tsv", "neiss2022.xlsx", "sample.csv", "other.csv", "b.nite.csv", ".x.csv.part", "notes.md"):
        (h.inbox / name).write_text("x")
    (h.inbox / "sample.csv.profile").write_text("neiss-decoded\n")
    (h.inbox / "my.toml").write_text("name = 'mine'\n")
    (h.inbox / "other.csv.profile").write_text("my.toml\n")
    s = load_settings(h)
    found = {p.name: s.profile_for(p) for p in inbox_exports(h.inbox)}
    assert found == {"b.nite.csv": "nite", "neiss2021.tsv": "neiss", "neiss2022.xlsx": "neiss",
                     "other.csv": str(h.inbox / "my.toml"), "sample.csv": "neiss-decoded"}
    (h.inbox / "empty.csv").write_text("x")
    (h.inbox / "empty.csv.profile").write_text("\n")
    with pytest.raises(UserError, match="empty.csv.profile is empty"):
        s.profile_for(h.inbox / "empty.csv")
    assert s.profile_for(h.inbox / "unknown.csv") is None


def test_runner_specs():
    assert parse_runner(None) == RunnerSpec("default") and not parse_runner("default").chunked
    assert parse_runner("threads", 3) == RunnerSpec("threads", None, 3)
    assert parse_runner("dask=tcp://10.0.0.5:8786").address == "tcp://10.0.0.5:8786"
    assert parse_runner("dask=tcp://h:1").label() == "dask=tcp://h:1"
    for bad in ("spark", "threads=tcp://h:1", "processes=4"):
        with pytest.raises(UserError):
            parse_runner(bad)
    with pytest.raises(UserError):
        parse_runner("threads", 0)


def test_stage_chunks_streams_fixed_size_chunks(tmp_path):
    paths = list(chunks.stage_chunks(iter(range(7)), tmp_path / "s", 3))
    assert [p.name for p in paths] == ["chunk-00000.in.pkl", "chunk-00001.in.pkl", "chunk-00002.in.pkl"]
    assert [pickle.loads(p.read_bytes()) for p in paths] == [[0, 1, 2], [3, 4, 5], [6]]
    assert list(chunks.stage_chunks(iter(()), tmp_path / "e", 3)) == []
    with pytest.raises(ValueError):
        list(chunks.stage_chunks([1], tmp_path / "z", 0))


def _part(root, name, scenes, ids):
    part = root / name
    (part / "heatmaps").mkdir(parents=True)
    rows = [{"scene_id": s, "object_id": i, "accident_type": "cut", "risk_final": 0.5} for s in scenes for i in ids]
    pq.write_table(pa.Table.from_pylist(rows), part / "objects.parquet")
    pq.write_table(pa.Table.from_pylist([{"scene_id": s, "accident_type": "cut", "max_risk": 0.5, "risky": True}
                                         for s in scenes]), part / "scenes.parquet")
    for s in scenes:
        np.savez_compressed(part / "heatmaps" / f"{s}.npz", cut=np.full((2, 2), 0.5, np.float32))
    (part / "run.json").write_text(json.dumps({"run": name, "prior_version": "v1", "params": {"k": 1}, "source": "x",
                                               "modes": ["paper"], "types": ["cut"], "scenes": len(scenes),
                                               "objects": len(ids), "scene_ids": scenes, "created_at": "t"}))
    return part


def test_merge_runs_moves_maps_concatenates_tables_and_recounts(tmp_path):
    a = _part(tmp_path / "p", "chunk-00000", ["s1", "s2"], [1, 2])
    b = _part(tmp_path / "p", "chunk-00001", ["s3"], ["x"])  # a string id: ids become strings everywhere
    run = chunks.merge_runs([a, b], tmp_path / "scores", run_id="r1")
    assert run == tmp_path / "scores" / "r1"
    meta = json.loads((run / "run.json").read_text())
    assert meta["run"] == "r1" and meta["scene_ids"] == ["s1", "s2", "s3"] and meta["scenes"] == 3 and meta["objects"] == 5
    objects = pd.read_parquet(run / "objects.parquet")
    assert objects["object_id"].tolist() == ["1", "2", "1", "2", "x"]
    assert sorted(p.name for p in (run / "heatmaps").iterdir()) == ["s1.npz", "s2.npz", "s3.npz"]
    assert not list((tmp_path / "scores").glob(".staging-*"))


def test_merge_runs_refuses_repeated_scenes_and_mixed_priors(tmp_path):
    a = _part(tmp_path / "p", "c0", ["s1"], [1])
    b = _part(tmp_path / "p", "c1", ["s1"], [1])
    with pytest.raises(UserError, match="occurs twice"):
        chunks.merge_runs([a, b], tmp_path / "scores")
    c = _part(tmp_path / "q", "c2", ["s9"], [1])
    meta = json.loads((c / "run.json").read_text())
    (c / "run.json").write_text(json.dumps({**meta, "prior_version": "v2"}))
    with pytest.raises(UserError, match="scored differently"):
        chunks.merge_runs([a, c], tmp_path / "scores")
    assert not (tmp_path / "scores").exists() or not list((tmp_path / "scores").iterdir())


def _object_risk():
    return pd.DataFrame([
        {"object": "knife", "accident_type": "cut", "count": 8, "total": 10, "risk": 9 / 13, "excluded": False},
        {"object": "stove", "accident_type": "fire", "count": 6, "total": 10, "risk": 7 / 13, "excluded": False},
        {"object": "rare", "accident_type": "cut", "count": 1, "total": 1, "risk": 0.5 + 0.4, "excluded": True},
    ])


def test_build_summary_has_version_lineage_top_risks_and_report_link(tmp_path):
    manifest = {"version": "v1", "created_at": "2026-01-01T00:00:00Z", "params": {"k": 1, "types": ["cut"]},
                "inputs": [{"file": "neiss2023.csv", "profile": "neiss", "sha256": "f" * 64, "rows_loaded": 100}],
                "vocabulary": {"sha256": "a" * 64}, "tables": {"object_risk": {"rows": 3}}, "code_version": "abc"}
    report = tmp_path / "reports" / "v1" / "index.html"
    markdown, rows = build_summary(manifest, _object_risk(), report)
    assert [r["object"] for r in rows] == ["knife", "stove"]  # the excluded row is left out
    for needle in ("`v1`", "neiss2023.csv", "ffffffffffff", "| knife | cut | 0.6923 |", report.as_uri(), "`k=1`"):
        assert needle in markdown
    assert artifact_key("Prior", "V1_x") == "prior-v1-x"
    assert len(top_risks(_object_risk(), n=1)) == 1


def test_run_summary_counts_risky_scenes_per_type(tmp_path):
    run = tmp_path / "r"
    run.mkdir()
    (run / "run.json").write_text(json.dumps({"run": "r", "prior_version": "v1", "source": "demo.mat"}))
    pd.DataFrame([{"scene_id": s, "accident_type": t, "max_risk": m, "risky": m > 0.5}
                  for s, t, m in [("a", "cut", 0.9), ("b", "cut", 0.2), ("a", "fire", 0.7)]]).to_parquet(run / "scenes.parquet")
    pd.DataFrame([{"scene_id": "a", "object_id": 1, "label": "knife", "accident_type": "cut", "risk_final": 0.9,
                   "excluded": False}]).to_parquet(run / "objects.parquet")
    markdown, rows = run_summary(run)
    assert rows == [{"accident_type": "cut", "scenes": 2, "risky": 1, "max_risk": 0.9},
                    {"accident_type": "fire", "scenes": 1, "risky": 1, "max_risk": 0.7}]
    assert "2 scenes, 1 objects" in markdown and "| a | 1 | knife | cut | 0.9000 |" in markdown


def test_deployment_specs_and_cron_validation(home):
    from flows.deployments import deployment_specs, describe

    h = Home.resolve(home)
    (spec,) = deployment_specs(h, "5 4 * * 1")
    assert spec.full_name == "rebuild/rebuild" and spec.parameters == {"home": str(h.root), "fetch": True}
    assert describe([spec])[0]["schedule"] == {"cron": "5 4 * * 1", "timezone": "UTC"}
    assert deployment_specs(h)[0].cron == DEFAULT_CRON
    for bad in ("daily", "61 * * * *", "* * * *"):
        with pytest.raises(UserError, match="cron"):
            deployment_specs(h, bad)
