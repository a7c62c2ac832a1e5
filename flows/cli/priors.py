"""``homerisk priors build | list | show | diff | verify | vocabulary | evaluate`` (DESIGN §5)."""
from __future__ import annotations

import click

from flows import commands
from flows.cli import SuggestingGroup
from flows.cli.common import command_options, emit
from priors.manifests import Manifests
from priors.populations import load_populations
from warehouse.errors import UserError


def _ints(value: str | None) -> list[int] | None:
    if not value:
        return None
    try:
        return [int(v) for v in value.split(",") if v.strip()]
    except ValueError:
        raise UserError(f"--batches takes comma-separated batch ids, not '{value}'.") from None


def _list(value: str | None) -> list[str] | None:
    return [v.strip() for v in value.split(",") if v.strip()] if value else None


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:.4f}"


def _table(rows: list[dict], columns: list[str]) -> str:
    cells = [[("" if r.get(c) is None else (f"{r[c]:.4f}" if isinstance(r[c], float) else str(r[c]))) for c in columns] for r in rows]
    widths = [max([len(c)] + [len(row[i]) for row in cells]) for i, c in enumerate(columns)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(row, widths)) for row in cells]
    return "\n".join(lines)


selection = [
    click.option("--batches", default=None, help="Comma-separated warehouse batch ids (default: all)."),
    click.option("--sources", "--source", "sources", default=None, help="Comma-separated sources, e.g. neiss (default: all)."),
]


def population_options(func):
    """``--population P[,P…]`` and ``--populations FILE`` (DESIGN §1b)."""
    func = click.option("--populations", "populations_file", type=click.Path(dir_okay=False), default=None,
                        help="TOML file of [[population]] tables (name, locations, age_min, age_max, sexes).")(func)
    return click.option("--population", "population", default=None, metavar="P[,P…]",
                        help="Populations to build, e.g. all,home,65-plus (built-in: all, home, under-5, 65-plus, "
                             "home-under-5, home-65-plus; default: all only).")(func)


def with_selection(func):
    for option in reversed(selection):
        func = option(func)
    return func


@click.group(cls=SuggestingGroup)
def priors():
    """Versioned risk priors: build, inspect, compare, verify, evaluate."""


@priors.command()
@click.option("--k", "k", type=float, default=1.0, show_default=True, help="Laplace pseudo-count k.")
@click.option("--min-share", type=float, default=0.0005, show_default=True, help="Exclude objects below this share of all reports.")
@click.option("--types", default="cut,fire,fall", show_default=True, help="Comma-separated accident types.")
@click.option("--vocabulary", type=click.Path(dir_okay=False), default=None, help="Vocabulary CSV (default: the shipped one).")
@click.option("--roles", type=click.Path(dir_okay=False), default=None,
              help="Roles CSV object,role (object|surface; default: the shipped one).")
@click.option("--smoothing", type=click.Choice(["laplace", "empirical-bayes", "hierarchical"]), default="laplace",
              show_default=True,
              help="Single-object priors: laplace (the paper: pulled towards 1/N by k), empirical-bayes (pulled "
                   "towards each type's base rate, strength fitted by marginal likelihood; better held-out log-loss) "
                   "or hierarchical (object → product family → base rate); docs/priors.md.")
@click.option("--pair-smoothing", type=click.Choice(["laplace", "shrunk", "hierarchical"]), default="laplace",
              show_default=True,
              help="Pair priors: laplace (the paper), shrunk (towards what the two objects' single priors predict) or "
                   "hierarchical (with --smoothing hierarchical: rare pairs borrow from their family pair).")
@click.option("--families", type=click.Path(dir_okay=False), default=None,
              help="Product family CSV code_from,code_to,family for --smoothing hierarchical (default: the shipped one).")
@click.option("--allow-synthetic-mix", is_flag=True,
              help="Build on generated (synthetic, e.g. the demo's) and real batches together; refused otherwise.")
@population_options
@with_selection
@click.option("--wait", "wait", type=click.FloatRange(min=0), default=None, metavar="SECONDS",
              help="Seconds to wait for an ingest that is writing the warehouse (default: $HOMERISK_LOCK_TIMEOUT, 120).")
