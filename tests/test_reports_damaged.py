"""Reports on damaged runs are one sentence naming the file; a report is replaced in one step (issue 17)."""
from __future__ import annotations

import os

import pytest

import warehouse.atomic as atomic
from evaluation_fakes import FAKE_REPORTS, publish_fake_prior, standard_case
from reports.build import write_report
from warehouse.errors import UserError


def _damage(run_dir, how):
    if how == "truncated scenes.parquet":
        path = run_dir / "scenes.parquet"
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif how == "missing objects.parquet":
        (run_dir / "objects.parquet").unlink()
    elif how == "bad run.json":
        (run_dir / "run.json").write_text("[1, 2]")
    elif how == "run.json not JSON":
        (run_dir / "run.json").write_text("{ broken")
    elif how == "missing .npz":
        next((run_dir / "heatmaps").glob("*.npz")).unlink()
    elif how == "corrupt .npz":
        path = next((run_dir / "heatmaps").glob("*.npz"))
        path.write_bytes(b"PK\x03\x04 not a zip at all")
    elif how == "corrupt evaluation.json":
        (run_dir / "evaluation.json").write_text("{")


@pytest.mark.parametrize("how", ["truncated scenes.parquet", "missing objects.parquet", "bad run.json",
                                 "run.json not JSON", "missing .npz", "corrupt .npz", "corrupt evaluation.json"])
def test_a_report_on_a_damaged_run_is_one_sentence(tmp_path, how):
    priors = tmp_path / "priors"
    publish_fake_prior(priors, FAKE_REPORTS)
    run_dir, _ = standard_case(tmp_path)
    _damage(run_dir, how)
    with pytest.raises(UserError, match=f"Run {run_dir} is damaged: .*score its scenes again") as err:
        write_report(priors, "latest", tmp_path / "reports", run_dir=run_dir)
    assert "\n" not in str(err.value)
    assert not list((tmp_path / "reports").glob("*/index.html"))     # nothing half-written


def test_a_report_is_swapped_in_whole_and_a_leftover_old_folder_is_put_back(tmp_path, monkeypatch):
    priors = tmp_path / "priors"
    version = publish_fake_prior(priors, FAKE_REPORTS)
    reports = tmp_path / "reports"
    first = write_report(priors, version, reports)
    inode = first.parent.stat().st_ino
    second = write_report(priors, version, reports)
    assert second == first and second.parent.stat().st_ino != inode      # a new folder, swapped in
    assert sorted(p.name for p in reports.iterdir()) == [version]         # nothing left beside it
    # a writer of the fallback (no atomic swap) killed between its renames left only .<V>.old
    os.rename(reports / version, reports / f".{version}.old")
    monkeypatch.setattr(atomic, "exchange", lambda a, b: False)
    atomic.restore_folder(reports / version)
    assert (reports / version / "index.html").is_file() and not (reports / f".{version}.old").exists()
    assert write_report(priors, version, reports).is_file()
    assert sorted(p.name for p in reports.iterdir()) == [version]


def test_a_damaged_older_version_does_not_stop_the_report_of_the_latest(tmp_path):
    priors = tmp_path / "priors"
    old = publish_fake_prior(priors, FAKE_REPORTS, file="a.csv", tag="a")
    new = publish_fake_prior(priors, FAKE_REPORTS + [(["knife"], {"cut"})], file="b.csv", tag="b")
    path = priors / "manifests" / f"{old}.json"
    path.unlink()
    path.write_text("{ broken")
    html = write_report(priors, new, tmp_path / "reports").read_text()
    assert "first published version" in html                 # the damaged one is no baseline
    with pytest.raises(UserError, match=f"Prior version {old} is damaged"):
        write_report(priors, old, tmp_path / "reports")
