"""Build one prior version from the warehouse: counts (SQL) → share filter → smoothing → store."""
from __future__ import annotations

import hashlib
import json
import subprocess
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Sequence

import duckdb
import numpy as np
import pyarrow as pa

from priors import smoothing
from priors.inputs import connect_warehouse, register_table, select_inputs
from priors.queries import sql
from priors.store import manifest_path, publish
from priors.vocabulary import Vocabulary, load_vocabulary
from warehouse.errors import UserError

ALGORITHM = "homerisk-priors/2"   # bump when the counting or smoothing changes meaning
DEFAULT_TYPES = ("cut", "fire", "fall")
DEFAULT_MIN_SHARE = 0.0005  # 5 reports in 10,000: from there held-out priors beat the base rate (docs/priors.md)
LOW_COVERAGE = 0.5   # below this share of mapped reports a build warns (the vocabulary probably misses the source)


def parse_types(types: str | Sequence[str]) -> tuple[str, ...]:
    """Accident type names from ``"cut,fire,fall"`` or a sequence: stripped; an empty name or a
    repeated one is a UserError (``cut,,fire`` is a typo, not two types)."""
    names = types.split(",") if isinstance(types, str) else list(types)
    shown = types if isinstance(types, str) else ",".join(map(str, names))
    stripped = tuple(str(t).strip() for t in names)
    if not stripped or stripped == ("",):
        raise UserError("--types must name at least one accident type.")
    if "" in stripped:
        raise UserError(f"--types '{shown}' has an empty type name; separate the types with single commas.")
    repeated = sorted({t for t in stripped if stripped.count(t) > 1})
    if repeated:
        raise UserError(f"--types '{shown}' repeats {', '.join(repeated)}; name each accident type once.")
    return stripped


def normalise_params(k: float, min_share: float, types: str | Sequence[str], smoothing_mode: str, pair_mode: str) -> dict:
    """Checked, canonical build parameters (what the version id and manifest record)."""
    types = parse_types(types)
    if not (k > 0 and np.isfinite(k)):
        raise UserError(f"--k must be a positive number, not {k}.")
    if not (0 <= min_share < 1):
        raise UserError(f"--min-share must be in [0, 1), not {min_share}.")
    if smoothing_mode not in smoothing.OBJECT_MODES:
        raise UserError(f"--smoothing must be one of {', '.join(smoothing.OBJECT_MODES)}, not '{smoothing_mode}'.")
    if pair_mode not in smoothing.PAIR_MODES:
        raise UserError(f"--pair-smoothing must be one of {', '.join(smoothing.PAIR_MODES)}, not '{pair_mode}'.")
    return {"k": float(k), "min_share": float(min_share), "types": list(types),
            "smoothing": smoothing_mode, "pair_smoothing": pair_mode}


def version_id(inputs: list[dict], vocabulary_sha: str, params: dict) -> str:
    """Derived from the inputs' sha256s, the vocabulary's sha256 and the parameters only."""
    key = json.dumps({"algorithm": ALGORITHM, "inputs": sorted(i["sha256"] for i in inputs),
                      "vocabulary": vocabulary_sha, "params": params}, sort_keys=True)
    return "v" + hashlib.sha256(key.encode()).hexdigest()[:16]


@lru_cache(maxsize=1)
def code_version() -> str:
    """The package version, plus the git commit when run from a checkout (asked once per process:
    the code a process runs is the code it imported, and ``git`` costs a fork per build)."""
    try:
        version = metadata.version("homerisk")
    except metadata.PackageNotFoundError:
        version = "0+unknown"
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=Path(__file__).parent,
                             capture_output=True, text=True, timeout=5)
        if out.returncode == 0 and out.stdout.strip():
            version += "+g" + out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        pass
    return version


def compute_tables(con: duckdb.DuckDBPyConnection, params: dict) -> tuple[pa.Table, pa.Table, dict]:
    """Object and pair tables from the temp tables of :func:`priors.inputs.select_inputs`,
    plus the ``smoothing`` record (mode, per-type prior and strength, missing_phi)."""
    types = tuple(params["types"])
    k = params["k"]
    register_table(con, "type_priors", pa.table({"accident_type": list(types), "position": list(range(len(types))),
                                                 "prior_mean": [1.0 / len(types)] * len(types),
                                                 "strength": [k * len(types)] * len(types)}))
    con.execute("create or replace temp table object_counts as " + sql("object_counts"))
    counts = con.sql("select accident_type, count, total from object_counts").to_arrow_table()
    obj = smoothing.object_priors(types, k, params["smoothing"], counts)
    register_table(con, "type_priors", pa.table({
        "accident_type": list(types), "position": list(range(len(types))),
        "prior_mean": [obj[t]["prior_mean"] for t in types], "strength": [obj[t]["strength"] for t in types]}))
    con.execute("create or replace temp table object_risk as " + sql("object_risk"), [params["min_share"]])
    object_risk = con.sql("select * from object_risk").to_arrow_table()

    con.execute("create or replace temp table pair_counts as " + sql("pair_counts"))
    pair_rows = con.sql("""
        select c.accident_type, c.count, c.total, (ra.risk + rb.risk) / 2 as prior
        from pair_counts c
        join object_risk ra on ra.object = c.object_a and ra.accident_type = c.accident_type
        join object_risk rb on rb.object = c.object_b and rb.accident_type = c.accident_type
    """).to_arrow_table()
    pair = smoothing.pair_priors(types, k, params["pair_smoothing"], pair_rows,
                                 pair_rows.column("prior").to_numpy(zero_copy_only=False))
    register_table(con, "pair_priors", pa.table({
        "accident_type": list(types),
        "prior_mean": pa.array([pair[t]["prior_mean"] for t in types], pa.float64()),
        "strength": [pair[t]["strength"] for t in types],
        "shrink_to_objects": [pair[t]["shrink_to_objects"] for t in types]}))
    pair_risk = con.sql(sql("pair_risk")).to_arrow_table()
    record = {
        "mode": params["smoothing"],
        "types": obj,
        "pairs": {"mode": params["pair_smoothing"], "types": pair},
        # φ for a pair the table lacks (shrunk: this is for unknown labels; known ones use their mean risk)
        "missing_phi": {t: (k / (k * len(types)) if params["pair_smoothing"] == "laplace" else obj[t]["prior_mean"])
                        for t in types},
    }
    return object_risk, pair_risk, record