@command_options()
def build(k, min_share, types, vocabulary, roles, smoothing, pair_smoothing, families, allow_synthetic_mix, population,
          populations_file, batches, sources, wait, home, as_json):
    """Compute and publish a prior version (nothing new is published for the same inputs)."""
    from priors.build import parse_types  # lazy: 'priors list' and '--help' load no pandas (~0.7 s)

    parse_types(types)                                   # checked here, before anything runs (one sentence)
    if population or populations_file:
        load_populations(population, populations_file)
    out = commands.build_priors(home, k=k, min_share=min_share, types=types,  # a Prefect flow run
                                vocabulary=vocabulary, smoothing=smoothing, pair_smoothing=pair_smoothing,
                                batches=_ints(batches), sources=_list(sources),
                                populations=population, populations_file=populations_file,
                                **({"roles": roles} if roles else {}), **({"wait": wait} if wait is not None else {}),
                                **({"allow_synthetic_mix": True} if allow_synthetic_mix else {}),
                                **({"families": families} if families else {}))

    def human(o):
        text = (f"prior version {o['version']} {'published' if o['published'] else 'already published (nothing new)'}: "
                f"{o['objects']} objects, {o['pairs']} pairs from {o['reports']} reports "
                f"({o['mapped_reports']} mapped to an object)")
        if len(o["populations"]) > 1:
            text += "".join(f"\n  population {p['name']}: {p['reports']} reports ({p['mapped_reports']} mapped), "
                            f"{p['pairs']} pairs" for p in o["populations"])
        return text + "".join(f"\nwarning: {w}" for w in o["warnings"])

    emit(out, as_json, human)


@priors.command(name="list")
@command_options()
def list_(home, as_json):
    """Versions, newest first."""
    versions = Manifests(home.priors).list()
    for damaged in (v for v in versions if v.get("problem")):
        click.echo(f"warning: {damaged['problem']}", err=True)
    emit({"versions": versions}, as_json, lambda o: _table(
        [{"version": v["version"], "created_at": v["created_at"] or "DAMAGED", "reports": v["reports"],
          "k": (v["params"] or {}).get("k"), "min_share": (v["params"] or {}).get("min_share"),
          "types": ",".join((v["params"] or {}).get("types") or []),
          "smoothing": f"{(v['params'] or {}).get('smoothing')}/{(v['params'] or {}).get('pair_smoothing')}"}
         for v in o["versions"]],
        ["version", "created_at", "reports", "k", "min_share", "types", "smoothing"]) if o["versions"] else "no prior version yet")


@priors.command()
@click.argument("version")
@click.option("--object", "object_", default=None, help="Only this object's rows (and its pairs).")
@click.option("--population", "population", default="all", show_default=True, help="Which population's rows.")
@click.option("--type", "accident_type", default=None, help="Only this accident type's rows.")
@click.option("--top", type=click.IntRange(min=1), default=None,
              help="With --type: the N objects most prone to it (highest risk, excluded objects left out).")
@command_options()
def show(version, object_, population, accident_type, top, home, as_json):
    """One version's manifest and rows: counts, risks, national estimates with 95 % CI and CPSC's flag."""
    from priors.national import with_intervals  # lazy: keeps 'priors list' from loading pandas (~0.5 s)
    from priors.store import PriorStore

    if top is not None and accident_type is None:
        raise UserError("--top ranks the objects of one accident type: give --type too.")
    prior = PriorStore(home.priors).load(version).population(population)
    rows = with_intervals(prior.object_risk)
    if accident_type is not None:
        if accident_type not in prior.types:
            raise UserError(f"Accident type '{accident_type}' is not in prior version {prior.version} "
                            f"(its types: {', '.join(prior.types)}).")
        rows = rows[rows["accident_type"] == accident_type]
        if top is not None:
            rows = rows[~rows["excluded"]].sort_values(["risk", "object"], ascending=[False, True]).head(top)
    pairs = with_intervals(prior.pair_risk)
    if object_ is not None:
        rows = rows[rows["object"] == object_]
        if rows.empty:
            raise UserError(f"Object '{object_}' is not in prior version {prior.version}.")
        pairs = pairs[(pairs["object_a"] == object_) | (pairs["object_b"] == object_)]
    out = {"version": prior.version, "population": population, "manifest": prior.manifest,
           "rows": _records(rows)}
    if object_ is not None:
        out["pairs"] = _records(pairs)

    def human(o):
        pop = (o["manifest"].get("populations") or {}).get(population, {})
        head = (f"prior version {o['version']}, population {population} ({pop.get('reports', o['manifest']['reports'])} "
                f"reports, created {o['manifest']['created_at']})")
        shown = [dict(r, national=_national(r)) for r in o["rows"]]
        return head + "\n" + _table(shown, ["object", "accident_type", "count", "total", "share", "risk", "excluded",
                                            "national", "unstable_reason"])

    emit(out, as_json, human)


