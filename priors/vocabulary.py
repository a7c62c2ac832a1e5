"""The vocabulary: which source products make which scene object (DESIGN §7).

A CSV ``object,match,value`` with ``match`` one of ``product_code`` (a source's product code),
``product_keyword`` (a case-insensitive substring of the product name, any language) or
``narrative_keyword`` (a case-insensitive substring of the free-text account).
"""
from __future__ import annotations

import csv
import hashlib
import io
from dataclasses import dataclass, replace
from pathlib import Path

import pyarrow as pa

from warehouse.errors import UserError

DEFAULT_PATH = Path(__file__).resolve().parent / "data" / "vocabulary.csv"
# Objects and entries for the hazards beyond cut, fire and fall (medicine, batteries, cleaning products,
# ...): joined to the default vocabulary only when a build's types name one of HAZARD_TYPES, so that
# the default build (cut, fire, fall) keeps its vocabulary, its version ids and its tables.
HAZARDS_PATH = DEFAULT_PATH.parent / "vocabulary_hazards.csv"
HAZARD_TYPES = ("tipover", "poisoning", "choking", "drowning", "shock")
MATCH_KINDS = ("product_code", "product_keyword", "narrative_keyword")
HEADER = ["object", "match", "value"]


@dataclass(frozen=True)
class Vocabulary:
    """A validated vocabulary: its source file, the file's sha256 and its rows."""

    path: Path
    sha256: str
    content: bytes
    rows: tuple[tuple[str, str, str], ...]
    parts: tuple[Path, ...] = ()      # the shipped files joined into it (default + hazards), if any

    @property
    def objects(self) -> list[str]:
        """The distinct object names, sorted."""
        return sorted({r[0] for r in self.rows})

    def table(self) -> pa.Table:
        """The rows as an Arrow table ``object, match, value`` (for DuckDB)."""
        cols = list(zip(*self.rows)) if self.rows else [(), (), ()]
        return pa.table({name: pa.array(list(col), pa.string()) for name, col in zip(HEADER, cols)})

    def objects_table(self) -> pa.Table:
        return pa.table({"object": pa.array(self.objects, pa.string())})


def read_csv_bytes(path: Path, what: str) -> bytes:
    """The bytes of a shipped-or-given CSV table (``what`` names it in messages: "Vocabulary", "Roles")."""
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise UserError(f"{what} file {path} does not exist.") from None
    except OSError as err:
        raise UserError(f"{what} file {path} cannot be read ({err.strerror}).") from None


def csv_records(content: bytes, path: Path, what: str, header: list[str]):
    """``(line_no, fields)`` of a UTF-8 CSV table after checking its header; blank lines skipped."""
    try:
        text = content.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise UserError(f"{what} file {path} is not UTF-8 text.") from None
    reader = csv.reader(io.StringIO(text, newline=""))
    first = next(reader, None)
    if first is None or [h.strip() for h in first] != header:
        raise UserError(f"{what} file {path} must start with the header '{','.join(header)}'.")
    for line_no, record in enumerate(reader, start=2):
        if record and any(f.strip() for f in record):
            yield line_no, record


def load_vocabulary(path: str | Path | None = None, types=None) -> Vocabulary:
    """Read and validate a vocabulary CSV (the default one when ``path`` is None; with ``types``
    naming one of :data:`HAZARD_TYPES`, the default joined with ``vocabulary_hazards.csv``: one
    content, one sha256, as if it were one file).

    Raises :class:`UserError` naming the file and line for any problem.
    """
    if path is None and types is not None and set(types) & set(HAZARD_TYPES):
        base, extra = (read_csv_bytes(p, "Vocabulary") for p in (DEFAULT_PATH, HAZARDS_PATH))
        parse_vocabulary(extra, HAZARDS_PATH)                     # its own lines named in any message
        body = extra.split(b"\n", 1)[1] if b"\n" in extra else b""
        joined = base if base.endswith(b"\n") else base + b"\n"
        vocab = parse_vocabulary(joined + body, HAZARDS_PATH)
        return replace(vocab, path=DEFAULT_PATH, parts=(DEFAULT_PATH, HAZARDS_PATH))
    path = Path(path) if path is not None else DEFAULT_PATH
    content = read_csv_bytes(path, "Vocabulary")
    return parse_vocabulary(content, path)


def parse_vocabulary(content: bytes, path: Path) -> Vocabulary:
    """Validate vocabulary bytes; ``path`` names the file in messages."""
    rows: list[tuple[str, str, str]] = []
    seen: dict[tuple[str, str, str], int] = {}
    for line_no, record in csv_records(content, path, "Vocabulary", HEADER):
        if len(record) != 3:
            raise UserError(f"Vocabulary file {path}, line {line_no}: expected 3 fields, found {len(record)}.")
        obj, match, value = (f.strip() for f in record)
        if not obj or not value:
            raise UserError(f"Vocabulary file {path}, line {line_no}: object and value must not be empty.")
        if match not in MATCH_KINDS:
            raise UserError(f"Vocabulary file {path}, line {line_no}: match '{match}' is not one of {', '.join(MATCH_KINDS)}.")
        if match == "product_code":
            if not value.lstrip("-").isdigit():
                raise UserError(f"Vocabulary file {path}, line {line_no}: product code '{value}' is not an integer.")
            value = str(int(value))
        key = (obj, match, value.lower() if match != "product_code" else value)
        if key in seen:
            raise UserError(f"Vocabulary file {path}, line {line_no} repeats line {seen[key]}.")
        seen[key] = line_no
        rows.append((obj, match, value))
    if not rows:
        raise UserError(f"Vocabulary file {path} has no entries.")
    return Vocabulary(path=path, sha256=hashlib.sha256(content).hexdigest(), content=content, rows=tuple(rows))


def read_class_names(path: str | Path) -> list[str]:
    """Scene class names, one per line (e.g. NYU's ``nyu894_names.txt``); blank lines skipped."""
    path = Path(path)
    try:
        return [line.strip() for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]
    except (OSError, UnicodeDecodeError) as err:
        raise UserError(f"Class-name file {path} cannot be read ({err}).") from None
