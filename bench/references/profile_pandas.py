"""Reading an export the way a source profile declares it, with pandas: reports, their
products, their free text and the accident types the profile's rules assign.

The same declarative profile (``warehouse/profiles/*.toml``) drives the project's DuckDB
ingest; here every step is a pandas operation as a competent user writes it today: strings are
Arrow-backed (``string[pyarrow]``, so ``str`` methods run in pyarrow.compute), the CSV is read
by pyarrow's reader, and the rules' regular expressions run in RE2 through
``pyarrow.compute.match_substring_regex`` rather than Python's ``re``.
"""
from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc

TEXT_JOIN = " | "


def _column(frame: pd.DataFrame, profile, logical: str) -> pd.Series | None:
    """The column for a logical name (its spellings matched case-insensitively), or None."""
    by_upper = {c.strip().upper(): c for c in frame.columns}
    for spelling in profile.spellings(logical):
        if spelling.strip().upper() in by_upper:
            return frame[by_upper[spelling.strip().upper()]]
    return None


def _dates_ok(values: pd.Series, formats: tuple[str, ...]) -> np.ndarray:
    ok = np.zeros(len(values), dtype=bool)
    for fmt in formats:
        parsed = pd.to_datetime(values, format=fmt, errors="coerce")
        ok |= parsed.notna().to_numpy(dtype=bool)
    return ok


def _read(path: Path, profile) -> pd.DataFrame:
    """Every column as Arrow-backed strings, empty fields as ""; pyarrow's multi-threaded CSV
    reader where the dialect is plain (double quotes, UTF-8), else pandas' C reader."""
    delimiter, quote = profile.dialect(path)
    if quote == '"' and profile.encoding.replace("-", "").lower() in ("utf8", "utf8sig"):
        return pd.read_csv(path, engine="pyarrow", dtype="string[pyarrow]", keep_default_na=False, sep=delimiter)
    return pd.read_csv(path, dtype="string[pyarrow]", keep_default_na=False, sep=delimiter, encoding=profile.encoding,
                       quoting=csv.QUOTE_NONE if quote == "" else csv.QUOTE_MINIMAL, quotechar=quote or '"')


def read_export(path, profile, codes: dict[str, int] | None = None) -> dict[str, pd.DataFrame]:
    """``reports`` (report_id, narrative), ``products`` (report_id, position, product_code,
    product_name) and ``types`` (report_id, accident_type) of one export.

    Rows without an id or with an unparseable date are dropped, and a repeated id is kept once
    (the first), as the warehouse does. ``codes`` maps upper-cased product labels to codes.
    """
    frame = _read(Path(path), profile)
    ids = _column(frame, profile, profile.id_column).str.strip()
    keep = (ids != "").to_numpy().copy()
    if profile.date_column:
        keep &= _dates_ok(_column(frame, profile, profile.date_column).str.strip(), profile.date_formats)
    frame, ids = frame[keep], ids[keep]
    first = ~ids.duplicated()
    frame, ids = frame[first.to_numpy()], ids[first]
    texts = [_column(frame, profile, c) for c in profile.text_columns]
    texts = [t for t in texts if t is not None]
    narrative = texts[0].str.strip() if texts else pd.Series("", index=frame.index)
    for more in texts[1:]:
        narrative = narrative.str.cat(more.str.strip(), sep=TEXT_JOIN)
    reports = pd.DataFrame({"report_id": ids.to_numpy(), "narrative": narrative.to_numpy()})
    products = _products(frame, ids, profile, codes)
    types = _types(frame, ids, narrative, profile)
    return {"reports": reports, "products": products, "types": types, "fields": _fields(frame, ids, profile)}


def _fields(frame, ids, profile) -> pd.DataFrame:
    """``report_id`` and the report fields populations filter on (DESIGN §1b): ``age_years``
    (0 < age <= 120; NEISS codes 201–223 are months), ``location`` and ``sex`` (the profile's
    value tables; "" and values they lack are null), as the warehouse reads them."""
    out = pd.DataFrame({"report_id": ids.to_numpy()})
    for name in ("age_years", "location", "sex"):
        out[name] = None
    for fm in profile.fields:
        column = _column(frame, profile, fm.column)
        if fm.field not in ("age_years", "location", "sex") or column is None:
            continue
        raw = column.str.strip().replace("", pd.NA)
        if fm.kind == "age":
            x = pd.to_numeric(raw, errors="coerce").to_numpy(dtype=float, na_value=np.nan)
            age = np.where((x > 0) & (x <= 120), x, np.nan)
            if fm.unit == "neiss":
                age = np.where((x >= 201) & (x <= 223), (x - 200) / 12, age)
            out[fm.field] = age
        elif fm.keys:
            meaning = raw.str.upper().map(dict(zip(fm.keys, fm.values)))
            out[fm.field] = meaning.replace("", pd.NA).to_numpy()
        else:
            out[fm.field] = raw.str.lower().to_numpy()
    return out


def _products(frame, ids, profile, codes) -> pd.DataFrame:
    parts = []
    absent = set(profile.product_absent)
    for position, (code_col, name_col) in enumerate(zip(profile.product_codes, profile.product_names), start=1):
        name = _column(frame, profile, name_col).str.strip() if name_col else None
        code = _column(frame, profile, code_col).str.strip() if code_col else None
        present = np.zeros(len(frame), dtype=bool)
        for series in (name, code):
            if series is not None:
                present |= ~series.str.upper().isin(absent).to_numpy()
        part = pd.DataFrame({"report_id": ids.to_numpy(), "position": position})
        part["product_name"] = name.to_numpy() if name is not None else None
        if code is not None:
            part["product_code"] = pd.to_numeric(code, errors="coerce").astype("Int64").to_numpy()
        elif codes is not None and name is not None:
            part["product_code"] = name.str.upper().map(codes).astype("Int64").to_numpy()
        else:
            part["product_code"] = pd.array([pd.NA] * len(part), dtype="Int64")
        parts.append(part[present])
    return pd.concat(parts, ignore_index=True)