def _records(frame) -> list[dict]:
    return frame.astype(object).where(frame.notna(), None).to_dict("records")


def _national(row: dict) -> str:
    """``8,601 (95% CI 6,883–10,319)``, with ``unstable`` when CPSC's rule flags it; '' without a design."""
    if row.get("national_estimate") is None:
        return ""
    text = f"{row['national_estimate']:,.0f}"
    if row.get("national_estimate_low") is not None:
        text += f" (95% CI {row['national_estimate_low']:,.0f}–{row['national_estimate_high']:,.0f})"
    return text + (" unstable" if row.get("unstable") else "")


@priors.command()
@click.argument("a")
@click.argument("b")
@click.option("--population", "population", default=None, help="Compare only this population (default: every one).")
@command_options()
def diff(a, b, population, home, as_json):
    """What changed between two versions, per population."""
    from priors.store import PriorStore  # lazy: keeps 'priors list' from loading pandas (~0.5 s)

    out = PriorStore(home.priors).diff(a, b, population=population)

    def human(o):
        lines = [f"{o['a']} → {o['b']}: {len(o['changed'])} changed, {len(o['added'])} added, {len(o['removed'])} removed rows"]
        from reports.prior_section import param_text  # lazy: matplotlib (~1 s) only for the human-readable diff

        lines += [f"  param {k}: {param_text(v['a'])} → {param_text(v['b'])}" for k, v in o["params"].items()]
        for row in o["changed"][:40]:
            key = "/".join(str(row[c]) for c in ("population", "object", "object_a", "object_b", "accident_type") if c in row)
            value = "risk" if "risk" in row["a"] else "phi"
            lines.append(f"  {row['table']} {key}: {value} {_fmt(row['a'][value])} → {_fmt(row['b'][value])}")
        return "\n".join(lines)

    emit(out, as_json, human)


@priors.command()
@click.argument("version")
@command_options()
def verify(version, home, as_json):
    """Re-hash the files against the manifest (exit 1 when anything differs)."""
    from priors.store import PriorStore  # lazy: keeps 'priors list' from loading pandas (~0.5 s)

    out = PriorStore(home.priors).verify(version)
    emit(out, as_json, lambda o: f"prior version {o['version']}: " + ("ok" if o["ok"] else "PROBLEMS\n  " + "\n  ".join(o["problems"])))
    if not out["ok"]:
        raise SystemExit(1)


@priors.command()
@click.option("--vocabulary", type=click.Path(dir_okay=False), default=None, help="Vocabulary CSV (default: the shipped one).")
@click.option("--classes", type=click.Path(dir_okay=False), default=None,
              help="Scene class names, one a line (e.g. nyu894_names.txt): list those the vocabulary lacks.")
@click.option("--top", type=int, default=20, show_default=True, help="How many unmapped products to list.")
@with_selection
@command_options()
def vocabulary(vocabulary, classes, top, batches, sources, home, as_json):
    """Coverage of the vocabulary on what is in the warehouse."""
    from priors.coverage import vocabulary_coverage  # lazy: 'priors list' loads no duckdb, pyarrow (~0.4 s)

    out = vocabulary_coverage(home.warehouse, vocabulary, classes=classes, top=top, batches=_ints(batches), sources=_list(sources))

    def human(o):
        v = o["vocabulary"]
        lines = [f"vocabulary {v['path']} ({v['objects']} objects, {v['rows']} entries, sha256 {v['sha256'][:12]})",
                 f"{o['mapped_reports']} of {o['reports']} reports ({o['mapped_share']:.1%}) map to at least one object",
                 "most frequent unmapped products:"]
        lines += [f"  {p['reports']:6d}  {p['product_code'] if p['product_code'] is not None else '-':>5}  {p['product_name'] or ''}"
                  for p in o["unmapped_products"]]
        lines.append(f"{len(o['objects_without_reports'])} objects without a report: " + ", ".join(o["objects_without_reports"]))
        if "classes_not_in_vocabulary" in o:
            lines.append(f"{len(o['classes_not_in_vocabulary'])} classes not in the vocabulary")
        return "\n".join(lines)

    emit(out, as_json, human)


