"""``score --runner``: chunked scoring on threads, processes and Dask gives the default runner's run."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

pytestmark = pytest.mark.prefect


@pytest.fixture(scope="module")
def scored_home(tmp_path_factory, prefect_harness):
    """A data home with a prior from a synthetic NEISS export, the demo's .mat and a default run."""
    from demo_data.scenes import write_demo_mat
    from flows import commands
    from warehouse.home import Home
    from demo_data.neiss import write_neiss_export

    h = Home.resolve(tmp_path_factory.mktemp("scale") / "home")
    h.inbox.mkdir(parents=True)
    export = write_neiss_export(h.inbox / "synthetic.csv", 600, 3, style="yearly")
    mat = write_demo_mat(h.inbox / "demo.mat")
    commands.ingest(h, [export], "neiss")
    version = commands.build_priors(h)["version"]
    default = commands.score(h, mat, "latest", batch={})  # batched propagation, as `homerisk score` does
    return h, mat, version, default


def _same_run(a, b) -> None:
    for table in ("objects.parquet", "scenes.parquet", "edges.parquet"):
        pd.testing.assert_frame_equal(pd.read_parquet(a / table), pd.read_parquet(b / table))
    ja, jb = (json.loads((d / "run.json").read_text()) for d in (a, b))
    assert {k: ja[k] for k in ("prior_version", "params", "modes", "scene_ids")} == \
           {k: jb[k] for k in ("prior_version", "params", "modes", "scene_ids")}
    maps_a = sorted(p.relative_to(a) for p in a.rglob("*.npz"))
    assert maps_a == sorted(p.relative_to(b) for p in b.rglob("*.npz")) and maps_a
    for rel in maps_a:
        with np.load(a / rel) as x, np.load(b / rel) as y:
            assert sorted(x.files) == sorted(y.files)
            for name in x.files:
                np.testing.assert_array_equal(x[name], y[name])


def test_default_run_is_complete_and_leaves_no_chunk_files(scored_home):
    h, _, version, default = scored_home
    meta = json.loads((default / "run.json").read_text())
    assert meta["prior_version"] == version and meta["scenes"] > 1
    assert not list(h.scores.glob(".chunks-*"))


def test_threads_runner_in_small_chunks_gives_the_same_run(scored_home):
    from flows import commands

    h, mat, version, default = scored_home
    run = commands.score(h, mat, version, runner="threads", workers=2, chunk_size=1, batch={})
    _same_run(default, run)
    assert not list(h.scores.glob(".chunks-*"))


def test_dask_runner_on_an_existing_cluster_gives_the_same_run(scored_home):
    distributed = pytest.importorskip("distributed")
    from flows import commands

    h, mat, version, default = scored_home
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False, protocol="tcp",
                                  dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1")
        run = commands.score(h, mat, version, runner=f"dask={cluster.scheduler_address}", chunk_size=2, batch={})
    _same_run(default, run)


@pytest.mark.slow
@pytest.mark.parametrize("runner", ["processes", "dask"])
def test_process_runners_give_the_same_run(scored_home, runner):
    from flows import commands

    h, mat, version, default = scored_home
    run = commands.score(h, mat, version, runner=runner, workers=1, chunk_size=3, batch={})
    _same_run(default, run)


def test_a_bad_runner_or_chunk_size_is_a_user_error(scored_home):
    from flows import commands
    from warehouse.errors import UserError

    h, mat, version, _ = scored_home
    for kwargs in ({"runner": "spark"}, {"runner": "threads=tcp://x:1"}, {"runner": "threads", "chunk_size": 0}):
        with pytest.raises(UserError):
            commands.score(h, mat, version, **kwargs)


def test_scene_by_scene_scoring_gives_the_same_run(scored_home):
    from flows import commands

    h, mat, version, default = scored_home
    _same_run(default, commands.score(h, mat, version, runner="threads", chunk_size=4, batch=None))


def test_no_scene_is_a_user_error_on_every_runner(scored_home):
    from flows import commands
    from warehouse.errors import UserError

    h, mat, version, _ = scored_home
    empty = h.root / "empty.json"
    empty.write_text('{"scenes": []}')
    before = sorted(h.scores.iterdir())
    for runner in (None, "threads"):
        with pytest.raises(UserError, match=r"^No scene was found in .*empty.json.$"):
            commands.score(h, empty, version, runner=runner, batch={})
    assert sorted(h.scores.iterdir()) == before
