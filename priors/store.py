"""The versioned prior store (DESIGN §3–§4) and its reader.

Layout under the priors folder (the public paths of DESIGN §3 are symbolic links)::

    object_risk -> .live/object_risk     object_risk/version=<V>/data.parquet
    pair_risk   -> .live/pair_risk       pair_risk/version=<V>/data.parquet
    manifests   -> .live/manifests       manifests/<V>.json
    .live -> .generations/<G>            <- the one rename that publishes
    .generations/<G>/                    <- one complete, immutable state of the store
    vocabularies/<sha256>.csv            <- the exact vocabulary each version was built with
    roles/<sha256>.csv                   <- the exact roles table (object | surface) of each version
    families/<sha256>.csv                <- the product family table of each hierarchical version
    latest.json                          <- what ``latest`` means: the last build (see PriorStore.resolve)
    .staging/  .publish.lock  .damaged/  <- private to publishers

Publishing (under a file lock) writes the new version into a new generation folder that also
holds hard links to every published file, fsyncs it, and then renames one symbolic link,
``.live``, onto it (the previous generation is removed by the next build). Readers (the store,
or a plain ``read_parquet('…/object_risk/*/*.parquet')``) see either the old generation or the
new one, never a version without its manifest or a manifest without its tables. Published files are never written again; a damaged version is republished
whole by the next build of the same inputs (its old files are kept under ``.damaged/``).
"""
from __future__ import annotations

import ctypes
import hashlib
import io
import json
import math
import os
import shutil
import uuid
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
from filelock import FileLock

from priors.manifests import (DATA_FILE, LATEST, REPAIR_HINT, TABLES, Manifests, manifest_path,  # noqa: F401
                              manifest_problem, plain_id, read_manifest)
from priors import hierarchy
from priors.roles import manifest_surfaces
from warehouse import faults
from warehouse.errors import UserError
from warehouse.files import sha256_file

METADATA_PREFIX = "homerisk."
OBJECT_SCHEMA = pa.schema([
    ("object", pa.string()), ("accident_type", pa.string()), ("count", pa.int64()), ("total", pa.int64()),
    ("share", pa.float64()), ("risk_raw", pa.float64()), ("risk", pa.float64()), ("excluded", pa.bool_()),
    ("exclusion_reason", pa.string()),
])
PAIR_SCHEMA = pa.schema([
    ("object_a", pa.string()), ("object_b", pa.string()), ("accident_type", pa.string()),
    ("count", pa.int64()), ("total", pa.int64()), ("phi", pa.float64()),
])
# DESIGN §1b/§4: both tables also carry the population and the national (survey-weighted) figures
NATIONAL_FIELDS = [
    ("population", pa.string()),
    ("national_estimate", pa.float64()), ("national_estimate_cv", pa.float64()),
    ("national_total", pa.float64()), ("national_total_cv", pa.float64()),
    ("share_weighted", pa.float64()), ("share_weighted_se", pa.float64()),
    ("unstable", pa.bool_()), ("unstable_reason", pa.string()),
]
# OBJECT_SCHEMA / PAIR_SCHEMA stay the DESIGN §4 core columns (callers select them); the files carry
# the core columns then NATIONAL_FIELDS (publish fills those a caller's table lacks)
SCHEMAS = {"object_risk": pa.schema(list(OBJECT_SCHEMA) + [pa.field(n, t) for n, t in NATIONAL_FIELDS]),
           "pair_risk": pa.schema(list(PAIR_SCHEMA) + [pa.field(n, t) for n, t in NATIONAL_FIELDS])}
UNKNOWN_REASON = "not in prior vocabulary"
PUBLIC = TABLES + ("manifests",)       # the public folders, each a link into the live generation
LIVE, GENERATIONS = ".live", ".generations"
FINITE_COLUMNS = {"object_risk": ("share", "risk", "risk_raw"), "pair_risk": ("phi",)}
ALL_POPULATION = "all"


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def key_metadata(manifest: dict, table: str) -> dict[bytes, bytes]:
    """The key facts that also go into each Parquet file's key-value metadata."""
    facts = {
        "version": manifest["version"],
        "table": table,
        "params": json.dumps(manifest["params"], sort_keys=True),
        "smoothing": json.dumps(manifest["smoothing"], sort_keys=True),
        "vocabulary_sha256": manifest["vocabulary"]["sha256"],
        "inputs": json.dumps([i["sha256"] for i in manifest["inputs"]]),
        "reports": str(manifest["reports"]),
        "code_version": manifest["code_version"],
        "manifest_sha256": manifest_digest(manifest),
    }
    return {(METADATA_PREFIX + k).encode(): v.encode() for k, v in facts.items()}


