"""The prior tables from an export with polars: the tool a data engineer would pick today
instead of pandas, so the project's DuckDB path has to be ahead of it too.

What a competent polars user writes: one ``pl.read_csv`` (every column as a string, polars'
multi-threaded reader), then expressions and joins for the same steps the source profile
declares (ids, dates, products, narrative, the accident-type rules), the vocabulary matching
(product codes, product-name keywords with the most specific keyword winning, narrative
keywords) and the counts, share filter and Laplace smoothing of DESIGN §1. Regular expressions
run in polars' own engine (Rust ``regex``); the harness checks that the tables equal the
project's, so any difference of regex dialect would show. Polars uses every core it is given;
the suite reports its CPU time and threads beside the wall clock, and a one-core figure.
"""
from __future__ import annotations

import io
from pathlib import Path

import pandas as pd
import polars as pl

from bench.references.priors_pandas import default_reason
from bench.references.profile_pandas import TEXT_JOIN


def _column(frame: pl.DataFrame, profile, logical: str) -> str | None:
    """The column name for a logical name (its spellings matched case-insensitively), or None."""
    by_upper = {c.strip().upper(): c for c in frame.columns}
    for spelling in profile.spellings(logical):
        if spelling.strip().upper() in by_upper:
            return by_upper[spelling.strip().upper()]
    return None


def _read(path: Path, profile) -> pl.DataFrame:
    delimiter, quote = profile.dialect(path)
    source: Path | io.BytesIO = path
    if profile.encoding.replace("-", "").lower() not in ("utf8", "utf8sig"):   # polars reads UTF-8 only
        source = io.BytesIO(path.read_bytes().decode(profile.encoding).encode("utf-8"))
    return pl.read_csv(source, infer_schema=False, separator=delimiter, quote_char=quote or None,
                       empty_string_is_null=False)


def read_export(path, profile, codes: dict[str, int] | None = None) -> dict[str, pl.DataFrame]:
    """``reports`` (report_id, narrative), ``products`` (report_id, product_code, product_name)
    and ``types`` (report_id, accident_type), with the warehouse's rules: rows without an id or
    with an unparseable date dropped, a repeated id kept once (the first)."""
    frame = _read(Path(path), profile)
    rid = pl.col(_column(frame, profile, profile.id_column)).str.strip_chars()
    keep = rid != ""
    if profile.date_column:
        date = pl.col(_column(frame, profile, profile.date_column)).str.strip_chars()
        keep = keep & pl.any_horizontal([date.str.strptime(pl.Date, f, strict=False).is_not_null()
                                         for f in profile.date_formats])
    frame = frame.with_columns(report_id=rid).filter(keep).filter(pl.col("report_id").is_first_distinct())
    texts = [c for c in (_column(frame, profile, t) for t in profile.text_columns) if c is not None]
    narrative = (pl.concat_str([pl.col(c).str.strip_chars() for c in texts], separator=TEXT_JOIN)
                 if texts else pl.lit(""))
    frame = frame.with_columns(narrative=narrative)
    return {"reports": frame.select("report_id", "narrative"), "products": _products(frame, profile, codes),
            "types": _types(frame, profile), "fields": _fields(frame, profile)}


def _fields(frame: pl.DataFrame, profile) -> pl.DataFrame:
    """``report_id`` and the report fields populations filter on, read as the warehouse reads
    them (``bench.references.profile_pandas._fields`` says how)."""
    given = {"age_years": pl.lit(None, dtype=pl.Float64), "location": pl.lit(None, dtype=pl.String),
             "sex": pl.lit(None, dtype=pl.String)}
    for fm in profile.fields:
        column = _column(frame, profile, fm.column)
        if fm.field not in given or column is None:
            continue
        raw = pl.col(column).str.strip_chars()
        raw = pl.when(raw != "").then(raw)
        if fm.kind == "age":
            x = raw.cast(pl.Float64, strict=False)
            age = pl.when((x > 0) & (x <= 120)).then(x)
            if fm.unit == "neiss":
                age = pl.when(x.is_between(201, 223)).then((x - 200) / 12).otherwise(age)
            given[fm.field] = age
        elif fm.keys:
            meaning = raw.str.to_uppercase().replace_strict(dict(zip(fm.keys, fm.values)), default=None,
                                                            return_dtype=pl.String)
            given[fm.field] = pl.when(meaning != "").then(meaning)
        else:
            given[fm.field] = raw.str.to_lowercase()
    return frame.select("report_id", **given)


