"""Build one prior version from the warehouse: counts (SQL) → share filter → smoothing → store."""
from __future__ import annotations

import hashlib
import json
import re
import subprocess
from functools import lru_cache
from importlib import metadata
from pathlib import Path
from typing import Sequence

import duckdb
import numpy as np
import pyarrow as pa

from priors import hierarchy, smoothing
from priors.families import Families, load_families
from priors.hierarchical_build import HierarchicalBuild, empty_pair_rows
from priors.inputs import connect_warehouse, refuse_synthetic_mix, register_table, select_inputs
from priors.populations import ALL, Population, from_manifest, load_populations, names_of
from priors.queries import sql
from priors.roles import Roles, load_roles
from priors.store import PriorStore, manifest_path, mark_latest, publish, read_manifest, tidy
from priors.vocabulary import Vocabulary, load_vocabulary
from warehouse.errors import UserError

ALGORITHM = "homerisk-priors/3"   # bump when the counting or smoothing changes meaning
DEFAULT_TYPES = ("cut", "fire", "fall")
DEFAULT_MIN_SHARE = 0.0005  # 5 reports in 10,000: from there held-out priors beat the base rate (docs/priors.md)
LOW_COVERAGE = 0.5   # below this share of mapped reports a build warns (the vocabulary probably misses the source)


TYPE_NAME = re.compile(r"[a-z][a-z0-9_-]{0,31}")


def parse_types(types: str | Sequence[str]) -> tuple[str, ...]:
    """Accident type names from ``"cut,fire,fall"`` or a sequence: stripped; an empty name, one that
    is not a short identifier (``TYPE_NAME``) or a repeated one is a UserError (``cut,,fire`` is a typo, not two types)."""
    names = types.split(",") if isinstance(types, str) else list(types)
    shown = types if isinstance(types, str) else ",".join(map(str, names))
    stripped = tuple(str(t).strip() for t in names)
    if not stripped or stripped == ("",):
        raise UserError("--types must name at least one accident type.")
    if "" in stripped:
        raise UserError(f"--types '{shown}' has an empty type name; separate the types with single commas.")
    odd = [t for t in stripped if not TYPE_NAME.fullmatch(t)]
    if odd:
        raise UserError(f"Accident type {odd[0][:40]!r} is not a type name: use 1–32 lowercase letters, digits, '_' or '-', "
                        "starting with a letter (names reach web pages and file names).")
    repeated = sorted({t for t in stripped if stripped.count(t) > 1})
    if repeated:
        raise UserError(f"--types '{shown}' repeats {', '.join(repeated)}; name each accident type once.")
    return stripped


def normalise_params(k: float, min_share: float, types: str | Sequence[str], smoothing_mode: str, pair_mode: str,
                     populations: Sequence[Population] | None = None, families_sha: str | None = None) -> dict:
    """Checked, canonical build parameters (what the version id and manifest record); ``populations``
    (default ``[all]``) is recorded as the list of their definitions; a hierarchical build records
    the sha256 of its family table (``families``), so that the table is in the version id."""
    types = parse_types(types)
    if not (k > 0 and np.isfinite(k)):
        raise UserError(f"--k must be a positive number, not {k}.")
    if not np.isfinite(k * len(types) * 1e6):
        raise UserError(f"--k {k} is too large: the smoothed risks would not be finite numbers.")
    if not (0 <= min_share < 1):
        raise UserError(f"--min-share must be in [0, 1), not {min_share}.")
    if smoothing_mode not in smoothing.OBJECT_MODES:
        raise UserError(f"--smoothing must be one of {', '.join(smoothing.OBJECT_MODES)}, not '{smoothing_mode}'.")
    if pair_mode not in smoothing.PAIR_MODES:
        raise UserError(f"--pair-smoothing must be one of {', '.join(smoothing.PAIR_MODES)}, not '{pair_mode}'.")
    if pair_mode == "hierarchical" and smoothing_mode != "hierarchical":
        raise UserError("--pair-smoothing hierarchical needs --smoothing hierarchical (its pairs start from "
                        "the hierarchy's single risks).")
    params = {"k": float(k), "min_share": float(min_share), "types": list(types),
              "smoothing": smoothing_mode, "pair_smoothing": pair_mode,
              "populations": [p.to_dict() for p in (populations or load_populations())]}
    if smoothing_mode == "hierarchical":
        params["families"] = families_sha or load_families().sha256
        params["hierarchy"] = hierarchy.MODEL
    return params