def manifest_digest(manifest: dict) -> str:
    """sha256 of the manifest without its ``tables`` entry (which the files' own hashes check);
    each Parquet file carries it, so ``verify`` notices any edit of the manifest."""
    body = {k: v for k, v in manifest.items() if k != "tables"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, ensure_ascii=False).encode()).hexdigest()


def read_key_metadata(path: Path) -> dict[str, str]:
    """The ``homerisk.*`` key-value metadata of one Parquet file."""
    meta = pq.read_schema(path).metadata or {}
    return {k.decode()[len(METADATA_PREFIX):]: v.decode() for k, v in meta.items()
            if k.decode().startswith(METADATA_PREFIX)}


def publish(priors_dir: str | Path, manifest: dict, tables: dict[str, pa.Table], vocabulary_bytes: bytes,
            roles_bytes: bytes | None = None, families_bytes: bytes | None = None) -> bool:
    """Atomically publish one version; False (nothing written) when it is already published intact.

    ``manifest`` lacks ``created_at`` and ``tables``; both are filled in here. A version that is
    there but damaged (``verify`` fails) is republished whole. Either way it becomes ``latest``.
    Non-finite values in the tables or the smoothing record are a UserError (nothing written).
    """
    priors_dir = Path(priors_dir)
    version = manifest["version"]
    priors_dir.mkdir(parents=True, exist_ok=True)
    _refuse_non_finite(version, manifest, tables)
    with FileLock(str(priors_dir / ".publish.lock")):
        _tidy(priors_dir)
        damaged = None
        if manifest_path(priors_dir, version).exists():
            check = PriorStore(priors_dir).verify(version)
            if check["ok"]:
                mark_latest(priors_dir, version)
                return False
            damaged = check["problems"]
        staging = priors_dir / ".staging" / f"{version}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        try:
            manifest = dict(manifest, created_at=datetime.now(timezone.utc).isoformat(timespec="microseconds").replace("+00:00", "Z"),
                            tables={})
            if damaged:
                manifest["repaired"] = damaged
            for table in TABLES:
                data = _complete(tables[table], SCHEMAS[table]).cast(SCHEMAS[table])
                target = staging / table / f"version={version}" / DATA_FILE
                target.parent.mkdir(parents=True)
                data = data.replace_schema_metadata(key_metadata(manifest, table))
                pq.write_table(data, target, compression="zstd")
                _fsync_file(target)
                manifest["tables"][table] = {"path": f"{table}/version={version}/{DATA_FILE}",
                                             "sha256": sha256_file(target), "rows": data.num_rows}
            staged_manifest = staging / "manifests" / f"{version}.json"
            staged_manifest.parent.mkdir(parents=True)
            staged_manifest.write_text(json.dumps(manifest, indent=2, ensure_ascii=False) + "\n", encoding="utf-8")
            _fsync_file(staged_manifest)
            _store_vocabulary(priors_dir, manifest["vocabulary"]["sha256"], vocabulary_bytes)
            if roles_bytes is not None:
                _store_vocabulary(priors_dir, manifest["roles"]["sha256"], roles_bytes, folder="roles")
            if families_bytes is not None:     # a hierarchical version's product family table
                _store_vocabulary(priors_dir, manifest["families"]["sha256"], families_bytes, folder="families")
            if damaged:
                _set_aside(priors_dir, version)
            faults.reached("publish:staged")
            _swap_generation(priors_dir, staging, version)
            faults.reached("publish:swapped")
            mark_latest(priors_dir, version)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)   # a failed write (full disk, ...) leaves nothing
            shutil.rmtree(priors_dir / ".staging", ignore_errors=True)
            raise
        shutil.rmtree(priors_dir / ".staging", ignore_errors=True)
    return True