def in_population(population) -> pl.Expr:
    """A ``priors.populations.Population`` as a filter over ``_fields``: a set condition never keeps a null."""
    keep = pl.lit(True)
    if population.locations is not None:
        keep = keep & pl.col("location").is_in(list(population.locations)).fill_null(False)
    if population.sexes is not None:
        keep = keep & pl.col("sex").is_in(list(population.sexes)).fill_null(False)
    if population.age_min is not None:
        keep = keep & (pl.col("age_years") >= population.age_min).fill_null(False)
    if population.age_max is not None:
        keep = keep & (pl.col("age_years") < population.age_max).fill_null(False)
    return keep


def _products(frame: pl.DataFrame, profile, codes) -> pl.DataFrame:
    absent = list(profile.product_absent)
    parts = []
    for code_col, name_col in zip(profile.product_codes, profile.product_names):
        name = _column(frame, profile, name_col) if name_col else None
        code = _column(frame, profile, code_col) if code_col else None
        given = [pl.col(c).str.strip_chars() for c in (name, code) if c is not None]
        present = pl.any_horizontal([~g.str.to_uppercase().is_in(absent) for g in given])
        name_x = pl.col(name).str.strip_chars() if name else pl.lit(None, dtype=pl.String)
        if code:
            code_x = pl.col(code).str.strip_chars().cast(pl.Float64, strict=False).cast(pl.Int64)
        elif codes is not None and name:
            code_x = name_x.str.to_uppercase().replace_strict(codes, default=None, return_dtype=pl.Int64)
        else:
            code_x = pl.lit(None, dtype=pl.Int64)
        parts.append(frame.filter(present).select("report_id", product_code=code_x, product_name=name_x))
    return pl.concat(parts)


def _types(frame: pl.DataFrame, profile) -> pl.DataFrame:
    """One row per (report, type) for which at least one of the profile's rules fires."""
    fired = {t: [] for t in profile.types}
    for rule in profile.rules:
        for logical in rule.columns:
            column = "narrative" if logical in profile.text_columns else _column(frame, profile, logical)
            if column is None:
                continue
            values = pl.col(column)
            if rule.kind == "in":
                hit = values.str.strip_chars().str.to_uppercase().is_in(list(rule.values))
            elif rule.kind == "keywords":
                text = values if rule.case_sensitive else values.str.to_uppercase()
                hit = pl.any_horizontal([text.str.contains(w, literal=True) for w in rule.values])
            else:
                inline = "" if rule.case_sensitive else "(?i)"
                text = values.str.replace_all(inline + rule.unless, " ") if rule.unless else values
                hit = text.str.contains(inline + rule.pattern)
            fired[rule.type].append(hit)
    flags = frame.select("report_id", *[pl.any_horizontal(h).alias(t) for t, h in fired.items() if h])
    return pl.concat([flags.filter(pl.col(t)).select("report_id", accident_type=pl.lit(t))
                      for t in flags.columns[1:]])


def report_objects(export: dict[str, pl.DataFrame], vocabulary_rows) -> pl.DataFrame:
    """One row per (report, object) by product code, product-name keyword or narrative keyword
    (case-insensitive substrings; of two product keywords in one name where one contains the
    other, only the longer counts)."""
    vocab = pl.DataFrame(list(vocabulary_rows), schema=["object", "match", "value"], orient="row")
    products, reports = export["products"], export["reports"]
    by_code = vocab.filter(pl.col("match") == "product_code").select(
        "object", product_code=pl.col("value").cast(pl.Int64))
    found = [products.join(by_code, on="product_code").select("report_id", "object"), _by_name(products, vocab)]
    terms = vocab.filter(pl.col("match") == "narrative_keyword")
    lowered = reports.lazy().select("report_id", text=pl.col("narrative").str.to_lowercase()).cache()
    by_keyword = [lowered.filter(pl.col("text").str.contains(term.lower(), literal=True)).select("report_id", object=pl.lit(obj))
                  for obj, term in terms.select("object", "value").iter_rows()]
    if by_keyword:   # one lazy plan: polars runs the keyword scans in parallel
        found.append(pl.concat(by_keyword).collect())
    return pl.concat(found).unique()


def _by_name(products: pl.DataFrame, vocab: pl.DataFrame) -> pl.DataFrame:
    names = products.select("product_name").drop_nulls().unique().with_columns(
        lower=pl.col("product_name").str.to_lowercase())
    terms = vocab.filter(pl.col("match") == "product_keyword").select("object", term=pl.col("value").str.to_lowercase()).unique()
    lazy = names.lazy().cache()
    found = pl.concat([lazy.filter(pl.col("lower").str.contains(term, literal=True))
                       .select("product_name", object=pl.lit(obj), term=pl.lit(term))
                       for obj, term in terms.iter_rows()]).collect().unique()
    other = found.select("product_name", other="term")
    beaten = (found.join(other, on="product_name")
              .filter((pl.col("other").str.len_chars() > pl.col("term").str.len_chars())
                      & pl.col("other").str.contains(pl.col("term"), literal=True))
              .select("product_name", "object", "term").unique())
    kept = found.join(beaten, on=["product_name", "object", "term"], how="anti").select("product_name", "object").unique()
    return products.join(kept, on="product_name").select("report_id", "object")


