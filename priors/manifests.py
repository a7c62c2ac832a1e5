"""The manifests of a priors folder, read without pandas or Arrow (``homerisk priors list`` answers fast).

:class:`Manifests` lists, resolves and reads the versions' manifests; ``priors.store.PriorStore``
adds their tables. Layout and manifest fields: DESIGN §4, docs/priors.md ("The store").
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from warehouse.errors import UserError

TABLES = ("object_risk", "pair_risk")
DATA_FILE = "data.parquet"
LATEST = "latest.json"


def manifest_path(priors_dir: Path, version: str) -> Path:
    return Path(priors_dir) / "manifests" / f"{version}.json"


def manifest_problem(data, version: str) -> str | None:
    """Why a parsed manifest cannot be used (wrong shape), or None."""
    name = f"manifests/{version}.json"
    if not isinstance(data, dict):
        return f"{name} holds a JSON {type(data).__name__}, not a manifest object"
    missing = [k for k in ("version", "created_at", "params", "inputs", "vocabulary", "tables", "reports")
               if k not in data]
    if missing:
        return f"{name} lacks {', '.join(missing)}"
    if data["version"] != version:
        return f"{name} names version {data['version']!r}"
    params, tables, vocab = data["params"], data["tables"], data["vocabulary"]
    if not isinstance(params, dict) or not isinstance(params.get("types"), list) or not params["types"]:
        return f"{name} has no list of accident types under params"
    if not isinstance(vocab, dict) or not isinstance(vocab.get("sha256"), str):
        return f"{name} has no vocabulary sha256"
    if not isinstance(data["inputs"], list) or not isinstance(data["created_at"], str):
        return f"{name} has malformed inputs or created_at"
    for table in TABLES:
        entry = tables.get(table) if isinstance(tables, dict) else None
        if not (isinstance(entry, dict) and isinstance(entry.get("path"), str) and isinstance(entry.get("sha256"), str)
                and isinstance(entry.get("rows"), int)):
            return f"{name} does not describe its {table} table (path, sha256, rows)"
        if entry["path"] != f"{table}/version={version}/{DATA_FILE}":
            return f"{name} places its {table} table at {entry['path']!r}"
    return None


def read_manifest(priors_dir: Path, version: str) -> dict:
    """One version's manifest, checked; a damaged one is a UserError that says how to repair it."""
    path = manifest_path(priors_dir, version)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        problem = manifest_problem(data, version)
    except FileNotFoundError:
        raise UserError(f"No prior version '{version}' in {priors_dir}; 'homerisk priors list' shows the versions.") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        problem = f"manifests/{version}.json is not valid JSON ({err})"
    if problem:
        raise UserError(f"Prior version {version} is damaged: {problem}; {REPAIR_HINT}")
    return data


REPAIR_HINT = ("run 'homerisk priors build' with its parameters again to republish it "
               "(or remove the manifest to drop the version).")


class Manifests:
    """The versions' manifests in one priors folder."""

    def __init__(self, priors_dir: str | Path):
        self.dir = Path(priors_dir)

    def list(self) -> list[dict]:
        """Versions, newest first: ``version, created_at, params, reports``. A damaged manifest is
        listed too (last), with ``problem`` saying what is wrong, never silently left out."""
        out, damaged = [], []
        for path in sorted((self.dir / "manifests").glob("*.json")):
            try:
                m = read_manifest(self.dir, path.stem)
            except UserError as err:
                damaged.append({"version": path.stem, "created_at": None, "params": None, "reports": None,
                                "problem": str(err)})
                continue
            out.append({"version": m["version"], "created_at": m["created_at"],
                        "params": m["params"], "reports": m["reports"]})
        out.sort(key=lambda v: (v["created_at"], v["version"]), reverse=True)
        return out + damaged

    def latest(self) -> str | None:
        """The version recorded by the last build (``latest.json``); None when there is no record. A
        record that cannot be read, names no plain id, or names a version no longer in the store is a
        UserError: ``latest`` never moves by itself to another version."""
        path = self.dir / LATEST
        if not os.path.lexists(path):
            return None
        repair = "run 'homerisk priors build' to record it again, or name a version ('homerisk priors list')"
        try:
            version = json.loads(path.read_text(encoding="utf-8")).get("version")
        except (OSError, ValueError, AttributeError) as err:
            why = "a folder" if path.is_dir() else f"not readable JSON ({getattr(err, 'strerror', None) or type(err).__name__})"
            raise UserError(f"The record of the latest prior version, {path}, is damaged ({why}); {repair}.") from None
        if not (isinstance(version, str) and plain_id(version)):
            raise UserError(f"The record of the latest prior version, {path}, is damaged (no version id in it); {repair}.")
        if not manifest_path(self.dir, version).exists():
            raise UserError(f"The record of the latest prior version, {path}, names {version}, which is not in the store; {repair}.")
        return version

    def resolve(self, version: str) -> str:
        """A version id, or ``latest``: the version that the last build gave, published or not (so
        after ``ingest --drop-batch`` and a rebuild it is the version of the remaining batches);
        a store without that record: the newest by ``created_at``. ``latest`` never moves past a
        damaged version to an older one: that is a UserError, as is an unknown id."""
        if version == "latest":
            recorded = self.latest()
            if recorded is not None:
                read_manifest(self.dir, recorded)          # damaged: the UserError says how to repair it
                return recorded
            versions = self.list()
            damaged = [v for v in versions if v.get("problem")]
            if damaged:
                raise UserError(f"Cannot tell which prior version is 'latest': {damaged[0]['problem']}")
            if not versions:
                raise UserError(f"No prior version in {self.dir} yet; build one with 'homerisk priors build'.")
            return versions[0]["version"]
        if not plain_id(version) or not manifest_path(self.dir, version).exists():
            raise UserError(f"No prior version '{version}' in {self.dir}; 'homerisk priors list' shows the versions.")
        return version

    def manifest(self, version: str) -> dict:
        return read_manifest(self.dir, self.resolve(version))


def plain_id(version: str) -> bool:
    return bool(version) and "/" not in version and "\\" not in version and not version.startswith(".")
