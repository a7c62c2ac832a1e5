"""Generated (synthetic) and real batches in one warehouse: a build over both is refused in one
sentence unless asked for; each input says whether it is synthetic; the report's notice says which."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from demo_data.neiss import write_neiss_export
from priors.build import build_priors
from priors.store import PriorStore
from reports.build import write_report
from tests.warehouse_helpers import neiss_row, write_rows
from warehouse.errors import UserError
from warehouse.ingest import ingest_files

CLI = str(Path(sys.executable).with_name("homerisk"))


def _real_rows(n=40):
    """A small hand-made yearly file (not from the generator): knives, stairs, a stove fire."""
    rows = []
    for i in range(n):
        products, diagnosis, fire = [("464", "0", "0"), ("1842", "0", "0"), ("279", "666", "0")][i % 3], \
            ["59", "57", "51"][i % 3], ["0", "0", "1"][i % 3]
        rows.append(neiss_row(case=f"19{i:07d}", products=products, diagnosis=diagnosis, fire=fire))
    return rows


@pytest.fixture
def mixed(tmp_path):
    """A warehouse with one generated batch (1) and one real batch (2)."""
    db = tmp_path / "home" / "warehouse.duckdb"
    generated = write_neiss_export(tmp_path / "synthetic_neiss_300_seed7.csv", 300, 7, style="yearly")
    real = write_rows(tmp_path / "neiss2019.csv", _real_rows())
    [g] = ingest_files(db, [generated], "neiss")
    [r] = ingest_files(db, [real], "neiss")
    assert (g["synthetic"], r["synthetic"]) == (True, False)
    return db, tmp_path / "home" / "priors", g["rows_loaded"] + r["rows_loaded"]


def test_a_build_over_synthetic_and_real_batches_is_refused(mixed):
    db, priors, _ = mixed
    with pytest.raises(UserError) as refused:
        build_priors(db, priors)
    message = str(refused.value)
    assert message.count(". ") == 0 and message.endswith(".")          # one sentence
    assert "--batches 2" in message and "--sources" in message and "--allow-synthetic-mix" in message
    assert "synthetic_neiss_300_seed7.csv" in message and "neiss2019.csv" in message
    assert not priors.exists() or not list(priors.glob("manifests/*.json"))   # nothing published


def test_real_batches_alone_build_and_say_they_are_real(mixed, tmp_path):
    db, priors, _ = mixed
    version = build_priors(db, priors, batches=[2])["version"]
    manifest = PriorStore(priors).manifest(version)
    assert [(i["file"].endswith("neiss2019.csv"), i["synthetic"]) for i in manifest["inputs"]] == [(True, False)]
    html = write_report(priors, version, tmp_path / "reports").read_text()
    assert 'id="synthetic"' not in html                                 # real inputs, no run: no notice


def test_the_mix_when_asked_for_is_built_and_the_report_names_the_synthetic_batch(mixed, tmp_path):
    db, priors, _ = mixed
    version = build_priors(db, priors, allow_synthetic_mix=True)["version"]
    manifest = PriorStore(priors).manifest(version)
    assert [i["synthetic"] for i in manifest["inputs"]] == [True, False]
    html = write_report(priors, version, tmp_path / "reports").read_text()
    banner = html[html.index('id="synthetic"'):html.index("</div>", html.index('id="synthetic"'))]
    assert "synthetic_neiss_300_seed7.csv" in banner and "neiss2019.csv" not in banner
    assert "simulated annotators" not in banner and "scored scenes are generated" not in banner


def test_the_cli_refuses_in_one_sentence_and_builds_when_asked(mixed):
    db, _, loaded = mixed
    env = dict(os.environ, PREFECT_SERVER_ANALYTICS_ENABLED="false", DO_NOT_TRACK="1")
    for key in ("PREFECT_API_URL", "PREFECT_HOME"):
        env.pop(key, None)
    run = lambda *args: subprocess.run([CLI, "priors", "build", *args, "--home", str(db.parent), "--json"],
                                       capture_output=True, text=True, env=env, timeout=300)
    refused = run()
    assert refused.returncode == 1 and refused.stdout == "" and "Traceback" not in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1 and "--batches 2" in refused.stderr
    built = run("--sources", "neiss", "--allow-synthetic-mix")
    assert built.returncode == 0, built.stderr
    assert json.loads(built.stdout)["reports"] == loaded