def object_risk(report_objects: pl.DataFrame, report_types: pl.DataFrame, n_reports: int,
                types: tuple[str, ...], *, k: float = 1.0, min_share: float = 0.005,
                objects: list[str] | None = None) -> pd.DataFrame:
    """``count(o,a)``, ``total(o)``, ``share``, ``risk_raw``, ``risk``, ``excluded`` and its reason
    (the columns of ``bench.references.priors_pandas.object_risk``)."""
    ro = report_objects.select("report_id", "object").unique()
    rt = report_types.select("report_id", "accident_type").unique().filter(pl.col("accident_type").is_in(list(types)))
    totals = ro.group_by("object").agg(total=pl.len())
    counts = ro.join(rt, on="report_id").group_by("object", "accident_type").agg(count=pl.len())
    names = pl.DataFrame({"object": sorted(set(totals["object"].to_list()) | set(objects or ()))})
    grid = names.join(pl.DataFrame({"accident_type": list(types)}), how="cross")
    table = (grid.join(counts, on=["object", "accident_type"], how="left").join(totals, on="object", how="left")
             .with_columns(pl.col("count").fill_null(0).cast(pl.Int64), pl.col("total").fill_null(0).cast(pl.Int64))
             .with_columns(share=pl.col("total") / n_reports if n_reports else pl.lit(0.0))
             .with_columns(risk_raw=pl.when(pl.col("total") > 0).then(pl.col("count") / pl.col("total")),
                           risk=(pl.col("count") + k) / (pl.col("total") + k * len(types)),
                           excluded=(pl.col("total") == 0) | (pl.col("share") < min_share)))
    out = table.to_pandas()
    out["exclusion_reason"] = [default_reason(n, s, min_share) if x else None
                               for n, s, x in zip(out["total"], out["share"], out["excluded"])]
    return out[["object", "accident_type", "count", "total", "share", "risk_raw", "risk", "excluded",
                "exclusion_reason"]]


def pair_risk(report_objects: pl.DataFrame, report_types: pl.DataFrame, types: tuple[str, ...],
              *, k: float = 1.0) -> pd.DataFrame:
    """``count(o1,o2,a)``, ``total(o1,o2)`` over reports that involve both, and ``phi``."""
    ro = report_objects.select("report_id", "object").unique()
    multi = ro.filter(pl.len().over("report_id") > 1)
    pairs = (multi.join(multi, on="report_id", suffix="_b").rename({"object": "object_a"})
             .filter(pl.col("object_a") < pl.col("object_b")))
    totals = pairs.group_by("object_a", "object_b").agg(total=pl.len())
    rt = report_types.select("report_id", "accident_type").unique().filter(pl.col("accident_type").is_in(list(types)))
    counts = pairs.join(rt, on="report_id").group_by("object_a", "object_b", "accident_type").agg(count=pl.len())
    grid = totals.join(pl.DataFrame({"accident_type": list(types)}), how="cross")
    table = (grid.join(counts, on=["object_a", "object_b", "accident_type"], how="left")
             .with_columns(pl.col("count").fill_null(0).cast(pl.Int64), pl.col("total").cast(pl.Int64))
             .with_columns(phi=(pl.col("count") + k) / (pl.col("total") + k * len(types))))
    return table.select("object_a", "object_b", "accident_type", "count", "total", "phi").to_pandas()


def build(csv, profile, vocabulary, codes, *, k: float, min_share: float, types: tuple[str, ...],
          populations=None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Both prior tables from one export: ``(object_risk, pair_risk)`` as pandas frames (for the
    comparison; the conversion of a few thousand rows is part of the timed work), for ``types``. With
    ``populations`` (``priors.populations.Population`` objects) each is computed within its
    population and the tables carry a ``population`` column."""
    export = read_export(csv, profile, codes)
    objects = report_objects(export, vocabulary.rows)
    if populations is None:
        singles = object_risk(objects, export["types"], export["reports"].height, types, k=k,
                              min_share=min_share, objects=vocabulary.objects)
        return singles, pair_risk(objects, export["types"], types, k=k)
    singles, pairs = [], []
    for population in populations:
        ids = export["fields"].filter(in_population(population)).select("report_id")
        ro, rt = objects.join(ids, on="report_id", how="semi"), export["types"].join(ids, on="report_id", how="semi")
        singles.append(object_risk(ro, rt, ids.height, types, k=k, min_share=min_share,
                                   objects=vocabulary.objects).assign(population=population.name))
        pairs.append(pair_risk(ro, rt, types, k=k).assign(population=population.name))
    return pd.concat(singles, ignore_index=True), pd.concat(pairs, ignore_index=True)
