"""The wheel: built from the tree, installed non-editable into a fresh venv, it runs `demo` and
`ingest --backfill` from a temp folder (no import from the source tree), and ships no bench/."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SKIP = shutil.ignore_patterns(".git", ".venv", "var", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache",
                              ".hypothesis")
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel, built from a copy of the tree (a build writes build/ and *.egg-info beside the sources)."""
    tmp = tmp_path_factory.mktemp("wheel")
    tree = tmp / "tree"
    shutil.copytree(ROOT, tree, ignore=SKIP)
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation",
                    "--wheel-dir", str(tmp / "dist"), str(tree)], check=True, capture_output=True, timeout=300)
    [built] = (tmp / "dist").glob("homerisk-*.whl")
    return built


@pytest.fixture(scope="module")
def installed(wheel, tmp_path_factory) -> Path:
    """A fresh venv with the wheel installed (non-editable); its dependencies come from this
    interpreter's site-packages through a .pth file, so nothing is downloaded. Returns its bin/."""
    env_dir = tmp_path_factory.mktemp("venv")
    venv.EnvBuilder(with_pip=False).create(env_dir)
    python = env_dir / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    # only the dependencies: a .pth line adds a folder, it does not run that folder's .pth files (the editable install's)
    Path(site, "shared-dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation",
                    "--ignore-installed", "--no-index", str(wheel)], check=True, capture_output=True, timeout=300)
    return env_dir / "bin"


def _clean_env(tmp: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PREFECT_API_URL", "PREFECT_HOME",
                                                            "HOMERISK_HOME", "VIRTUAL_ENV")}
    return dict(env, HOME=str(tmp), PREFECT_SERVER_ANALYTICS_ENABLED="false", DO_NOT_TRACK="1")


def test_the_wheel_ships_every_data_folder_and_no_bench(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert not [n for n in names if n.startswith(("bench/", "tests/"))]
    for folder in ROOT.glob("*/"):
        if not (folder / "__init__.py").exists() or folder.name in ("bench", "tests"):
            continue
        for path in folder.rglob("*"):
            if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc":
                assert path.relative_to(ROOT).as_posix() in names, f"{path.relative_to(ROOT)} is not in the wheel"


def test_the_installed_wheel_runs_demo_and_backfill_from_elsewhere(installed, tmp_path, neiss_1000):
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    env = _clean_env(tmp_path)
    where = subprocess.run([str(installed / "python"), "-c", "import flows, warehouse; print(flows.__file__, warehouse.__file__)"],
                           cwd=cwd, env=env, capture_output=True, text=True, check=True).stdout
    assert str(ROOT) not in where and str(installed.parent) in where, where

    def homerisk(*args) -> dict:
        done = subprocess.run([str(installed / "homerisk"), *args, "--home", str(tmp_path / "home"), "--json"],
                              cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr[-2000:]
        return json.loads(done.stdout)

    demo = homerisk("demo")
    assert Path(demo["report"]).exists() and demo["version"]
    homerisk("ingest", str(neiss_1000), "--profile", "neiss-decoded")
    [filled] = homerisk("ingest", "--backfill", str(neiss_1000), "--profile", "neiss-decoded")["batches"]
    assert filled["reports"] == 1000 and filled["fields"]
