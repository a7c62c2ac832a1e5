"""Ingest + build priors on resampled NEISS reports: the project's DuckDB path
(``warehouse.ingest.ingest_files`` then ``priors.build.build_priors``) against two peers doing
the same reading, rules, vocabulary matching, counts, share filter and smoothing: pandas done
well (``bench.references.profile_pandas`` + ``priors_pandas``) and polars
(``bench.references.priors_polars``). Both peers must give tables identical to the project's, or
nothing is timed. The headline ratios are CPU time (every thread of the process): DuckDB and
polars use both cores, pandas mostly one; wall times, threads and a one-core run (the whole
process pinned to one CPU) stand beside them."""
from __future__ import annotations

import inspect
import itertools
import shutil
from pathlib import Path

from bench import one_cpu
from bench.references import priors_pandas, priors_polars, profile_pandas
from bench.suites import PROJECT, REFERENCE, Workload, require, scratch_dir, timed
from bench.workloads import neiss

from priors.build import DEFAULT_TYPES as BUILT_TYPES   # what the project side builds (the profiles know more types)

K, MIN_SHARE = 1.0, 0.005
POLARS = "polars"
SIDES = (REFERENCE, POLARS, PROJECT)     # pandas first, the project last
# The nightly rebuild (``rebuild_seconds_1m``, full mode): every side again with the populations
# a nightly build publishes, the peers computing each population's tables too, interleaved; so
# the rebuild's peers (``rebuild_seconds_1m_pandas`` / ``_polars``) compute what it computes.
REBUILD = "rebuild"
REBUILD_REPORTS = 1_000_000
REBUILD_POPULATIONS = ("all", "home", "under-5", "65-plus")
REBUILD_PANDAS, REBUILD_POLARS = "rebuild_pandas", "rebuild_polars"
REBUILD_SIDES = (REBUILD_PANDAS, REBUILD_POLARS, REBUILD)


def build_keywords(populations) -> dict:
    """``build_priors`` keywords for ``populations`` (empty when it has no such parameter yet)."""
    from priors.build import build_priors

    if not populations or "populations" not in inspect.signature(build_priors).parameters:
        return {}
    return {"populations": ",".join(populations)}


def project_build(csv, source, workdir, populations=None, types=None):
    """Ingest the export into a fresh warehouse and publish a prior version (``types``: the
    build's accident types, default the project's three); returns ``(priors_dir, version)``."""
    from priors.build import build_priors
    from warehouse.ingest import ingest_files

    workdir.mkdir(parents=True)
    db, priors_dir = workdir / "warehouse.duckdb", workdir / "priors"
    ingest_files(db, [csv], source.profile, codes=source.codes)
    built = build_priors(db, priors_dir, k=K, min_share=MIN_SHARE, **build_keywords(populations),
                         **({"types": types} if types else {}))
    return priors_dir, built["version"]


def pandas_build(csv, profile, vocabulary, codes, populations=None):
    """The same two tables with pandas; returns ``(object_risk, pair_risk)``; with
    ``populations`` (``Population`` objects) per population, with a ``population`` column."""
    export = profile_pandas.read_export(csv, profile, codes)
    objects = profile_pandas.report_objects(export, vocabulary.rows)
    if populations is not None:
        return priors_pandas.by_population(objects, export["types"], export["fields"], populations, BUILT_TYPES,
                                           k=K, min_share=MIN_SHARE, objects=vocabulary.objects)
    singles = priors_pandas.object_risk(objects, export["types"], len(export["reports"]), BUILT_TYPES,
                                        k=K, min_share=MIN_SHARE, objects=vocabulary.objects)
    pairs = priors_pandas.pair_risk(objects, export["types"], BUILT_TYPES, k=K)
    return singles, pairs


def prepare(size) -> Workload:
    from priors.vocabulary import load_vocabulary
    from warehouse.profiles import load_profile

    scratch = scratch_dir("priors")
    source = neiss.seed(scratch)
    csv = neiss.resample(source, size.reports, scratch / "reports.csv")
    profile, vocabulary = load_profile(source.profile), load_vocabulary()
    codes = profile_pandas.code_table(source.codes) if source.codes else None
    runs = itertools.count()
    written: list = []

    def project(populations=None):
        written.append(scratch / f"build-{next(runs)}")
        return project_build(csv, source, written[-1], populations)

    def clear():   # untimed, after each build: the reference keeps nothing either
        while written:
            shutil.rmtree(written.pop(), ignore_errors=True)

    from priors.populations import load_populations

    populations = load_populations(REBUILD_POPULATIONS)
    sides = {REFERENCE: lambda: pandas_build(csv, profile, vocabulary, codes),
             POLARS: lambda: priors_polars.build(csv, profile, vocabulary, codes, k=K, min_share=MIN_SHARE, types=BUILT_TYPES),
             PROJECT: project,
             REBUILD_PANDAS: lambda: pandas_build(csv, profile, vocabulary, codes, populations),
             REBUILD_POLARS: lambda: priors_polars.build(csv, profile, vocabulary, codes, k=K, min_share=MIN_SHARE, types=BUILT_TYPES,
                                                         populations=populations),
             REBUILD: lambda: project(REBUILD_POPULATIONS)}
    facts = {"reports": size.reports, "seed": source.origin, "profile": source.profile,
             "csv_mb": round(csv.stat().st_size / 2**20, 1), "k": K, "min_share": MIN_SHARE}
    workload = Workload(sides=sides, facts=facts, scratch=scratch, after={PROJECT: clear, REBUILD: clear})
    workload.populations = populations
    workload.csv, workload.source, workload.profile = csv, source, profile
    workload.vocabulary, workload.codes = vocabulary, codes
    return workload