def _complete(data: pa.Table, schema: pa.Schema) -> pa.Table:
    """The table in the schema's column order; a missing population column is ``all`` and missing
    national columns are null (a source without a survey design; tables made by older code)."""
    columns = []
    for f in schema:
        if f.name in data.column_names:
            columns.append(data.column(f.name))
        elif f.name == "population":
            columns.append(pa.array([ALL_POPULATION] * data.num_rows, pa.string()))
        elif f.name in dict(NATIONAL_FIELDS):
            columns.append(pa.nulls(data.num_rows, f.type))
        else:
            raise ValueError(f"table lacks the column {f.name!r}")
    return pa.table(columns, names=schema.names)


def _refuse_non_finite(version: str, manifest: dict, tables: dict[str, pa.Table]) -> None:
    for table, columns in FINITE_COLUMNS.items():
        data = tables[table]
        for column in columns:
            if column not in data.column_names or data.num_rows == 0:
                continue
            values = data.column(column).cast(pa.float64())
            bad = pc.invert(pc.is_finite(values))
            if column != "risk_raw":            # risk_raw is null where total is 0; the others never are
                bad = pc.or_kleene(bad, pc.is_null(values))
            bad = pc.fill_null(bad, False)
            if pc.any(bad).as_py():
                row = data.filter(bad).slice(0, 1).to_pylist()[0]
                raise UserError(f"Prior version {version} would hold a non-finite {column} ({row[column]}) in {table} "
                                f"with params {json.dumps(manifest.get('params'), sort_keys=True)}; nothing was published: "
                                "choose a smaller --k.")

    def numbers(value):
        if isinstance(value, dict):
            for v in value.values():
                yield from numbers(v)
        elif isinstance(value, list):
            for v in value:
                yield from numbers(v)
        elif isinstance(value, float):
            yield value

    if not all(math.isfinite(v) for v in numbers(manifest.get("smoothing", {}))):
        raise UserError(f"Prior version {version} would record a non-finite smoothing strength or prior with params "
                        f"{json.dumps(manifest.get('params'), sort_keys=True)}; nothing was published: choose a smaller --k.")


def tidy(priors_dir: str | Path) -> None:
    """Remove what killed publishers left behind (under the publish lock); nothing if there is nothing."""
    priors_dir = Path(priors_dir)
    leftovers = [priors_dir / ".staging"] + [priors_dir / f".retired-{n}" for n in PUBLIC]
    generations = priors_dir / GENERATIONS
    if not any(p.exists() for p in leftovers) and not (
            generations.is_dir() and any(g.name != _live_generation(priors_dir) for g in generations.iterdir())):
        return
    with FileLock(str(priors_dir / ".publish.lock")):
        _tidy(priors_dir)


def _tidy(priors_dir: Path) -> None:
    """Under the lock: drop what killed publishers left (staging, generations that never went live)
    and turn public folders of the old layout (real folders) into links."""
    shutil.rmtree(priors_dir / ".staging", ignore_errors=True)
    live = _live_generation(priors_dir)
    folder = priors_dir / GENERATIONS
    if folder.is_dir():
        for generation in folder.iterdir():
            if generation.name != live:
                shutil.rmtree(generation, ignore_errors=True)
    for name in PUBLIC:
        leftover = priors_dir / f".retired-{name}"
        if leftover.exists():
            shutil.rmtree(leftover, ignore_errors=True)


def _live_generation(priors_dir: Path) -> str | None:
    link = priors_dir / LIVE
    if link.is_symlink():
        return Path(os.readlink(link)).name
    return None