def build_priors(db_path: str | Path, priors_dir: str | Path, *, k: float = 1.0, min_share: float = DEFAULT_MIN_SHARE,
                 types: str | Sequence[str] = DEFAULT_TYPES, vocabulary: str | Path | Vocabulary | None = None,
                 smoothing: str = "laplace", pair_smoothing: str = "laplace",
                 batches: Sequence[int] | None = None, sources: Sequence[str] | None = None) -> dict:
    """Compute and publish one version: ``{version, published, objects, pairs, reports, mapped_reports,
    created_at, warnings}``. ``types`` is a sequence or a comma-separated string (:func:`parse_types`);
    ``warnings`` lists low coverage and requested types that no input report carries.

    The same inputs, vocabulary and parameters give the same version id; when that version is
    already published nothing is written and ``published`` is False.
    """
    params = normalise_params(k, min_share, types, smoothing, pair_smoothing)
    vocab = vocabulary if isinstance(vocabulary, Vocabulary) else load_vocabulary(vocabulary)
    con = connect_warehouse(db_path)
    try:
        inputs = select_inputs(con, vocab, batches=batches, sources=sources)
        version = version_id(inputs, vocab.sha256, params)
        reports = con.execute("select count(*) from selected_reports").fetchall()[0][0]
        if reports == 0:
            raise UserError(f"The selected batches of {db_path} hold no loaded report.")
        mapped = con.execute("select count(*) from (select distinct source, report_id from report_objects)").fetchall()[0][0]
        carried = dict(con.sql(sql("input_types")).fetchall())
        warnings = coverage_warnings(int(reports), int(mapped)) + type_warnings(params["types"], carried)
        n_objects = len(vocab.objects)
        if manifest_path(Path(priors_dir), version).exists():
            return _result(priors_dir, version, False, mapped, warnings)
        object_risk, pair_risk, record = compute_tables(con, params)
    finally:
        con.close()
    manifest = {
        "version": version,
        "params": params,
        "smoothing": record,
        "inputs": [{"batch_id": b["batch_id"], "file": b["file"], "sha256": b["sha256"], "source": b["source"],
                    "profile": b["profile"], "rows_loaded": b["rows_loaded"]} for b in inputs],
        "reports": int(reports),
        "vocabulary": {"sha256": vocab.sha256, "path": str(vocab.path), "rows": len(vocab.rows), "objects": n_objects},
        "code_version": code_version(),
        "algorithm": ALGORITHM,
    }
    published = publish(priors_dir, manifest, {"object_risk": object_risk, "pair_risk": pair_risk}, vocab.content)
    return _result(priors_dir, version, published, mapped, warnings)


def coverage_warnings(reports: int, mapped: int) -> list[str]:
    """One sentence when fewer than ``LOW_COVERAGE`` of the input reports map to any object."""
    if reports and mapped / reports >= LOW_COVERAGE:
        return []
    return [f"Only {mapped} of {reports} reports ({mapped / reports:.1%}) map to a scene object, so most "
            "objects have no or few reports; the likely cause is a vocabulary that does not match the "
            "source's products (e.g. a decoded NEISS export ingested without --codes and a vocabulary "
            "without product labels): see 'homerisk priors vocabulary'."]


def type_warnings(types: Sequence[str], carried: dict[str, int]) -> list[str]:
    """One sentence per requested type that no input report carries (its counts are all 0 and its
    risks only the prior). A warning, not an error: a build may keep one type set across sources
    that lack some types, so that their tables line up."""
    available = ", ".join(f"{t} ({n})" for t, n in sorted(carried.items())) or "none"
    return [f"Accident type '{t}' is in no input report, so every count of it is 0 and its risk is the prior "
            f"alone; the inputs carry: {available}." for t in types if t not in carried]


def _result(priors_dir, version: str, published: bool, mapped: int, warnings: list[str]) -> dict:
    m = json.loads(manifest_path(Path(priors_dir), version).read_text(encoding="utf-8"))
    t = len(m["params"]["types"])
    return {"version": version, "published": published, "objects": m["tables"]["object_risk"]["rows"] // t,
            "pairs": m["tables"]["pair_risk"]["rows"] // t, "reports": m["reports"], "mapped_reports": mapped,
            "created_at": m["created_at"], "warnings": warnings}