def version_id(inputs: list[dict], vocabulary_sha: str, params: dict, roles_sha: str | None = None) -> str:
    """Derived from the inputs' sha256s with the sha256 of the profile each was loaded with (a rule
    change on the same file is a new version), the vocabulary's (and roles') sha256 and the
    parameters (the population definitions included) only."""
    key = json.dumps({"algorithm": ALGORITHM,
                      "inputs": sorted(f"{i['sha256']}:{i.get('profile_sha256') or ''}" for i in inputs),
                      "vocabulary": vocabulary_sha, "params": params, "roles": roles_sha}, sort_keys=True)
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


UNSTABLE_MIN_REPORTS = 20       # CPSC: an estimate resting on fewer reports is unstable (DESIGN §1b)
UNSTABLE_MIN_ESTIMATE = 1200.0  # ... or one below 1,200
UNSTABLE_MAX_CV = 0.33          # ... or one with a coefficient of variation above 33 %


def _register_populations(con: duckdb.DuckDBPyConnection, populations: Sequence[Population]) -> None:
    strings = pa.list_(pa.string())
    register_table(con, "populations", pa.table({
        "population": pa.array([p.name for p in populations], pa.string()),
        "position": pa.array(range(len(populations)), pa.int64()),
        "locations": pa.array([list(p.locations) if p.locations is not None else None for p in populations], strings),
        "age_min": pa.array([p.age_min for p in populations], pa.float64()),
        "age_max": pa.array([p.age_max for p in populations], pa.float64()),
        "sexes": pa.array([list(p.sexes) if p.sexes is not None else None for p in populations], strings),
    }))


def population_bits(populations: Sequence[Population]) -> tuple[str, dict]:
    """report_facts.sql's ``population_bits`` and its parameters: per population at position p, a
    CASE over the conditions it sets (the SQL structure), with every value bound."""
    terms, params = [], {}
    for p, pop in enumerate(populations):
        conditions = []
        if pop.locations is not None:
            params[f"locations_{p}"] = list(pop.locations)
            conditions.append(f"list_contains($locations_{p}::varchar[], s.location)")
        if pop.sexes is not None:
            params[f"sexes_{p}"] = list(pop.sexes)
            conditions.append(f"list_contains($sexes_{p}::varchar[], s.sex)")
        if pop.age_min is not None:
            params[f"age_min_{p}"] = float(pop.age_min)
            conditions.append(f"s.age_years >= $age_min_{p}::double")
        if pop.age_max is not None:
            params[f"age_max_{p}"] = float(pop.age_max)
            conditions.append(f"s.age_years < $age_max_{p}::double")
        params[f"position_{p}"] = p
        terms.append(f"case when {' and '.join(conditions) or 'true'} then 1::bigint << $position_{p}::bigint "
                     "else 0::bigint end")
    return " + ".join(terms) or "0::bigint", params


def prepare_facts(con: duckdb.DuckDBPyConnection, types: Sequence[str], populations: Sequence[Population]) -> None:
    """Temp tables ``populations``, ``type_priors`` (accident_type, position), ``report_facts``,
    ``design_strata`` and ``population_sizes`` over the temp tables of :func:`select_inputs`."""
    _register_populations(con, populations)
    register_table(con, "type_priors", pa.table({"accident_type": list(types), "position": list(range(len(types)))}))
    bits, params = population_bits(populations)
    con.execute("create or replace temp table report_facts as "
                + sql("report_facts").format(population_bits=bits), params)
    for name in ("design_strata", "population_sizes"):
        con.execute(f"create or replace temp table {name} as " + sql(name))   # name: a fixed identifier