def _swap_generation(priors_dir: Path, staging: Path, version: str) -> None:
    """A new generation = hard links to the current public state (all of it but ``version``) plus
    the staged version; then one rename of ``.live`` publishes it."""
    live = _live_generation(priors_dir)
    number = int(live.split("-")[0][1:]) + 1 if live else 1
    name = f"g{number:06d}-{uuid.uuid4().hex[:6]}"
    generation = priors_dir / GENERATIONS / name
    try:
        _fill_generation(priors_dir, generation, staging, version)
    except BaseException:
        shutil.rmtree(generation, ignore_errors=True)
        raise
    faults.reached("publish:generation")
    tmp = priors_dir / f".live.{os.getpid()}.tmp"
    os.symlink(f"{GENERATIONS}/{name}", tmp)
    if (priors_dir / LIVE).exists() and not (priors_dir / LIVE).is_symlink():
        shutil.rmtree(priors_dir / LIVE)              # a copied store: its .live became a real folder
    os.replace(tmp, priors_dir / LIVE)                # <- the publish
    _fsync_dir(priors_dir)
    for public in PUBLIC:                             # once per store: the public folders become links
        path = priors_dir / public
        if path.is_symlink() and os.readlink(path) == f"{LIVE}/{public}":
            continue
        if path.is_symlink() or path.is_file():
            path.unlink()
        elif path.exists():
            os.rename(path, priors_dir / f".retired-{public}")
        os.symlink(f"{LIVE}/{public}", path)
        shutil.rmtree(priors_dir / f".retired-{public}", ignore_errors=True)
    _fsync_dir(priors_dir)
    # the previous generation stays until the next publish tidies: a reader listing it right now
    # (a folder being removed can list short) still sees every version


def _fill_generation(priors_dir: Path, generation: Path, staging: Path, version: str) -> None:
    """Hard links to every published file but ``version``'s, plus the staged version, fsynced."""
    for public in PUBLIC:
        target = generation / public
        target.mkdir(parents=True)
        current = priors_dir / public
        entries = sorted(current.iterdir()) if current.is_dir() else []
        for entry in entries:
            if public == "manifests":
                if entry.suffix == ".json" and entry.stem != version and not entry.name.startswith("."):
                    _link(entry, target / entry.name)
                continue
            if not entry.name.startswith("version=") or entry.name == f"version={version}":
                continue
            if not manifest_path(priors_dir, entry.name.split("=", 1)[1]).exists():
                continue                  # a folder of the old layout whose publish never finished
            (target / entry.name).mkdir()
            for file in entry.iterdir():
                _link(file, target / entry.name / file.name)
        staged = staging / public
        for entry in staged.iterdir():
            os.rename(entry, target / entry.name)
    _sync_tree(generation)


def _sync_tree(folder: Path) -> None:
    """Make every entry under ``folder`` durable before the swap: one ``syncfs`` of its file system
    (Linux), else an fsync of each folder (one per version: slower on a large store)."""
    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    try:
        try:
            if ctypes.CDLL(None, use_errno=True).syncfs(fd) == 0:
                return
        except (AttributeError, OSError):
            pass
    finally:
        os.close(fd)
    for root, _, _ in os.walk(folder):
        _fsync_dir(Path(root))
    _fsync_dir(folder.parent)


def _link(source: Path, target: Path) -> None:
    try:
        os.link(source, target)
    except OSError:                    # no hard links on this file system: a copy
        shutil.copy2(source, target)


def _set_aside(priors_dir: Path, version: str) -> None:
    """Keep the files of a damaged version under ``.damaged/<V>-<time>/`` before it is republished."""
    aside = priors_dir / ".damaged" / f"{version}-{datetime.now(timezone.utc):%Y%m%dT%H%M%S}-{uuid.uuid4().hex[:4]}"
    for path in [manifest_path(priors_dir, version)] + [priors_dir / t / f"version={version}" / DATA_FILE for t in TABLES]:
        if path.is_file():
            target = aside / path.relative_to(priors_dir)
            target.parent.mkdir(parents=True, exist_ok=True)
            _link(path, target)


def mark_latest(priors_dir: str | Path, version: str) -> None:
    """Record ``version`` as what ``latest`` means: the last version a build gave (published or not)."""
    path = Path(priors_dir) / LATEST
    if path.is_dir() and not path.is_symlink():
        raise UserError(f"{path} is a folder, not the record of the latest prior version; move it aside and run the "
                        f"build again (version {version} is published; 'latest' was not moved).")
    try:
        if json.loads(path.read_text(encoding="utf-8")).get("version") == version:
            return
    except (OSError, ValueError, AttributeError):
        pass
    tmp = path.with_name(f".{LATEST}.{os.getpid()}.{uuid.uuid4().hex[:6]}")
    try:
        tmp.write_text(json.dumps({"version": version, "since": datetime.now(timezone.utc).isoformat(timespec="seconds")
                                   .replace("+00:00", "Z")}) + "\n", encoding="utf-8")
        _fsync_file(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)          # never a temp file of ours left behind
        raise


