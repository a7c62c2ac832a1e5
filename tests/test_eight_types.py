"""``--types cut,fire,fall,tipover,poisoning,choking,drowning,shock`` end to end on generated data:
an eight-type hierarchical prior → scoring → run files (heatmaps per type) → nav2 masks per type."""
from __future__ import annotations

import json

import numpy as np

from estimator.runs import write_run
from estimator.scoring import Scorer
from estimator.sources import load_scenes
from navigation.export import export_run
from navigation_scenes import box_scene
from priors.build import build_priors
from priors.store import PriorStore
from test_navigation_cli import write_frame
from priors_fakes import make_warehouse, write_vocabulary

TYPES = ("cut", "fire", "fall", "tipover", "poisoning", "choking", "drowning", "shock")


def test_eight_types_run_through_priors_scoring_heatmaps_and_costmaps(tmp_path):
    reports, i = [], 0
    for code, types, n in ((4057, ["tipover"], 6), (4057, ["fall"], 20), (1807, ["fall"], 30), (1807, ["drowning"], 1),
                           (1931, ["poisoning"], 12), (1630, ["choking"], 9), (4057, ["cut"], 3), (4061, ["shock"], 4)):
        for _ in range(n):
            i += 1
            reports.append({"id": i, "products": [code], "types": types})
    for _ in range(5):
        i += 1
        reports.append({"id": i, "products": [4057, 1807], "types": ["tipover"]})
    db = tmp_path / "w.duckdb"
    make_warehouse(db, reports)
    vocab = write_vocabulary(tmp_path / "v.csv", [("table", "product_code", "4057"), ("floor", "product_code", "1807"),
                                                  ("medicine", "product_code", "1931"), ("coins", "product_code", "1630"),
                                                  ("electrical outlet", "product_code", "4061")])
    out = build_priors(db, tmp_path / "priors", types=",".join(TYPES), vocabulary=vocab, min_share=0.0,
                       smoothing="hierarchical", pair_smoothing="hierarchical", populations="all,under-5")
    prior = PriorStore(tmp_path / "priors").load(out["version"])
    assert prior.types == TYPES and prior.risk_matrix(["table"]).shape == (1, 8)
    assert max(TYPES[3:], key=lambda t: prior.risk("table", t)) == "tipover"
    assert prior.phi_tensor(["table", "floor"]).shape == (8, 2, 2)

    source = write_frame(tmp_path / "frames" / "0001", box_scene(hole=False))
    scorer = Scorer(prior, modes=("damped",))
    results = [scorer.score(s) for s in load_scenes(source)]
    run_dir = write_run(tmp_path / "scores", results, prior_version=prior.version, params=scorer.params,
                        source=str(source))
    assert json.loads((run_dir / "run.json").read_text())["types"] == list(TYPES)
    with np.load(next((run_dir / "heatmaps").glob("*.npz"))) as maps:
        assert sorted(maps.files) == sorted(TYPES)
    exported = export_run(run_dir, camera_height=1.0, camera_pitch=0.0)
    names = {f if isinstance(f, str) else f["path"] for f in exported["files"]}
    for t in TYPES:
        assert any(f"_{t}_speed.png" in n for n in names) and any(f"_{t}_keepout.pgm" in n for n in names)