def _national(con: duckdb.DuckDBPyConnection, cells: str, target: str) -> None:
    """``target`` = national.sql over the temp table ``cells`` (object_cells or pair_cells)."""
    con.execute(f"create or replace temp view cells as select * from {cells}")   # fixed identifiers
    con.execute(f"create or replace temp table {target} as " + sql("national"))


def _object_priors(counts: pa.Table, types: tuple[str, ...], k: float, mode: str,
                   names: tuple[str, ...]) -> tuple[pa.Table, dict[str, dict]]:
    """Per row of ``object_counts`` (population, object, accident_type, count, total; every population
    has every object × type in the same order) its ``prior_mean`` and ``strength``, and per population
    the smoothing record. ``all`` is smoothed on its own; in empirical-bayes mode every other
    population shrinks towards the ``all`` population's smoothed risk of the same object (a
    hierarchy), with a strength fitted per type by marginal likelihood; laplace stays the paper's
    formula within the population."""
    cols = counts.to_pydict()
    pop = np.asarray(cols["population"], dtype=object)
    kind = np.asarray(cols["accident_type"], dtype=object)
    c = np.asarray(cols["count"], dtype=np.float64)
    n = np.asarray(cols["total"], dtype=np.float64)
    prior = np.empty(len(c))
    strength = np.empty(len(c))
    records: dict[str, dict] = {}
    base = pop == ALL
    parent_risk = None
    for name in names:
        sel = pop == name
        rows = counts.filter(pa.array(sel))
        if name == ALL or mode == "laplace":
            fitted = smoothing.object_priors(types, k, mode, rows)
            for t in types:
                m = sel & (kind == t)
                prior[m], strength[m] = fitted[t]["prior_mean"], fitted[t]["strength"]
            records[name] = {"types": fitted}
            if name == ALL:
                parent_risk = smoothing.smooth(c[base], n[base], prior[base], strength[base])
            continue
        fitted = {}
        for t in types:
            m = sel & (kind == t)
            parent = parent_risk[(kind[base] == t)]
            fitted[t] = {"prior": "population all", "prior_mean": smoothing.pooled_rate(c[m], n[m]),
                         "strength": smoothing.fit_strength(c[m], n[m], parent)}
            prior[m], strength[m] = parent, fitted[t]["strength"]
        records[name] = {"types": fitted}
    table = pa.table({"population": cols["population"], "object": cols["object"], "accident_type": cols["accident_type"],
                      "prior_mean": prior, "strength": strength})
    return table, records


