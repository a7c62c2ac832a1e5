"""Without a Prefect server, ``score --runner`` scores in chunks on plain executors (no Prefect import) and
gives the default runner's run; the executors' workers stop with the command."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from test_flows_scale import _same_run

SCRIPT = """
import json, sys
from demo_data.neiss import write_neiss_export
from demo_data.scenes import write_demo_mat
from flows import commands
from warehouse.home import Home

h = Home.resolve(sys.argv[1])
h.inbox.mkdir(parents=True)
commands.ingest(h, [write_neiss_export(h.inbox / "synthetic.csv", 600, 3, style="yearly")], "neiss")
version = commands.build_priors(h)["version"]
mat = write_demo_mat(h.inbox / "demo.mat")
runs = {"default": commands.score(h, mat, version, batch={}),
        "threads": commands.score(h, mat, version, runner="threads", workers=2, chunk_size=1, batch={}),
        "processes": commands.score(h, mat, version, runner="processes", workers=1, chunk_size=3, batch={})}
print(json.dumps({**{k: str(v) for k, v in runs.items()},
                  "prefect": sorted(m for m in sys.modules if m.split(".")[0] == "prefect")}))
"""


def test_runners_without_prefect_give_the_default_run(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    done = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path / "home")], env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["prefect"] == []
    for runner in ("threads", "processes"):
        assert out[runner] != out["default"]
        _same_run(Path(out["default"]), Path(out[runner]))
    assert not list((tmp_path / "home" / "scores").glob(".chunks-*"))
    assert not (tmp_path / "home" / "prefect").exists()
