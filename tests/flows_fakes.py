"""Small stand-ins for the core packages, so the flows' orchestration is tested on its own.

They follow the contracts in docs/architecture.md closely enough for the flows: paths in, dicts out.
"""
from __future__ import annotations

import hashlib
import json
import sys
import types
from pathlib import Path

import pandas as pd


def _sha(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def ingest_files(db_path, files, profile, *, codes=None, progress=None):
    db = Path(db_path)
    state = json.loads(db.read_text()) if db.exists() else {}
    batches = []
    for f in files:
        sha = _sha(f)
        rows = max(0, len(Path(f).read_text().splitlines()) - 1)
        if "BROKEN" in Path(f).read_text():
            from warehouse.errors import UserError

            raise UserError(f"The file {f} has a broken header.")
        skipped = sha in state
        state[sha] = {"file": Path(f).name, "profile": profile, "rows": rows}
        batches.append({"file": str(f), "sha256": sha, "rows_read": rows, "rows_loaded": 0 if skipped else rows,
                        "rows_rejected": 0, "rows_duplicate": rows if skipped else 0, "skipped": skipped,
                        "source": "fake", "profile": profile, "products_without_code": 0})
        if progress:
            progress(1)
    db.write_text(json.dumps(state))
    return batches


FAIL_BUILD = {"on": False}


def build_priors(db_path, priors_dir, *, k=1.0, min_share=0.005, types=("cut", "fire", "fall"), **_):
    state = json.loads(Path(db_path).read_text())
    version = hashlib.sha256(json.dumps([sorted(state), k, min_share, list(types)]).encode()).hexdigest()[:12]
    priors = Path(priors_dir)
    manifest = priors / "manifests" / f"{version}.json"
    if manifest.exists():
        return {"version": version, "published": False, "objects": 2, "pairs": 1}
    if FAIL_BUILD["on"]:
        raise RuntimeError("disk full while writing object_risk")
    folder = priors / "object_risk" / f"version={version}"
    folder.mkdir(parents=True)
    rows = [{"object": o, "accident_type": t, "count": c, "total": 10, "share": 0.5, "risk_raw": c / 10,
             "risk": (c + k) / (10 + 3 * k), "excluded": False, "exclusion_reason": None}
            for o, t, c in [("knife", "cut", 8), ("stove", "fire", 6), ("knife", "fire", 1), ("stove", "cut", 0)]]
    pd.DataFrame(rows).to_parquet(folder / "data.parquet")
    manifest.parent.mkdir(parents=True, exist_ok=True)
    manifest.write_text(json.dumps({
        "version": version, "created_at": "2026-01-01T00:00:00Z", "params": {"k": k, "min_share": min_share},
        "inputs": [{"file": v["file"], "sha256": s, "profile": v["profile"], "rows_loaded": v["rows"]} for s, v in state.items()],
        "vocabulary": {"sha256": "ab" * 32}, "tables": {"object_risk": {"rows": 4}}, "code_version": "test"}))
    return {"version": version, "published": True, "objects": 2, "pairs": 1}


class PriorVersion:
    def __init__(self, priors, version):
        self.version = version
        self.manifest = json.loads((priors / "manifests" / f"{version}.json").read_text())
        self.object_risk = pd.read_parquet(priors / "object_risk" / f"version={version}" / "data.parquet")


class PriorStore:
    def __init__(self, priors_dir):
        self.root = Path(priors_dir)

    def list(self):
        found = [json.loads(p.read_text()) for p in (self.root / "manifests").glob("*.json")]
        return sorted(found, key=lambda m: m["created_at"], reverse=True)

    def resolve(self, version):
        if version == "latest":
            versions = self.list()
            if not versions:
                from warehouse.errors import UserError

                raise UserError(f"There is no prior version in {self.root} yet.")
            return versions[0]["version"]
        return version

    def manifest(self, version):
        return json.loads((self.root / "manifests" / f"{version}.json").read_text())

    def load(self, version):
        return PriorVersion(self.root, version)


FAIL_REPORT = {"on": False}


def write_report(priors_dir, version, reports_dir, *, run_dir=None):
    if FAIL_REPORT["on"]:
        raise RuntimeError("template missing")
    version = PriorStore(priors_dir).resolve(version)
    path = Path(reports_dir) / version / "index.html"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"<html>{version}</html>")
    return path


def install(monkeypatch) -> None:
    """Put the fakes where the flows import them from."""
    for name, attrs in {"warehouse.ingest": {"ingest_files": ingest_files},
                        "priors.build": {"build_priors": build_priors},
                        "priors.store": {"PriorStore": PriorStore, "PriorVersion": PriorVersion},
                        "reports.build": {"write_report": write_report}}.items():
        module = types.ModuleType(name)
        module.__dict__.update(attrs)
        monkeypatch.setitem(sys.modules, name, module)
    FAIL_BUILD["on"] = FAIL_REPORT["on"] = False