def _differences(side: str, singles, pairs, version) -> list[str]:
    """Every column of both tables of one peer against one population's view of the project's version."""
    return [f"{side}: {p}" for p in
            priors_pandas.compare(singles, version.object_risk, ["object", "accident_type"])
            + priors_pandas.compare(pairs, version.pair_risk, ["object_a", "object_b", "accident_type"])]


def agreement(workload) -> dict:
    """Build every way once and compare every column of both tables, each peer against the
    project: population ``all`` (the timed sides) and each of :data:`REBUILD_POPULATIONS` (the
    rebuild's sides)."""
    from priors.store import PriorStore

    problems, rows = [], {}
    priors_dir, version = project_build(workload.csv, workload.source, workload.scratch / "check")
    loaded = PriorStore(priors_dir).load(version)
    for side in (REFERENCE, POLARS):
        singles, pairs = workload.sides[side]()
        problems += _differences(side, singles, pairs, loaded)
        rows[side] = (len(singles), len(pairs))
    priors_dir, version = project_build(workload.csv, workload.source, workload.scratch / "check-populations",
                                        REBUILD_POPULATIONS)
    loaded = PriorStore(priors_dir).load(version)
    populations = build_keywords(REBUILD_POPULATIONS).get("populations", "all").split(",")
    for side in (REBUILD_PANDAS, REBUILD_POLARS):
        singles, pairs = workload.sides[side]()
        for name in populations:
            problems += _differences(f"{side} {name}", singles[singles["population"] == name].drop(columns="population"),
                                     pairs[pairs["population"] == name].drop(columns="population"),
                                     loaded.population(name))
    for folder in ("check", "check-populations"):
        shutil.rmtree(workload.scratch / folder, ignore_errors=True)
    return {"identical": not problems, "problems": problems[:10], "populations_checked": populations,
            "object_rows": rows[REFERENCE][0], "pair_rows": rows[REFERENCE][1]}


def run(size) -> dict:
    workload = prepare(size)
    try:
        agree = require(agreement(workload))
        timing = timed(workload, size.priors_repetitions, sides=SIDES)
        with one_cpu.pinned():
            one_core = timed(workload, size.priors_repetitions, sides=SIDES)
        rebuild = rebuild_timing(workload, timing, size) if size.reports == REBUILD_REPORTS else None
        if rebuild is not None and size.memory:
            rebuild["memory"] = rebuild_memory(workload)
    finally:
        workload.close()
    reports = size.reports
    cpu = timing["median_cpu_s"]
    return {"facts": workload.facts, "agreement": agree, "timing": timing, "rebuild": rebuild,
            "one_core": {"how": one_cpu.HOW, "timing": one_core,
                         "ratio_vs": {side: one_core["median_s"][side] / one_core["median_s"][PROJECT]
                                      for side in (REFERENCE, POLARS)}},
            "cpu_ratio_vs": {side: cpu[side] / cpu[PROJECT] for side in (REFERENCE, POLARS)},
            "wall_ratio_vs": {side: timing["median_s"][side] / timing["median_s"][PROJECT] for side in (REFERENCE, POLARS)},
            "reports_per_second": {s: reports / timing["median_s"][s] for s in SIDES},
            "minutes_per_million_reports": {s: timing["median_s"][s] / reports * 1e6 / 60 for s in SIDES}}


def rebuild_timing(workload, timing: dict, size) -> dict:
    """The nightly rebuild: ingest + build with :data:`REBUILD_POPULATIONS`, the peers computing
    the same populations, interleaved after the one-population sides (the project's own samples
    where the build takes no populations yet), with the project's one-population median beside."""
    populations = build_keywords(REBUILD_POPULATIONS).get("populations")
    out = {"reports": size.reports, "populations": populations.split(",") if populations else ["all"],
           "one_population_median_s": timing["median_s"][PROJECT]}
    if not populations:
        return {**out, "samples_s": list(timing["samples_s"][PROJECT]), "median_s": timing["median_s"][PROJECT],
                "cpu_samples_s": list(timing["cpu_samples_s"][PROJECT]), "median_cpu_s": timing["median_cpu_s"][PROJECT]}
    rebuild = timed(workload, size.priors_repetitions, sides=REBUILD_SIDES)
    return {**out, "timing": rebuild, "samples_s": rebuild["samples_s"][REBUILD], "median_s": rebuild["median_s"][REBUILD],
            "cpu_samples_s": rebuild["cpu_samples_s"][REBUILD], "median_cpu_s": rebuild["median_cpu_s"][REBUILD],
            "peers": {side.removeprefix("rebuild_"): {"median_s": rebuild["median_s"][side],
                                                      "median_cpu_s": rebuild["median_cpu_s"][side]}
                      for side in (REBUILD_PANDAS, REBUILD_POLARS)}}


def rebuild_memory(workload) -> dict:
    """The nightly rebuild's peak resident memory (``VmHWM``), in a fresh process that only
    ingests the export on disk and builds (``bench.rebuild``), as a nightly job runs: the
    harness's memory processes also hold the prepared workload (the resampled 1M reports, about
    600 MB), which is not the rebuild's."""
    from bench import rebuild

    root = Path(__file__).resolve().parents[2]
    return rebuild.run_once(workload.csv, workload.scratch / "rebuild-memory", root)


def memory_sides(size) -> tuple[str, ...]:
    """Peak memory of every side of the ratios, each in its own process (``bench.memory``)."""
    return SIDES
