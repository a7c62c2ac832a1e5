"""Declarative source profiles (``warehouse/profiles/*.toml``): how one source's export is read.

A profile names the encoding, the dialect, the report id (or a stable row hash), the date, the
product columns, the free-text columns and the accident-type rules. Columns are referred to by a
*logical* name declared in ``[columns]`` (each accepting one or more header spellings, matched
case-insensitively); a name missing from ``[columns]`` is taken as a header itself.
"""
from __future__ import annotations

import difflib
import hashlib
import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

from warehouse.errors import UserError

PROFILE_DIR = Path(__file__).resolve().parent / "profiles"
RULE_KINDS = ("in", "pattern", "keywords")
# the schema: every key a profile's tables may hold (a misspelt key is refused, never silently unread)
TOP_KEYS = ("name", "source", "description", "encoding", "delimiter", "quote", "types", "columns", "optional",
            "report", "products", "rules", "fields")
REPORT_KEYS = ("id", "date", "date_formats", "text")
PRODUCT_KEYS = ("codes", "names", "absent")
RULE_KEYS = ("type", "name", "columns", "column", *RULE_KINDS, "unless", "case_sensitive")
FIELD_KEYS = ("column", "unit", "values")
NEAR = 0.4                      # difflib similarity from which a known key is suggested ("agee" → "age_years")


@dataclass(frozen=True)
class Rule:
    """One accident-type rule; the first rule (in file order) that fires for a type is recorded."""

    type: str
    name: str
    columns: tuple[str, ...]
    kind: str                       # "in" | "pattern" | "keywords"
    values: tuple[str, ...] = ()    # for "in" (compared upper-cased and trimmed) and "keywords"
    pattern: str | None = None      # RE2 regex for "pattern"
    unless: str | None = None       # RE2 regex: spans removed before ``pattern`` is tested
    case_sensitive: bool = False


# report fields (DESIGN §1b) and how each is read: "age" (years; unit "neiss" also reads 201–223 as
# months), "positive" (a number > 0), "integer" (a positive integer, kept as text), "category" (a
# value looked up, upper-cased and trimmed, in the profile's ``values``; without a table the trimmed,
# lower-cased text). A value mapped to "" means "unknown" and counts as missing, not invalid.
FIELD_KINDS = {"age_years": "age", "sex": "category", "location": "category", "disposition": "category",
               "weight": "positive", "stratum": "category", "psu": "integer"}
AGE_UNITS = ("years", "neiss")


@dataclass(frozen=True)
class FieldMap:
    """How one report field is read from one of the profile's logical columns."""

    field: str                       # a key of FIELD_KINDS
    column: str                      # logical column
    kind: str
    unit: str = "years"              # for age: "years" or "neiss"
    keys: tuple[str, ...] = ()       # for category: upper-cased raw values ...
    values: tuple[str, ...] = ()     # ... and what each means ("" = unknown)


@dataclass(frozen=True)
class Profile:
    name: str
    source: str
    path: Path
    description: str = ""
    encoding: str = "utf-8"
    delimiter: str = "auto"
    quote: str = "auto"
    types: tuple[str, ...] = ("cut", "fire", "fall")
    columns: dict[str, tuple[str, ...]] = field(default_factory=dict)
    optional: frozenset[str] = frozenset()
    id_column: str | None = None
    date_column: str | None = None
    date_formats: tuple[str, ...] = ()
    text_columns: tuple[str, ...] = ()
    product_codes: tuple[str | None, ...] = ()   # per position; None where that position has no code column
    product_names: tuple[str | None, ...] = ()   # per position; None where that position has no name column
    product_absent: tuple[str, ...] = ("",)
    rules: tuple[Rule, ...] = ()
    fields: tuple[FieldMap, ...] = ()            # report fields (age, sex, location, design, ...)
    sha256: str = ""                             # of the profile file's bytes (lineage)

    def spellings(self, logical: str) -> tuple[str, ...]:
        """Header spellings accepted for a logical column."""
        return self.columns.get(logical, (logical,))

    def used_columns(self) -> list[str]:
        """Every logical column the profile reads, in a stable order."""
        names: list[str] = []
        for name in (self.id_column, self.date_column, *self.text_columns, *self.product_codes,
                     *self.product_names, *(c for r in self.rules for c in r.columns),
                     *(f.column for f in self.fields)):
            if name and name not in names:
                names.append(name)
        return names

    def kept_rule_columns(self) -> list[str]:
        """The rule columns whose raw values the warehouse keeps (``report_rule_values``), so that
        ``ingest --reclassify`` can apply new rules without the file: every column a rule reads but
        the report's one text column, which ``reports.narrative`` holds."""
        narrative = self.text_columns[0] if len(self.text_columns) == 1 else None
        out: list[str] = []
        for rule in self.rules:
            out += [c for c in rule.columns if c != narrative and c not in out]
        return out

    def dialect(self, file: Path) -> tuple[str, str]:
        """(delimiter, quote) for a file; ``auto`` means tab and no quoting for .tsv, else comma and '"'."""
        tsv = file.suffix.lower() == ".tsv"
        delim = ("\t" if tsv else ",") if self.delimiter == "auto" else self.delimiter
        quote = ("" if tsv else '"') if self.quote == "auto" else self.quote
        return delim, quote