def compute_tables(con: duckdb.DuckDBPyConnection, params: dict,
                   populations: Sequence[Population] | None = None, vocabulary: Vocabulary | None = None,
                   families: Families | None = None) -> tuple[pa.Table, pa.Table, dict]:
    """Object and pair tables (every population, ``all`` first) from the temp tables of
    :func:`priors.inputs.select_inputs`, plus the smoothing record: ``{mode, types, pairs,
    missing_phi}`` of ``all`` with ``populations: {name: the same keys}`` (hierarchical: also
    ``families``). ``vocabulary`` and ``families`` (default the shipped table) are what a
    hierarchical build assigns objects to families with."""
    types = tuple(params["types"])
    k = params["k"]
    populations = list(populations or from_manifest(params))
    names = names_of(populations)
    prepare_facts(con, types, populations)
    has_design = bool(con.execute("select count(*) > 0 from design_strata").fetchall()[0][0])
    rules = [UNSTABLE_MIN_REPORTS, UNSTABLE_MIN_ESTIMATE, UNSTABLE_MAX_CV]

    con.execute("create or replace temp table report_object_facts as " + sql("report_object_facts"))
    con.execute("create or replace temp table object_cells as " + sql("object_cells"))
    con.execute("create or replace temp table object_counts as " + sql("object_counts"))
    counts = con.sql("select population, object, accident_type, count, total from object_counts "
                     "order by population_position, object, position").to_arrow_table()
    tree = (HierarchicalBuild(families or load_families(), vocabulary, types)
            if params["smoothing"] == "hierarchical" else None)
    if tree is not None:
        priors_table, obj_records = tree.object_priors(counts, names)
    else:
        priors_table, obj_records = _object_priors(counts, types, k, params["smoothing"], names)
    register_table(con, "object_priors", priors_table)
    _national(con, "object_cells", "national_objects")
    con.execute(sql("unstable"))                        # the macros both tables flag with
    con.execute("create or replace temp table object_risk as " + sql("object_risk"), [params["min_share"], has_design, *rules])
    object_risk = con.sql("select * from object_risk").to_arrow_table()

    con.execute("create or replace temp table pair_cells as " + sql("pair_cells"))
    con.execute("drop table report_object_facts")
    con.execute("drop table report_facts")             # every later figure reads the cells (memory)
    con.execute("create or replace temp table pair_counts as " + sql("pair_counts"))
    pair_rows = con.sql("""
        select c.population, c.accident_type, c.count, c.total, (ra.risk + rb.risk) / 2 as prior
        from pair_counts c
        join object_risk ra on ra.population = c.population and ra.object = c.object_a and ra.accident_type = c.accident_type
        join object_risk rb on rb.population = c.population and rb.object = c.object_b and rb.accident_type = c.accident_type
    """).to_arrow_table()
    pair_pop = np.asarray(pair_rows.column("population").to_pylist(), dtype=object)
    pair_prior = pair_rows.column("prior").to_numpy(zero_copy_only=False)
    pair_records, prior_rows = {}, []
    row_priors = empty_pair_rows()
    if params["pair_smoothing"] == "hierarchical":
        row_priors, hierarchical_pairs = tree.pair_priors(con.sql(
            "select population, object_a, object_b, accident_type, count, total from pair_counts "
            "order by population_position, object_a, object_b, position").to_arrow_table(), names)
    register_table(con, "pair_row_priors", row_priors)
    for name in names:
        sel = pair_pop == name
        fitted = (hierarchical_pairs[name] if params["pair_smoothing"] == "hierarchical" else
                  smoothing.pair_priors(types, k, params["pair_smoothing"], pair_rows.filter(pa.array(sel)), pair_prior[sel]))
        pair_records[name] = fitted
        prior_rows += [{"population": name, "accident_type": t, "prior_mean": fitted[t]["prior_mean"],
                        "strength": fitted[t]["strength"], "shrink_to_objects": fitted[t]["shrink_to_objects"]} for t in types]
    register_table(con, "pair_priors", pa.Table.from_pylist(prior_rows, schema=pa.schema([
        ("population", pa.string()), ("accident_type", pa.string()), ("prior_mean", pa.float64()),
        ("strength", pa.float64()), ("shrink_to_objects", pa.bool_())])))
    _national(con, "pair_cells", "national_pairs")
    con.execute("drop view cells")
    for name in ("object_cells", "pair_cells"):
        con.execute(f"drop table {name}")               # fixed identifiers
    pair_risk = con.sql(sql("pair_risk"), params=[has_design, *rules]).to_arrow_table()

    def record(name: str) -> dict:
        obj = obj_records[name]["types"]
        out = {
            "mode": params["smoothing"],
            "types": obj,
            "pairs": {"mode": params["pair_smoothing"], "types": pair_records[name],
                      **({"combine": hierarchy.COMBINE_SPACE} if params["pair_smoothing"] == "hierarchical" else {})},
            # φ for a pair the table lacks (shrunk: this is for unknown labels; known ones use their mean risk)
            "missing_phi": {t: (k / (k * len(types)) if params["pair_smoothing"] == "laplace" else obj[t]["prior_mean"])
                            for t in types},
        }
        if "families" in obj_records[name]:           # hierarchical: each family's smoothed rate per type
            out["families"] = obj_records[name]["families"]
        return out

    out = record(ALL)
    out["populations"] = {name: record(name) for name in names if name != ALL}
    return object_risk, pair_risk, out