@priors.command()
@click.argument("version", required=False)
@click.option("--folds", type=int, default=5, show_default=True, help="Cross-validation folds (by report).")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the fold assignment.")
@click.option("--k", "k", type=float, default=1.0, show_default=True, help="Laplace k (without VERSION).")
@click.option("--types", default="cut,fire,fall", show_default=True, help="Accident types (without VERSION).")
@click.option("--vocabulary", type=click.Path(dir_okay=False), default=None, help="Vocabulary CSV (without VERSION).")
@click.option("--families", type=click.Path(dir_okay=False), default=None,
              help="Product family CSV for the hierarchical mode (default: VERSION's, else the shipped one).")
@click.option("--population", "population", default=None,
              help="Also score this population's own held-out reports: its priors against the all-reports priors.")
@click.option("--populations", "populations_file", type=click.Path(dir_okay=False), default=None,
              help="TOML file declaring --population (when it is not built in or in VERSION).")
@click.option("--oracle", is_flag=True, default=False,
              help="Also print how far below empirical-Bayes any per-object prior could go (priors fitted on every report).")
@with_selection
@command_options()
def evaluate(version, folds, seed, k, types, vocabulary, families, population, populations_file, oracle, batches,
             sources, home, as_json):
    """Cross-validated prior quality: log-loss, Brier and calibration per mode and baseline."""
    from priors.evaluate import evaluate_priors  # lazy: keeps 'priors list' from loading pandas and duckdb (~0.8 s)

    out = evaluate_priors(home.warehouse, priors_dir=home.priors, version=version, folds=folds, seed=seed, k=k,
                          types=types, vocabulary=vocabulary, batches=_ints(batches), sources=_list(sources),
                          population=population, populations_file=populations_file, families=families, oracle=oracle)

    def human(o):
        types_ = o["params"]["types"]
        lines = [f"{o['folds']}-fold cross-validation (seed {o['seed']}) over {o['reports']} reports: "
                 f"{o['cases']} (report, object) cases, {o['pair_cases']} (report, pair) cases"]
        for title, block in (("objects", o), ("pairs", o["pairs"])):
            lines.append(f"{title}: mode  log-loss (overall, {', '.join(types_)})  |  Brier (overall)")
            for mode, ll in block["log_loss"].items():
                if ll is None:
                    continue
                lines.append(f"  {mode:24s} {_fmt(ll['overall'])} ({', '.join(_fmt(ll[t]) for t in types_)})"
                             f"  |  {_fmt(block['brier'][mode]['overall'])}")
        if "population" in o:
            p = o["population"]
            lines.append(f"population {p['name']}: {p['reports']} reports, {p['cases']} held-out (report, object) cases")
            for mode, ll in p["log_loss"].items():
                if ll is not None:
                    lines.append(f"  {mode:34s} {_fmt(ll['overall'])} ({', '.join(_fmt(ll[t]) for t in types_)})"
                                 f"  |  {_fmt(p['brier'][mode]['overall'])}")
        for scope, b in o.get("oracle", {}).items():
            fitted = ", ".join(f"{m} {_fmt(v)}" for m, v in b["in_sample"].items())
            lines.append(f"oracle {scope}: held-out reference {_fmt(b['reference'])}; fitted on every report: "
                         f"{fitted} ({b['room_percent']['in_sample']:.1f} % below); true rates about "
                         f"{_fmt(b['true_rates'])} ({b['room_percent']['true_rates']:.1f} % below)")
            for bin_ in b.get("by_support", []):
                lines.append(f"  objects of training total {bin_['total_from']}–{bin_['total_below'] or ''}: "
                             f"{bin_['cases']} cases, share of the loss: empirical-Bayes {_fmt(bin_['empirical-bayes'])}, "
                             f"hierarchical {_fmt(bin_['hierarchical'])}, true rates {_fmt(bin_['true_rates'])}")
        return "\n".join(lines)

    emit(out, as_json, human)