def _store_vocabulary(priors_dir: Path, sha: str, content: bytes, folder: str = "vocabularies") -> None:
    folder = priors_dir / folder
    folder.mkdir(exist_ok=True)
    target = folder / f"{sha}.csv"
    if target.exists():
        return
    tmp = folder / f".{sha}.{os.getpid()}.tmp"
    try:
        tmp.write_bytes(content)
        _fsync_file(tmp)
        os.replace(tmp, target)
    finally:
        tmp.unlink(missing_ok=True)


class PriorStore(Manifests):
    """Read access to the versions in one priors folder: their manifests (:class:`priors.manifests.Manifests`:
    ``list``, ``latest``, ``resolve``, ``manifest``) and their tables."""

    def vocabulary_path(self, version: str) -> Path:
        """The stored copy of the vocabulary a version was built with."""
        sha = self.manifest(version)["vocabulary"]["sha256"]
        return self.dir / "vocabularies" / f"{sha}.csv"

    def families_path(self, version: str) -> Path | None:
        """The stored copy of a hierarchical version's product family table (None for other versions)."""
        sha = (self.manifest(version).get("families") or {}).get("sha256")
        return self.dir / "families" / f"{sha}.csv" if sha else None

    def load(self, version: str = "latest") -> "PriorVersion":
        """Load one version's tables, checking each file's sha256 against the manifest."""
        version = self.resolve(version)
        manifest = self.manifest(version)
        frames = {}
        for table in TABLES:
            entry = manifest["tables"][table]
            path = self.dir / entry["path"]
            try:
                content = path.read_bytes()
            except FileNotFoundError:
                raise UserError(f"Prior version {version} lacks its file {path}; {REPAIR_HINT}") from None
            if hashlib.sha256(content).hexdigest() != entry["sha256"]:
                raise UserError(f"Prior version {version}: {path} does not match its manifest's sha256; "
                                f"run 'homerisk priors verify {version}'.")
            frames[table] = pq.read_table(io.BytesIO(content)).to_pandas()
        return PriorVersion(version, manifest, frames["object_risk"], frames["pair_risk"])

    def verify(self, version: str) -> dict:
        """Re-hash every file against the manifest and cross-check the manifest against what each
        file's metadata records; ``ok`` and one sentence per problem."""
        version = self.resolve(version)
        problems: list[str] = []
        try:
            manifest = read_manifest(self.dir, version)
        except UserError as err:
            return {"version": version, "ok": False, "problems": [str(err)]}
        for table in TABLES:
            entry = manifest["tables"][table]
            path = self.dir / entry["path"]
            if not path.exists():
                problems.append(f"{entry['path']} is missing")
                continue
            digest = sha256_file(path)
            if digest != entry["sha256"]:
                problems.append(f"{entry['path']} has sha256 {digest}, the manifest says {entry['sha256']}")
                continue
            meta = read_key_metadata(path)
            rows = pq.read_metadata(path).num_rows
            if rows != entry.get("rows"):
                problems.append(f"{entry['path']} has {rows} rows, the manifest says {entry.get('rows')}")
            try:
                expected = {k.decode()[len(METADATA_PREFIX):]: v.decode() for k, v in key_metadata(manifest, table).items()}
            except (KeyError, TypeError) as err:
                problems.append(f"manifests/{version}.json lacks {err} that {entry['path']} records")
                continue
            if "manifest_sha256" not in meta:      # written before the digest existed: the key facts only
                expected.pop("manifest_sha256")
            differ = sorted(k for k, v in expected.items() if meta.get(k) != v)
            if differ:
                problems.append(f"manifests/{version}.json does not match what {entry['path']} records "
                                f"({', '.join(differ)}): the manifest or the file was edited")
            extra = sorted(p.name for p in path.parent.iterdir() if p.name != DATA_FILE)
            if extra:
                problems.append(f"{table}/version={version}/ holds unexpected file(s) {', '.join(extra)}")
        vocab = self.dir / "vocabularies" / f"{manifest['vocabulary']['sha256']}.csv"
        if vocab.exists() and sha256_file(vocab) != manifest["vocabulary"]["sha256"]:
            problems.append(f"vocabularies/{vocab.name} does not match its sha256")
        roles_sha = (manifest.get("roles") or {}).get("sha256")
        roles = self.dir / "roles" / f"{roles_sha}.csv"
        if roles_sha and roles.exists() and sha256_file(roles) != roles_sha:
            problems.append(f"roles/{roles.name} does not match its sha256")
        families_sha = (manifest.get("families") or {}).get("sha256")
        families = self.dir / "families" / f"{families_sha}.csv"
        if families_sha and families.exists() and sha256_file(families) != families_sha:
            problems.append(f"families/{families.name} does not match its sha256")
        return {"version": version, "ok": not problems, "problems": problems}

    def diff(self, a: str, b: str, population: str | None = None) -> dict:
        """What changed from version ``a`` to ``b``: parameter changes and every row whose values differ,
        per population (rows are keyed by ``population`` too; ``population`` names one to compare)."""
        va, vb = self.load(a), self.load(b)
        if population is not None:
            va, vb = va.population(population), vb.population(population)
        params = {key: {"a": va.manifest["params"].get(key), "b": vb.manifest["params"].get(key)}
                  for key in sorted(set(va.manifest["params"]) | set(vb.manifest["params"]))
                  if va.manifest["params"].get(key) != vb.manifest["params"].get(key)}
        changed, added, removed = [], [], []
        for table, keys, values in (("object_risk", ["population", "object", "accident_type"], ["count", "total", "risk", "excluded"]),
                                    ("pair_risk", ["population", "object_a", "object_b", "accident_type"], ["count", "total", "phi"])):
            # nullable dtypes: an outer merge must not turn int64 counts into floats (absent → null)
            left, right = (_nullable(v.rows(table, every_population=population is None)[keys + values]) for v in (va, vb))
            if left.empty and right.empty:      # (pandas cannot merge two empty Arrow-backed string columns)
                continue
            merged = left[keys + values].merge(right[keys + values], on=keys, how="outer", suffixes=("_a", "_b"), indicator=True)
            for row in merged[merged["_merge"] == "left_only"][keys].to_dict("records"):
                removed.append({"table": table, **row})
            for row in merged[merged["_merge"] == "right_only"][keys].to_dict("records"):
                added.append({"table": table, **row})
            both = merged[merged["_merge"] == "both"]
            differs = np.zeros(len(both), dtype=bool)
            for col in values:
                x, y = (both[f"{col}_{side}"].to_numpy(dtype=float, na_value=np.nan) for side in "ab")
                differs |= ~np.isclose(x, y, rtol=0, atol=1e-12)
            for row in both[differs].to_dict("records"):
                changed.append({"table": table, **{k: row[k] for k in keys},
                                "a": {c: _plain(row[f"{c}_a"]) for c in values},
                                "b": {c: _plain(row[f"{c}_b"]) for c in values}})
        return {"a": va.version, "b": vb.version, "params": params, "changed": changed, "added": added, "removed": removed}


