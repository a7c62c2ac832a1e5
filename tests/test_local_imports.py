"""Imports inside functions stay only where they keep a command fast, and say so (issue 24):
``bench.tools.local_imports`` lists them; quick commands load none of the heavy libraries."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bench.tools.local_imports import MARKER, local_imports

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("pandas", "pyarrow", "scipy", "torch", "prefect", "cv2", "numba", "onnxruntime", "onnx", "matplotlib",
         "jinja2", "h5py", "openpyxl", "distributed", "fastapi", "uvicorn")
LOADED = """
import json, sys
sys.argv = ["homerisk", *sys.argv[1:]]
from flows.cli import main
try:
    main()
except SystemExit:
    pass
print(json.dumps(sorted({m.split(".")[0] for m in sys.modules})))
"""


def test_every_import_inside_a_function_of_the_production_packages_says_why():
    found = local_imports()
    assert found, "the scan found no import inside a function: it is looking in the wrong place"
    unmarked = [f"{f['file']}:{f['line']} {f['function']} ({', '.join(f['modules'])})" for f in found if not f["lazy"]]
    assert not unmarked, (f"imports inside functions without '{MARKER} <why>' on one of the function's import "
                          f"lines (move them to the module's top, or say what they keep fast):\n" + "\n".join(unmarked))


def test_the_scan_sees_unmarked_marked_nested_and_multi_line_imports(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "mod.py").write_text(
        "import json\n\n"
        "def plain():\n    import os\n    return os\n\n"
        "def marked():\n    from json import (dumps,\n                      loads)  # lazy: a reason\n"
        "    import re\n    return dumps, loads, re\n\n"
        "class Box:\n    import math\n\n    def method(self):\n        def inner():\n            import csv  # not the marker\n"
        "            return csv\n        return inner\n", encoding="utf-8")
    found = {(f["function"], f["line"]): (f["modules"], f["lazy"]) for f in local_imports(tmp_path, ("pkg",))}
    assert found == {("plain", 4): (["os"], False), ("marked", 8): (["json"], True), ("marked", 10): (["re"], True),
                     ("Box.method.inner", 18): (["csv"], False)}


@pytest.mark.parametrize("args", [["priors", "list", "--json"], ["score", "--help"], ["--help"]])
def test_quick_commands_import_none_of_the_heavy_libraries(tmp_path, args):
    env = {k: v for k, v in os.environ.items() if not k.startswith("PREFECT_")}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    home = ["--home", str(tmp_path / "home")] if "--help" not in args else []
    done = subprocess.run([sys.executable, "-c", LOADED, *args, *home], env=env, capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    loaded = set(json.loads(done.stdout.strip().splitlines()[-1]))
    assert "flows" in loaded
    assert not loaded & set(HEAVY), (args, sorted(loaded & set(HEAVY)))
    if args[0] != "priors":
        assert not loaded & {"numpy", "duckdb"}, (args, sorted(loaded & {"numpy", "duckdb"}))