def national_summary(con: duckdb.DuckDBPyConnection) -> dict:
    """Per population its reports, mapped reports and those left out of the national figures, and the
    design (strata, PSUs), from the temp tables of :func:`prepare_facts`."""
    sizes = con.sql("select population, reports, mapped_reports, without_design, mapped_without_design "
                    "from population_sizes order by position").to_arrow_table().to_pylist()
    objects = dict(con.sql("select population, count(distinct object) from object_counts group by all").fetchall())
    pairs = dict(con.sql("select population, count(distinct (object_a, object_b)) from pair_counts group by all").fetchall())
    for r in sizes:
        r["objects"], r["pairs"] = objects.get(r["population"], 0), pairs.get(r["population"], 0)
    strata, psus = con.execute("select count(*), coalesce(sum(n_h), 0) from design_strata").fetchall()[0]
    return {"design": {"strata": int(strata), "psus": int(psus),
                       "variance": "with-replacement Taylor linearisation, PSUs nested in strata",
                       "unstable": {"min_reports": UNSTABLE_MIN_REPORTS, "min_estimate": UNSTABLE_MIN_ESTIMATE,
                                    "max_cv": UNSTABLE_MAX_CV}},
            "populations": {r.pop("population"): {k: int(v) for k, v in r.items()} for r in sizes}}


