"""Shared fixtures: the real data in ../shared/data (skipped when absent) and a temp data home."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHARED_DATA = ROOT.parent / "shared" / "data"

os.environ.setdefault("PREFECT_SERVER_ANALYTICS_ENABLED", "false")
os.environ.setdefault("DO_NOT_TRACK", "1")
os.environ.pop("PREFECT_API_URL", None)
os.environ.setdefault("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "90")  # busy 2-core CI boxes
os.environ.setdefault("PREFECT_API_BLOCKS_REGISTER_ON_START", "false")


def shared_file(*parts: str) -> Path:
    """A file under ../shared/data, or skip the test with a clear reason."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"real data not available: {path} is absent (../shared/data is not beside this clone)")
    return path


@pytest.fixture
def home(tmp_path) -> Path:
    """A fresh data home."""
    path = tmp_path / "home"
    path.mkdir()
    return path


@pytest.fixture
def neiss_10000() -> Path:
    return shared_file("neiss", "neiss_2017_2021_sample_10000.csv")


@pytest.fixture
def neiss_1000() -> Path:
    return shared_file("neiss", "neiss_2014_2023_sample_1000.csv")


@pytest.fixture
def neiss_100() -> Path:
    return shared_file("neiss", "neiss_2014_2023_sample_100.csv")


@pytest.fixture
def neiss_codes() -> Path:
    return shared_file("neiss", "neiss_fmt_codes.csv")


@pytest.fixture
def nyu_frames() -> Path:
    return shared_file("nyu", "frames")


@pytest.fixture
def nyu_classes() -> Path:
    return shared_file("nyu", "classes")


@pytest.fixture(scope="session")
def prefect_harness(tmp_path_factory):
    """ONE Prefect test server (temporary database) for the whole session; only Prefect tests use it."""
    os.environ.setdefault("PREFECT_HOME", str(tmp_path_factory.mktemp("prefect-home")))
    from prefect.testing.utilities import prefect_test_harness

    with prefect_test_harness(server_startup_timeout=90):
        yield