def _types(frame, ids, narrative, profile) -> pd.DataFrame:
    """One row per (report, type) for which at least one of the profile's rules fires."""
    fired = {t: np.zeros(len(frame), dtype=bool) for t in profile.types}
    for rule in profile.rules:
        for logical in rule.columns:
            values = narrative if logical in profile.text_columns else _column(frame, profile, logical)
            if values is None:
                continue
            if rule.kind == "in":
                hit = values.str.strip().str.upper().isin(set(rule.values)).to_numpy()
            elif rule.kind == "keywords":
                text = values if rule.case_sensitive else values.str.upper()
                hit = np.zeros(len(frame), dtype=bool)
                for word in rule.values:
                    hit |= text.str.contains(word, regex=False).to_numpy()
            else:
                # RE2 through pyarrow.compute on the column's Arrow strings: the engine DuckDB runs
                # too (pandas' own ``str.contains`` falls back to Python's re for these patterns)
                inline = "" if rule.case_sensitive else "(?i)"
                text = pa.array(values)
                if rule.unless:
                    text = pc.replace_substring_regex(text, pattern=inline + rule.unless, replacement=" ")
                hit = pc.match_substring_regex(text, pattern=inline + rule.pattern)
                hit = hit.fill_null(False).to_numpy(zero_copy_only=False)
            fired[rule.type] |= hit
    rows = [pd.DataFrame({"report_id": ids.to_numpy()[hit], "accident_type": t}) for t, hit in fired.items()]
    return pd.concat(rows, ignore_index=True)


def report_objects(export: dict[str, pd.DataFrame], vocabulary_rows) -> pd.DataFrame:
    """One row per (report, object) by product code, product-name keyword or narrative keyword
    (keywords are case-insensitive substrings; of two product keywords found in one name where
    one contains the other, only the longer counts)."""
    vocab = pd.DataFrame(list(vocabulary_rows), columns=["object", "match", "value"])
    products, reports = export["products"], export["reports"]
    found = []
    by_code = vocab[vocab["match"] == "product_code"].assign(product_code=lambda v: v["value"].astype("int64"))
    coded = products.dropna(subset=["product_code"]).astype({"product_code": "int64"})
    found.append(coded.merge(by_code[["object", "product_code"]], on="product_code")[["report_id", "object"]])
    found.append(_by_name(products, vocab))
    text = reports["narrative"].str.lower()
    for obj, term in vocab.loc[vocab["match"] == "narrative_keyword", ["object", "value"]].itertuples(index=False):
        hits = reports.loc[text.str.contains(term.lower(), regex=False).to_numpy(), "report_id"]
        found.append(pd.DataFrame({"report_id": hits, "object": obj}))
    return pd.concat(found, ignore_index=True).drop_duplicates(ignore_index=True)


def _by_name(products: pd.DataFrame, vocab: pd.DataFrame) -> pd.DataFrame:
    """(report, object) pairs from product-name keywords, the most specific keyword winning."""
    names = pa.array(products["product_name"].dropna().unique(), type=pa.string())
    lowered = pc.utf8_lower(names)
    terms = vocab.loc[vocab["match"] == "product_keyword", ["object", "value"]].drop_duplicates()
    picks, objects, words = [], [], []
    for obj, term in terms.itertuples(index=False):   # one pyarrow scan per keyword, one frame at the end
        at = np.flatnonzero(pc.match_substring(lowered, term.lower()).to_numpy(zero_copy_only=False))
        picks.append(at)
        objects += [obj] * at.size
        words += [term.lower()] * at.size
    at = np.concatenate(picks) if picks else np.zeros(0, dtype=np.int64)
    found = pd.DataFrame({"product_name": pd.array(names.take(pa.array(at)), dtype="string[pyarrow]"),
                          "object": objects, "term": words}).drop_duplicates()
    pairs = found.merge(found[["product_name", "term"]], on="product_name", suffixes=("", "_other"))
    dominated = [len(other) > len(term) and term in other for term, other in zip(pairs["term"], pairs["term_other"])]
    beaten = pairs.loc[dominated, ["product_name", "object", "term"]].drop_duplicates()
    kept = found.merge(beaten, how="left", indicator=True).query("_merge == 'left_only'")
    name_objects = kept[["product_name", "object"]].drop_duplicates()
    return products.merge(name_objects, on="product_name")[["report_id", "object"]]


def code_table(path) -> dict[str, int]:
    """Upper-cased PROD labels → code from the official NEISS_FMT table, whose labels read
    ``"464 - KNIVES, NOT ELSEWHERE CLASSIFIED"`` (the first code wins where a label has two)."""
    table = pd.read_csv(path, dtype=str, keep_default_na=False)
    lower = {c.lower(): c for c in table.columns}
    fmt = table[lower.get("format name", table.columns[0])].str.strip().str.upper()
    rows = table[fmt.str.startswith("PROD")]
    label_col = next(c for c in table.columns if "label" in c.lower())
    start_col = next(c for c in table.columns if "start" in c.lower())
    mapping: dict[str, int] = {}
    for label, code in zip(rows[label_col], rows[start_col]):
        text = re.sub(r"^\s*\d+\s*-\s*", "", label).strip().upper()
        mapping.setdefault(text, int(float(code)))
    return mapping