def build_priors(db_path: str | Path, priors_dir: str | Path, *, k: float = 1.0, min_share: float = DEFAULT_MIN_SHARE,
                 types: str | Sequence[str] = DEFAULT_TYPES, vocabulary: str | Path | Vocabulary | None = None,
                 smoothing: str = "laplace", pair_smoothing: str = "laplace",
                 batches: Sequence[int] | None = None, sources: Sequence[str] | None = None,
                 roles: str | Path | Roles | None = None,
                 populations: str | Sequence[str] | None = None, populations_file: str | Path | None = None,
                 wait: float | None = None, allow_synthetic_mix: bool = False,
                 families: str | Path | Families | None = None) -> dict:
    """Compute and publish one version (``wait``: seconds to wait for an ingest that holds the warehouse,
    default ``HOMERISK_LOCK_TIMEOUT``): ``{version, published, objects, pairs, reports, mapped_reports,
    created_at, warnings, populations}``. ``types`` is a sequence or a comma-separated string (:func:`parse_types`);
    ``warnings`` lists low coverage and requested types that no input report carries. ``roles``:
    the scene classes' roles (``priors.roles``; default the shipped ``priors/data/roles.csv``).
    ``populations`` (names, or ``"all,home"``) and ``populations_file`` (TOML) choose the populations
    (:func:`priors.populations.load_populations`; default ``all`` only); ``populations`` in the result
    lists, per population, ``name, reports, mapped_reports, without_design``. Selected batches that mix
    generated (synthetic) and real data are refused unless ``allow_synthetic_mix``
    (:func:`priors.inputs.refuse_synthetic_mix`); each input records ``synthetic`` in the manifest.

    The same inputs, vocabulary and parameters give the same version id; when that version is
    already published nothing is written and ``published`` is False.
    """
    chosen = load_populations(populations, populations_file)
    family_table = (families if isinstance(families, Families) else load_families(families)) \
        if smoothing == "hierarchical" else None
    params = normalise_params(k, min_share, types, smoothing, pair_smoothing, chosen,
                              family_table.sha256 if family_table else None)
    vocab = vocabulary if isinstance(vocabulary, Vocabulary) else load_vocabulary(vocabulary, params["types"])
    role_table = roles if isinstance(roles, Roles) else load_roles(roles)
    con = connect_warehouse(db_path, wait=wait)
    try:
        inputs = select_inputs(con, vocab, batches=batches, sources=sources)
        if not allow_synthetic_mix:
            refuse_synthetic_mix(inputs)
        version = version_id(inputs, vocab.sha256, params, role_table.sha256)
        reports = con.execute("select count(*) from selected_reports").fetchall()[0][0]
        if reports == 0:
            raise UserError(f"The selected batches of {db_path} hold no loaded report.")
        carried = dict(con.sql(sql("input_types")).fetchall())

        def warnings(mapped: int) -> list[str]:
            return coverage_warnings(int(reports), int(mapped)) + type_warnings(params["types"], carried)

        n_objects = len(vocab.objects)
        if manifest_path(Path(priors_dir), version).exists() and PriorStore(priors_dir).verify(version)["ok"]:
            mark_latest(priors_dir, version)       # `latest` = what this warehouse state gives
            tidy(priors_dir)
            mapped = con.execute("select count(*) from (select distinct source, report_id from report_objects)").fetchall()[0][0]
            return _result(priors_dir, version, False, mapped, warnings(mapped))
        # a damaged version of these inputs is recomputed and republished whole by publish()
        object_risk, pair_risk, record = compute_tables(con, params, chosen, vocab, family_table)
        national = national_summary(con)
    finally:
        con.close()
    mapped = national["populations"][ALL]["mapped_reports"]    # the reports that map to an object
    by_population = record.pop("populations")
    manifest = {
        "version": version,
        "params": params,
        "smoothing": record,
        "populations": {name: dict(national["populations"][name],
                                   smoothing=record if name == ALL else by_population[name])
                        for name in names_of(chosen)},
        "national": {**national["design"],
                     "reports_without_design": national["populations"][ALL]["without_design"],
                     "note": "reports without a valid weight, stratum or PSU count in the unweighted figures "
                             "and are left out of the national ones"},
        "inputs": [{"batch_id": b["batch_id"], "file": b["file"], "sha256": b["sha256"], "source": b["source"],
                    "profile": b["profile"], "profile_sha256": b.get("profile_sha256"),
                    "rows_loaded": b["rows_loaded"], "synthetic": bool(b["synthetic"])} for b in inputs],
        "reports": int(reports),
        "vocabulary": {"sha256": vocab.sha256, "path": str(vocab.path), "rows": len(vocab.rows), "objects": n_objects,
                       **({"parts": [str(p) for p in vocab.parts]} if vocab.parts else {})},
        "roles": role_table.record(),
        **({"families": family_table.record()} if family_table else {}),
        "code_version": code_version(),
        "algorithm": ALGORITHM,
    }
    published = publish(priors_dir, manifest, {"object_risk": object_risk, "pair_risk": pair_risk}, vocab.content,
                        roles_bytes=role_table.content, families_bytes=family_table.content if family_table else None)
    return _result(priors_dir, version, published, mapped, warnings(mapped))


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
    m = read_manifest(Path(priors_dir), version)
    t = len(m["params"]["types"])
    pops = m.get("populations") or {ALL: {"objects": m["tables"]["object_risk"]["rows"] // t,
                                          "pairs": m["tables"]["pair_risk"]["rows"] // t}}
    out = {"version": version, "published": published, "objects": pops[ALL]["objects"],
           "pairs": pops[ALL]["pairs"], "reports": m["reports"], "mapped_reports": mapped,
           "created_at": m["created_at"], "warnings": warnings,
           "populations": [{"name": name, **{k: v for k, v in entry.items() if k != "smoothing"}}
                           for name, entry in pops.items()]}
    if published and m.get("repaired"):
        out["repaired"] = m["repaired"]
        out["warnings"] = warnings + [f"Prior version {version} was damaged and has been republished whole "
                                      f"(its old files are under .damaged/): {'; '.join(m['repaired'])}"]
    return out