def _nullable(frame: pd.DataFrame) -> pd.DataFrame:
    """Integer and boolean columns as pandas' nullable Int64/boolean, so that missing rows stay null."""
    return frame.astype({c: ("Int64" if pd.api.types.is_integer_dtype(t) else "boolean")
                         for c, t in frame.dtypes.items()
                         if pd.api.types.is_integer_dtype(t) or pd.api.types.is_bool_dtype(t)})


def _plain(value):
    if value is pd.NA or (isinstance(value, float) and np.isnan(value)):
        return None
    return value.item() if hasattr(value, "item") else value


def _by_population(frame: pd.DataFrame, names: tuple[str, ...]) -> dict[str, pd.DataFrame]:
    """One frame per population (a table without the column is the ``all`` population's)."""
    if "population" not in frame.columns:
        return {ALL_POPULATION: frame.assign(population=ALL_POPULATION)}
    groups = {name: part.reset_index(drop=True) for name, part in frame.groupby("population", sort=False)}
    return {name: groups.get(name, frame.iloc[0:0].reset_index(drop=True)) for name in names}


class PriorVersion:
    """One loaded version: the tables plus fast, vectorised lookups for the estimator.

    A version may hold several populations (DESIGN §1b); this object is the view of one of them
    (``population_name``, ``all`` unless asked otherwise): ``object_risk``/``pair_risk`` hold that
    population's rows only. :meth:`population` gives the view of another one, from memory.
    """

    def __init__(self, version: str, manifest: dict, object_risk: pd.DataFrame, pair_risk: pd.DataFrame,
                 population: str = ALL_POPULATION, *, _family: dict | None = None):
        self.version = version
        self.manifest = manifest
        if _family is None:
            defs = manifest.get("params", {}).get("populations") or [{"name": ALL_POPULATION, "locations": None,
                                                                      "age_min": None, "age_max": None, "sexes": None}]
            names = tuple(d["name"] for d in defs)
            _family = {"defs": {d["name"]: dict(d) for d in defs}, "names": names,
                       "object_risk": _by_population(object_risk, names), "pair_risk": _by_population(pair_risk, names),
                       "views": {}}
        self._family = _family
        if population not in _family["names"]:
            raise UserError(f"Prior version {version} has no population '{population}'; "
                            f"it holds: {', '.join(_family['names'])}.")
        _family["views"].setdefault(population, self)
        self.population_name = population
        object_risk = _family["object_risk"][population]
        pair_risk = _family["pair_risk"][population]
        self.object_risk = object_risk
        self.pair_risk = pair_risk
        self.types: tuple[str, ...] = tuple(manifest["params"]["types"])
        self._type_index = {t: i for i, t in enumerate(self.types)}
        objects = sorted(object_risk["object"].unique()) if len(object_risk) else []
        self._object_index = {o: i for i, o in enumerate(objects)}
        self.surfaces: frozenset[str] = manifest_surfaces(manifest)   # scene classes with role "surface"
        n, t = len(objects), len(self.types)
        oi = object_risk["object"].map(self._object_index).to_numpy(dtype=np.int64)
        ti = object_risk["accident_type"].map(self._type_index).to_numpy(dtype=np.int64)
        self._risk = np.full((n, t), np.nan)
        self._risk[oi, ti] = object_risk["risk"].to_numpy(dtype=np.float64)
        self._excluded = np.zeros(n, dtype=bool)
        self._reason: list[str | None] = [None] * n
        excl = object_risk[object_risk["excluded"]]
        for obj, reason in zip(excl["object"], excl["exclusion_reason"]):
            i = self._object_index[obj]
            self._excluded[i] = True
            self._reason[i] = reason
        smoothing = ((manifest.get("populations") or {}).get(population) or {}).get("smoothing") \
            or manifest.get("smoothing", {})
        self._missing = np.array([float(smoothing.get("missing_phi", {}).get(ty, 1.0 / t)) for ty in self.types])
        pairs = smoothing.get("pairs", {})
        self._shrunk = pairs.get("mode") in ("shrunk", "hierarchical")
        # hierarchical pairs combine the two single risks as priors.hierarchy.combine (mix, space) does
        self._combine = (pairs.get("combine", "probability") if pairs.get("mode") == "hierarchical" else None)
        self._mix, self._shift = (np.array([float((pairs.get("types", {}).get(ty) or {}).get(key, 0.0)) for ty in self.types])
                                  for key in ("mix", "shift"))
        # pairs: key = index(a) * n + index(b), sorted, with a T-wide row of phi
        if len(pair_risk):
            ka = pair_risk["object_a"].map(self._object_index).to_numpy(dtype=np.int64)
            kb = pair_risk["object_b"].map(self._object_index).to_numpy(dtype=np.int64)
            keys = ka * max(n, 1) + kb
            uniq, inverse = np.unique(keys, return_inverse=True)
            self._pair_keys = uniq
            self._pair_phi = np.full((len(uniq), t), np.nan)
            self._pair_phi[inverse, pair_risk["accident_type"].map(self._type_index).to_numpy(dtype=np.int64)] = \
                pair_risk["phi"].to_numpy(dtype=np.float64)
        else:
            self._pair_keys = np.empty(0, dtype=np.int64)
            self._pair_phi = np.empty((0, t))

    def rows(self, table: str, every_population: bool = False) -> pd.DataFrame:
        """``object_risk`` or ``pair_risk`` of this view, or of every population of the version."""
        if not every_population:
            return getattr(self, table)
        return pd.concat([self._family[table][name] for name in self.populations], ignore_index=True)

    @property
    def populations(self) -> tuple[str, ...]:
        """The populations this version holds, ``all`` first."""
        return self._family["names"]

    @property
    def population_defs(self) -> dict[str, dict]:
        """``{name: {"name", "locations", "age_min", "age_max", "sexes"}}`` as the manifest records them."""
        return {name: dict(d) for name, d in self._family["defs"].items()}

    def population(self, name: str) -> "PriorVersion":
        """The view of population ``name`` (cached; no disk I/O). An absent name is a UserError."""
        view = self._family["views"].get(name)
        if view is None:
            view = PriorVersion(self.version, self.manifest, None, None, name, _family=self._family)
        return view

    def _t(self, accident_type: str) -> int:
        try:
            return self._type_index[accident_type]
        except KeyError:
            raise UserError(f"Accident type '{accident_type}' is not in prior version {self.version} "
                            f"(its types: {', '.join(self.types)}).") from None

    def risk(self, label: str, accident_type: str) -> float | None:
        """The smoothed risk R(label, type); None for a label outside the vocabulary."""
        i = self._object_index.get(label)
        return None if i is None else float(self._risk[i, self._t(accident_type)])

    def is_excluded(self, label: str) -> tuple[bool, str | None]:
        """Whether the share filter excludes the label, and why (unknown labels are excluded)."""
        i = self._object_index.get(label)
        if i is None:
            return True, UNKNOWN_REASON
        return bool(self._excluded[i]), self._reason[i]

    def role(self, label: str) -> str:
        """``"surface"`` or ``"object"`` (priors.roles; unlisted classes are objects)."""
        return "surface" if label in self.surfaces else "object"

    def missing_phi(self, accident_type: str) -> float:
        """φ for a pair the table lacks: k/(k·N) for laplace, the type's prior mean otherwise."""
        return float(self._missing[self._t(accident_type)])

    def phi(self, a: str, b: str, accident_type: str) -> float:
        """φ_accrel(a, b, type), order-insensitive; a pair the table lacks gets the fallback."""
        return float(self.phi_tensor([a, b])[self._t(accident_type), 0, 1])

    def risk_matrix(self, labels) -> np.ndarray:
        """``[n, T]`` smoothed risks; NaN rows for labels outside the vocabulary."""
        idx = self._indices(labels)
        out = np.full((len(idx), len(self.types)), np.nan)
        known = idx >= 0
        out[known] = self._risk[idx[known]]
        return out

    def phi_tensor(self, labels) -> np.ndarray:
        """``[T, n, n]`` φ for every ordered pair of the labels (symmetric; the diagonal and same-label
        pairs get the fallback, as do unknown labels)."""
        idx = self._indices(labels)
        n_obj, n, t = max(len(self._object_index), 1), len(idx), len(self.types)
        lo = np.minimum(idx[:, None], idx[None, :])
        hi = np.maximum(idx[:, None], idx[None, :])
        valid = (lo >= 0) & (lo != hi)
        keys = lo * n_obj + hi
        out = np.empty((n, n, t))
        if self._shrunk:   # unseen pair: the mean of the two single risks (the shrunk prior itself)
            r = self.risk_matrix(labels)
            fallback = (r[:, None, :] + r[None, :, :]) / 2
            if self._combine is not None:      # hierarchical: the pair prior without its family-pair level
                fallback = hierarchy.combine(r[:, None, :], r[None, :, :], self._mix, self._combine, self._shift)
            fallback = np.where(np.isnan(fallback), self._missing, fallback)
            out[:] = fallback
        else:
            out[:] = self._missing
        if len(self._pair_keys) and valid.any():
            pos = np.searchsorted(self._pair_keys, keys[valid])
            pos = np.minimum(pos, len(self._pair_keys) - 1)
            found = self._pair_keys[pos] == keys[valid]
            rows = np.nonzero(valid)
            out[rows[0][found], rows[1][found]] = self._pair_phi[pos[found]]
        return np.moveaxis(out, 2, 0).copy()

    def _indices(self, labels) -> np.ndarray:
        get = self._object_index.get
        return np.fromiter((get(label, -1) for label in labels), dtype=np.int64, count=len(labels))