def shipped_profiles() -> list[str]:
    """Names of the profiles shipped with the package."""
    return sorted(p.stem for p in PROFILE_DIR.glob("*.toml"))


def load_profile(name_or_path: str | Path) -> Profile:
    """A shipped profile by name (``neiss``), or a profile file by path (``my.toml``)."""
    text = str(name_or_path)
    candidate = Path(text).expanduser()
    if text.endswith(".toml") or candidate.is_file():
        if not candidate.is_file():
            raise UserError(f"Profile file {text} does not exist.")
        path = candidate
    else:
        path = PROFILE_DIR / f"{text}.toml"
        if not path.is_file():
            raise UserError(f"Unknown profile '{text}'; shipped profiles are {', '.join(shipped_profiles())}, "
                            "or pass the path of a .toml file.")
    content = path.read_bytes()
    try:
        data = tomllib.loads(content.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise UserError(f"Profile file {path} is not valid TOML ({err}).") from None
    except RecursionError:
        raise UserError(f"Profile file {path} nests arrays or tables too deeply to read.") from None
    return replace(_parse(data, path), sha256=hashlib.sha256(content).hexdigest())


def _known(keys, allowed, where: str, path: Path) -> None:
    """Refuse the first key of ``keys`` that is not in ``allowed``, suggesting the nearest known one."""
    for key in keys:
        if key not in allowed:
            near = difflib.get_close_matches(str(key), allowed, n=1, cutoff=NEAR)
            hint = f"did you mean '{where}{near[0]}'?" if near else f"known: {', '.join(allowed)}"
            raise UserError(f"Profile {path}: unknown key '{where}{key}' ({hint}).")


def _table(data: dict, key: str, allowed, path: Path) -> dict:
    """``data[key]`` (a table, ``{}`` when absent) with its keys checked against ``allowed`` (None: any key)."""
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise UserError(f"Profile {path}: [{key}] must be a table.")
    if allowed is not None:
        _known(value, allowed, f"{key}.", path)
    return value


def _fields(raw, path: Path) -> tuple[FieldMap, ...]:
    """The ``[fields.<name>]`` tables: ``column`` (logical), ``unit`` (age), ``values`` (category)."""
    if not isinstance(raw, dict):
        raise UserError(f"Profile {path}: [fields] must be a table of [fields.<name>] tables.")
    out = []
    for name, spec in raw.items():
        where = f"fields.{name}"
        if name not in FIELD_KINDS:
            near = difflib.get_close_matches(name, FIELD_KINDS, n=1, cutoff=NEAR)
            hint = f"did you mean 'fields.{near[0]}'? " if near else ""
            raise UserError(f"Profile {path}: {where} is not a report field ({hint}known: {', '.join(FIELD_KINDS)}).")
        if isinstance(spec, str):
            spec = {"column": spec}
        if isinstance(spec, dict):
            _known(spec, FIELD_KEYS, f"{where}.", path)
        if not isinstance(spec, dict) or not isinstance(spec.get("column"), str):
            raise UserError(f"Profile {path}: {where} needs a 'column' (a logical column name).")
        kind = FIELD_KINDS[name]
        unit = spec.get("unit", "years")
        if kind == "age" and unit not in AGE_UNITS:
            raise UserError(f"Profile {path}: {where}.unit must be one of {', '.join(AGE_UNITS)}, not {unit!r}.")
        values = spec.get("values", {})
        if values and (kind != "category" or not isinstance(values, dict)
                       or not all(isinstance(v, str) for v in values.values())):
            raise UserError(f"Profile {path}: {where}.values must be a table of raw value = meaning (strings), "
                            "for sex, location, disposition or stratum only.")
        keys = tuple(str(k).strip().upper() for k in values)
        out.append(FieldMap(field=name, column=spec["column"], kind=kind, unit=unit, keys=keys,
                            values=tuple(v.strip() for v in values.values())))
    return tuple(out)


def _strings(value, where: str, path: Path) -> tuple[str, ...]:
    if isinstance(value, str):
        return (value,)
    if isinstance(value, list) and all(isinstance(v, str) for v in value):
        return tuple(value)
    raise UserError(f"Profile {path}: {where} must be a string or a list of strings.")


def _parse(data: dict, path: Path) -> Profile:
    def need(key, kind, where=data, label=None):
        value = where.get(key)
        if not isinstance(value, kind):
            raise UserError(f"Profile {path}: '{label or key}' is missing or not a {kind.__name__}.")
        return value

    _known(data, TOP_KEYS, "", path)
    name = data.get("name", path.stem)
    source = need("source", str)
    columns = {k: _strings(v, f"columns.{k}", path) for k, v in _table(data, "columns", None, path).items()}
    report = _table(data, "report", REPORT_KEYS, path)
    products = _table(data, "products", PRODUCT_KEYS, path)
    codes = list(_strings(products.get("codes", []), "products.codes", path))
    names = list(_strings(products.get("names", []), "products.names", path))
    if not codes and not names:
        raise UserError(f"Profile {path}: [products] needs 'codes' and/or 'names' (a list of columns).")
    positions = max(len(codes), len(names))
    codes += [None] * (positions - len(codes))
    names += [None] * (positions - len(names))
    types = _strings(data.get("types", ["cut", "fire", "fall"]), "types", path)
    if len(set(types)) != len(types) or not types:
        raise UserError(f"Profile {path}: 'types' must list distinct accident types.")
    rules = tuple(_rule(i, r, types, path) for i, r in enumerate(data.get("rules", []), 1))
    date_formats = _strings(report.get("date_formats", []), "report.date_formats", path)
    if report.get("date") and not date_formats:
        raise UserError(f"Profile {path}: report.date_formats is needed when report.date is set.")
    delimiter = data.get("delimiter", "auto")
    quote = data.get("quote", "auto")
    if delimiter != "auto" and len(delimiter) != 1:
        raise UserError(f"Profile {path}: delimiter must be one character or 'auto'.")
    if quote not in ("auto", "") and len(quote) != 1:
        raise UserError(f"Profile {path}: quote must be one character, '' (none) or 'auto'.")
    fields = _fields(data.get("fields", {}), path)
    encoding = data.get("encoding", "utf-8")
    try:
        "".encode(encoding)
    except LookupError:
        raise UserError(f"Profile {path}: unknown encoding '{encoding}'.") from None
    return Profile(
        name=str(name), source=source, path=path, description=data.get("description", ""),
        encoding=encoding, delimiter=delimiter, quote=quote, types=types, columns=columns,
        # a report field's column may be absent from a file (older exports): its field stays null
        optional=frozenset(_strings(data.get("optional", []), "optional", path)) | {f.column for f in fields},
        id_column=report.get("id"), date_column=report.get("date"), date_formats=date_formats,
        text_columns=_strings(report.get("text", []), "report.text", path),
        product_codes=tuple(codes), product_names=tuple(names),
        product_absent=tuple(v.strip().upper() for v in _strings(products.get("absent", [""]), "products.absent", path)),
        rules=rules, fields=fields,
    )


def _rule(index: int, raw: dict, types: tuple[str, ...], path: Path) -> Rule:
    where = f"rule {index}"
    if not isinstance(raw, dict):
        raise UserError(f"Profile {path}: {where} must be a table.")
    _known(raw, RULE_KEYS, f"rules[{index}].", path)
    kind = [k for k in RULE_KINDS if k in raw]
    if len(kind) != 1:
        raise UserError(f"Profile {path}: {where} needs exactly one of {', '.join(RULE_KINDS)}.")
    kind = kind[0]
    rtype = raw.get("type")
    if rtype not in types:
        raise UserError(f"Profile {path}: {where} has type {rtype!r}, which is not in types {list(types)}.")
    columns = _strings(raw.get("columns", raw.get("column", [])), f"{where} columns", path)
    if not columns:
        raise UserError(f"Profile {path}: {where} names no column.")
    case_sensitive = bool(raw.get("case_sensitive", False))
    values: tuple[str, ...] = ()
    pattern = unless = None
    if kind == "in":
        values = tuple(v.strip().upper() for v in _strings(raw["in"], f"{where} in", path))
    elif kind == "keywords":
        values = _strings(raw["keywords"], f"{where} keywords", path)
        if not case_sensitive:
            values = tuple(v.upper() for v in values)
    else:
        pattern = raw["pattern"]
        unless = raw.get("unless")
        for regex in (pattern, unless):
            if regex is not None:
                try:
                    re.compile(regex)
                except re.error as err:
                    raise UserError(f"Profile {path}: {where} has a bad regular expression ({err}).") from None
    name = raw.get("name") or f"{'+'.join(columns)} {kind} {list(values) if values else pattern}"
    return Rule(type=rtype, name=name, columns=columns, kind=kind, values=values,
                pattern=pattern, unless=unless, case_sensitive=case_sensitive)
