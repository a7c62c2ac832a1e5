"""Load export files into the warehouse: one batch (and one transaction) per file.

Every data record is accounted for: ``rows_read = rows_loaded + rows_rejected + rows_duplicate``.
DuckDB does the heavy lifting (read_csv into a staging table, checks, normalisation and the
accident-type rules in ``sql/ingest/*.sql``); Python only hashes, transcodes and finds where
records start, in bounded memory, the hashing and the record scan in threads beside DuckDB's
statements.
"""
from __future__ import annotations

import codecs
import os
import re
import shutil
import tempfile
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator

import duckdb
import numpy as np
import pyarrow as pa

from warehouse import faults
from warehouse.db import SCRATCH_SUFFIX, attached_path, connect, cursor, lock_timeout_s, scratch, transaction, write_lock
from warehouse.errors import UserError
from warehouse.files import (RecordTooLong, read_header, read_records, scan_records, sha256_file, stage_copy, transcode,
                             xlsx_to_csv)
from warehouse.profiles import FIELD_KINDS, PROFILE_DIR, FieldMap, Profile, Rule, load_profile, shipped_profiles
from warehouse.sqlfiles import ident, read_sql, render
from warehouse.synthetic import is_marked

MEMORY_LIMIT = os.environ.get("HOMERISK_DUCKDB_MEMORY", "512MB")
MAX_RECORD_BYTES = 16 << 20           # a record (a long narrative) may take up to 16 MiB; see _records_scanned
MISFIT_SHARE = 0.1                     # see _refuse_misfit: a stray bad value does not hide a wrong profile
SCREEN_SAMPLE, RARE_SHARE = 2048, 0.05  # see _rare: which types' screens share one more screen
CODE_TABLE_COLUMNS = ("Format name", "Starting value for format", "Format value label")


@dataclass(frozen=True)
class Prepared:
    """A file made readable by DuckDB: UTF-8 CSV, its dialect and header."""

    csv: Path
    delimiter: str
    quote: str
    header: list[str]
    check_utf8: bool = False          # not decoded yet: the record scan checks the encoding


def ingest_files(db_path, files: Iterable, profile, *, codes=None,
                 progress: Callable[[int], None] | None = None, lock_timeout: float | None = None) -> list[dict]:
    """Load ``files`` with ``profile`` (a name, a path or a :class:`Profile`) into ``db_path``.

    ``codes`` is the official NEISS_FMT table (CSV) used to recover product codes from labels.
    ``progress(1)`` is called after each file. Returns one summary dict per file (see
    docs/architecture.md). A bad file raises :class:`UserError` and leaves its batch unwritten;
    files before it stay loaded.
    """
    prof = profile if isinstance(profile, Profile) else load_profile(profile)
    paths = [Path(f) for f in files]
    if not paths:
        raise UserError("No file to ingest was given.")
    for path in paths:
        _check_readable(path)
    codes_path = Path(codes) if codes else None
    if codes_path is not None and not codes_path.is_file():
        raise UserError(f"Code table {codes_path} does not exist.")
    results: list[dict] = []
    db_path = Path(db_path)
    with write_lock(db_path, lock_timeout):
        created = not db_path.exists()
        # each file is copied into a staging folder beside the warehouse while it is hashed, and the copy
        # is what is read: what is loaded is what was hashed (a killed ingest's folder: flows.hygiene)
        db_path.parent.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=f".{db_path.name}{SCRATCH_SUFFIX}staged-", dir=db_path.parent))
        copies = [staging / str(i) / path.name for i in range(len(paths))]
        try:
            with _beside(stage_copy, paths[0], copies[0]) as hashed:      # the first file is staged while DuckDB opens
                con = connect(db_path, memory_limit=MEMORY_LIMIT,      # a reader (a build) finishes first
                              wait=lock_timeout_s() if lock_timeout is None else lock_timeout)
            try:
                _load_code_table(con, codes_path)
                for i, path in enumerate(paths):
                    sha = hashed.result()
                    with (_beside(stage_copy, paths[i + 1], copies[i + 1]) if i + 1 < len(paths)
                          else nullcontext()) as hashed:                  # the next file is staged meanwhile
                        results.append(_ingest_one(con, path, copies[i], prof, sha))
                    copies[i].unlink()
                    if progress:
                        progress(1)
            except BaseException:
                con.close()
                if created and not results:      # refused before anything was loaded: leave no warehouse behind
                    for leftover in (db_path, db_path.with_name(db_path.name + ".wal")):
                        leftover.unlink(missing_ok=True)
                raise
            con.close()
        finally:
            shutil.rmtree(staging, ignore_errors=True)
    return results


@contextmanager
def _beside(func: Callable, *args) -> Iterator[Future]:
    """Run ``func(*args, stop=event)`` in a thread of its own while the block runs (hashlib, file
    reads, NumPy and DuckDB release the GIL); yields its Future. When the block raises (an error,
    Ctrl-C), ``stop`` is set, so that ``func`` ends at its next chunk (``warehouse.files.Stopped``);
    the thread is joined before the block is left either way."""
    stop = threading.Event()
    pool = ThreadPoolExecutor(1, thread_name_prefix="homerisk-ingest")
    try:
        yield pool.submit(func, *args, stop=stop)
    except BaseException:
        stop.set()
        raise
    finally:
        pool.shutdown(wait=True)


def _check_readable(path: Path) -> None:
    if not path.exists():
        raise UserError(f"File {path} does not exist.")
    if not path.is_file():
        raise UserError(f"{path} is not a file.")
    if path.stat().st_size == 0:
        raise UserError(f"File {path} is empty.")


def _load_code_table(con: duckdb.DuckDBPyConnection, path: Path | None) -> None:
    if path is None:
        con.execute(read_sql("ingest/product_codes_empty.sql"))
        return
    try:
        con.execute(read_sql("ingest/product_codes.sql"), {"path": str(path)})
    except duckdb.BinderException as err:  # a column is missing: say which (the file is read again, only then)
        _refuse_code_table(con, path, err)
    except duckdb.Error as err:
        raise UserError(f"Code table {path} cannot be read ({str(err).splitlines()[0]}).") from None
    if not con.execute("select exists (from product_codes)").fetchone()[0]:
        raise UserError(f"Code table {path} has no PROD (product) entries.")


def _refuse_code_table(con: duckdb.DuckDBPyConnection, path: Path, err: duckdb.Error) -> None:
    """The one sentence for a code table that product_codes.sql could not bind: the official
    columns it lacks, else the error."""
    try:
        names = [r[0] for r in con.execute(read_sql("ingest/describe_csv.sql"), {"path": str(path)}).fetchall()]
    except duckdb.Error as described:
        raise UserError(f"Code table {path} cannot be read as CSV ({str(described).splitlines()[0]}).") from None
    missing = [c for c in CODE_TABLE_COLUMNS if c not in names]
    if missing:
        raise UserError(f"Code table {path} lacks the column(s) {', '.join(missing)} of the official NEISS_FMT "
                        "table.") from None
    raise UserError(f"Code table {path} cannot be read ({str(err).splitlines()[0]}).") from None


def _prepare(path: Path, prof: Profile, workdir: Path) -> Prepared:
    """Make ``path`` a UTF-8 CSV that DuckDB can read; check its encoding on the way."""
    if path.suffix.lower() in (".xlsx", ".xlsm"):
        out = workdir / "sheet.csv"
        xlsx_to_csv(path, out)
        delimiter, quote = ",", '"'
    else:
        delimiter, quote = prof.dialect(path)
        if codec_name(prof.encoding) in ("utf-8", "utf-8-sig"):
            return Prepared(path, delimiter, quote, _header(path, delimiter, quote), check_utf8=True)
        out = workdir / "utf8.csv"
        transcode(path, prof.encoding, out)
    return Prepared(out, delimiter, quote, _header(out, delimiter, quote))


def _header(path: Path, delimiter: str, quote: str) -> list[str]:
    try:
        return read_header(path, delimiter, quote)
    except UnicodeDecodeError as err:
        raise UserError(f"File {path} is not valid utf-8 in its header (byte {err.start}); "
                        "check the profile's encoding.") from None


def codec_name(encoding: str) -> str:
    return codecs.lookup(encoding).name


def _resolve_columns(path: Path, prof: Profile, header: list[str]) -> dict[str, str | None]:
    """logical column -> header in the file (None for an absent optional column)."""
    by_key = {h.casefold(): h for h in header}
    resolved, missing = {}, []
    for logical in prof.used_columns():
        found = next((by_key[s.casefold()] for s in prof.spellings(logical) if s.casefold() in by_key), None)
        if found is None and logical not in prof.optional:
            missing.append(" or ".join(repr(s) for s in prof.spellings(logical)))
        resolved[logical] = found
    if missing:
        shown = ", ".join(header[:12]) + (", ..." if len(header) > 12 else "")
        raise UserError(f"File {path} lacks the column(s) {'; '.join(missing)} that profile '{prof.name}' needs "
                        f"(its header has: {shown}).")
    return resolved


def _refuse_repeated_columns(path: Path, prof: Profile, header: list[str]) -> None:
    """A header in which a spelling that the profile reads appears twice is ambiguous: refuse it."""
    counts: dict[str, int] = {}
    for name in header:
        counts[name.strip().casefold()] = counts.get(name.strip().casefold(), 0) + 1
    for logical in prof.used_columns():
        for spelling in prof.spellings(logical):
            n = counts.get(spelling.casefold(), 0)
            if n > 1:
                raise UserError(f"File {path} has the column {spelling!r} {n} times in its header, so it is ambiguous "
                                f"which one profile '{_profile_label(prof)}' should read as {logical}; nothing was loaded.")


def _unchanged(path: Path, summary: dict, stop: threading.Event | None = None) -> bool:
    """Whether the file is still what was hashed before it was read."""
    try:
        return path.stat().st_size == summary["bytes"] and sha256_file(path, stop) == summary["sha256"]
    except OSError:
        return False


def _refuse_changed(path: Path, unchanged: Future) -> None:
    """``unchanged`` (a :func:`_unchanged` started after the last read) must hold: a file being
    written is refused."""
    if not unchanged.result():
        raise UserError(f"File {path} changed while it was being ingested (it is still being written?); "
                        "nothing was loaded: ingest it again once it is complete.")


def _unique_header(header: list[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for i, name in enumerate(header):
        name = name or f"column{i + 1}"
        key = name.casefold()
        if key in seen:
            seen[key] += 1
            name = f"{name}_{seen[key]}"
        else:
            seen[key] = 1
        out.append(name)
    return out


def _fields(prof: Profile) -> list[str]:
    """The logical columns kept for each record, in order (positions in ``fields`` are 1-based)."""
    return prof.used_columns()


def _later_fields(prof: Profile) -> list[str]:
    """The logical columns that statements after classify.sql read (text, rule and report-field
    columns): only these are kept in ``classified``; the id, the date and the products are read
    once, by classify.sql itself, unless a later statement reads them too."""
    later = {*prof.text_columns, *(c for r in prof.rules for c in r.columns), *(f.column for f in prof.fields)}
    return [c for c in _fields(prof) if c in later]


def _column(fields: list[str], name: str | None) -> str:
    """The staged column of logical column ``name`` (``"f<position>"`` in ``fields``, 1-based), or a
    null text for none: one column per kept field, so a statement reads only the fields it uses."""
    return ident(f"f{fields.index(name) + 1}") if name else "null::varchar"


def _product_values(fields: list[str], names) -> str:
    """classify.sql's list of one product column per position: trimmed, null when empty or a value
    that means "no product" ($absent); one scalar expression per position (no per-row lambda). A
    profile with no such column at all gives an empty list (every position reads null from it)."""
    if not any(names):
        return "[]::varchar[]"
    values = [f"case when list_contains($absent, upper(trim({c}))) then null else trim({c}) end"
              for c in (_column(fields, n) for n in names)]
    return "[" + ", ".join(values) + "]::varchar[]"


def _bad_code(names) -> str:
    """classify.sql's first product code (in position order) that is not a number, over its list
    ``codes``: one scalar test per position with a code column (no per-row lambda), null for none."""
    tests = [f"case when try_cast(codes[{i}] as integer) is null then codes[{i}] end"
             for i, name in enumerate(names, 1) if name]
    return f"coalesce({', '.join(tests)})" if tests else "null::varchar"


def _rule_text(fields: list[str], names) -> str:
    """A rule's text: its one staged column itself, or its columns joined by newlines (nulls left
    out; ``array_to_string`` of a one-column list is that column, null included, so the shortcut
    gives the same value without building a list per row)."""
    columns = [_column(fields, n) for n in names]
    if len(columns) == 1:
        return columns[0]
    return "array_to_string([" + ", ".join(columns) + "]::varchar[], chr(10))"


def _fragments(prof: Profile, cols: dict[str, str | None], header: list[str]) -> dict[str, str]:
    """Identifier fragments for classify.sql's read of the file (quoted column names only, never values)."""
    def col(logical: str | None) -> str:
        name = cols.get(logical) if logical else None
        return ident(name) if name else "null"

    if prof.id_column and cols.get(prof.id_column):
        id_expr = col(prof.id_column)
    else:                                  # a stable hash of the whole row
        fields = ", ".join(f"coalesce({ident(h)}, '')" for h in header)
        id_expr = f"'h' || left(sha256(concat_ws(chr(31), {fields})), 32)"
    return {
        "id_expr": id_expr,
        "date_expr": col(prof.date_column),
        "field_columns_csv": ", ".join(f"{col(c)}::varchar as {_column(_fields(prof), c)}" for c in _fields(prof)),
    }


def _profile_label(prof: Profile) -> str:
    return prof.name if prof.path.parent == PROFILE_DIR else str(prof.path)


def _ingest_one(con: duckdb.DuckDBPyConnection, path: Path, staged: Path, prof: Profile, sha: str) -> dict:
    """Load ``path`` from ``staged``, its copy whose bytes hashed to ``sha``; messages name ``path``."""
    try:
        return _ingest_staged(con, path, staged, prof, sha)
    except UserError as err:
        if str(staged) not in str(err):
            raise
        raise UserError(str(err).replace(str(staged), str(path))) from None


def _ingest_staged(con: duckdb.DuckDBPyConnection, path: Path, staged: Path, prof: Profile, sha: str) -> dict:
    summary = {"file": str(path), "sha256": sha, "bytes": staged.stat().st_size, "source": prof.source,
               "profile": _profile_label(prof)}
    earlier = con.execute(read_sql("ingest/batch_by_sha.sql"), {"sha256": sha}).fetchone()
    if earlier:                            # one batch per file content: see docs/warehouse.md, "Re-ingesting"
        batch_id, loaded_at, earlier_profile, synthetic = earlier
        message = f"already loaded as batch {batch_id} at {loaded_at:%Y-%m-%d %H:%M:%S}"
        if earlier_profile != summary["profile"]:
            message += (f" with profile '{earlier_profile}'; to load it with '{summary['profile']}' instead, "
                        f"drop that batch first (homerisk ingest --drop-batch {batch_id})")
        return {**summary, "rows_read": 0, "rows_loaded": 0, "rows_rejected": 0, "rows_duplicate": 0,
                "products_without_code": 0, "skipped": True, "batch_id": batch_id, "synthetic": synthetic,
                "message": message + "; nothing loaded"}
    with tempfile.TemporaryDirectory(prefix="homerisk-ingest-") as tmp:
        prepared = _prepare(staged, prof, Path(tmp))
        if not prepared.header:
            raise UserError(f"File {path} is empty (no header line).")
        _refuse_repeated_columns(path, prof, prepared.header)
        summary["synthetic"] = is_marked(prepared.header)
        header = _unique_header(prepared.header)
        cols = _resolve_columns(path, prof, header)
        with scratch(con):
            try:
                counts = _load(con, path, prof, prepared, header, cols, summary)
            finally:
                con.execute(read_sql("ingest/drop_temp.sql"))
    return counts


def _scan(con: duckdb.DuckDBPyConnection, prepared: Prepared, stop: threading.Event | None = None) -> int:
    """The record scan into ``record_lines`` (a scratch table), through a cursor of its own, so
    that it can run beside a statement of ``con``; returns the number of data records."""
    cur = cursor(con)
    try:
        cur.execute(read_sql("ingest/record_lines.sql"))
        seen = [0]

        def sink(offsets, lines):
            n = len(offsets)
            chunk = pa.table({"idx": np.arange(seen[0], seen[0] + n, dtype=np.int64), "byte_pos": offsets,
                              "line_no": lines})
            cur.register("record_chunk", chunk)
            cur.execute(read_sql("ingest/add_record_lines.sql"))
            cur.unregister("record_chunk")
            seen[0] += n

        return scan_records(prepared.csv, prepared.quote, sink, check_utf8=prepared.check_utf8, stop=stop,
                            max_record_bytes=MAX_RECORD_BYTES, past_limit=con.interrupt)
    finally:
        cur.close()


def _stage_and_classify(con, path: Path, prof: Profile, prepared: Prepared, header: list[str],
                        cols: dict[str, str | None]) -> list[str]:
    """Read and check the file's records into the scratch table ``classified`` in one statement
    (no duplicate check yet; their lines in ``good_lines``), with the record scan beside it in a
    thread (DuckDB's reader leaves a core part idle; the scan's error, e.g. bad UTF-8, comes
    first and interrupts the read); returns the logical columns kept per record (``fields``)."""
    date_required = bool(prof.date_column and cols.get(prof.date_column) and prof.date_column not in prof.optional)
    fields = _fields(prof)
    _check_date_formats(con, prof)         # before the read: a bad format is the profile's fault, not the file's
    failure = None
    with _beside(_scan, con, prepared) as scanned:
        scanned.add_done_callback(lambda done: done.exception() is not None and con.interrupt())
        try:
            con.execute(render("ingest/classify.sql", **_fragments(prof, cols, header),
                               codes=_product_values(fields, prof.product_codes),
                               bad_code=_bad_code(prof.product_codes),
                               names=_product_values(fields, prof.product_names),
                               field_columns=", ".join(f"r.{_column(fields, c)}" for c in _later_fields(prof))), {
                "path": str(prepared.csv), "columns": {h: "VARCHAR" for h in header},
                "delim": prepared.delimiter, "quote": prepared.quote,
                "date_formats": list(prof.date_formats or ("%Y-%m-%d",)),
                "date_required": date_required, "absent": list(prof.product_absent),
                "max_line_size": MAX_RECORD_BYTES + 2, "buffer_size": 2 * (MAX_RECORD_BYTES + 2),
            })
        except duckdb.Error as err:
            failure = err
        records = _records_scanned(path, scanned)
    if isinstance(failure, duckdb.IOException):   # reading the file, or writing the scratch catalog
        raise UserError(f"File {path} could not be read and staged ({str(failure).splitlines()[0]}); check that it "
                        f"is readable and that the disk of {attached_path(con).parent} has room.") from None
    if failure is not None:
        raise UserError(f"File {path} cannot be read as delimited text ({str(failure).splitlines()[0]}).") from None
    if records == 0:
        raise UserError(f"File {path} has a header but no data rows.")
    _align_reject_positions(con, prepared.csv)
    for name in ("rejected_records", "good_lines"):
        con.execute(read_sql(f"ingest/{name}.sql"))
    return fields


def _records_scanned(path: Path, scanned: Future) -> int:
    """The scan's count of data records; a record over the limit refuses the file. Such a record is
    no record defect to quarantine: an export's records are a few KiB, DuckDB's reader misplaces and
    misnames one past 2 GiB (line 11, "broken quoting", for a 2 GiB line 12), and a quote never
    closed makes the rest of the file one record."""
    try:
        return scanned.result()
    except RecordTooLong as err:
        raise UserError(f"File {path}: line {err.line} is {err.length:,} bytes long; records are limited to "
                        f"{_size(MAX_RECORD_BYTES)} (is a quote left open?).") from None


def _size(n: int) -> str:
    return f"{n >> 20} MiB" if n % (1 << 20) == 0 else f"{n:,} bytes"


def _align_reject_positions(con, csv: Path) -> None:
    """Move the reader errors' line positions past any line breaks they sit on (blank lines before
    the record: see ``align_rejects.sql``); a record never starts with a line break."""
    original = con.execute("select distinct line_byte_position from csv_rejects "
                           "where line_byte_position is not null").fetchnumpy()["line_byte_position"]
    if original.size == 0:
        return
    data = np.memmap(csv, dtype=np.uint8, mode="r")
    aligned = original.astype(np.int64)
    while True:
        inside = aligned < data.size
        at_break = np.zeros(aligned.size, dtype=bool)
        at_break[inside] = np.isin(data[aligned[inside]], (10, 13))
        if not at_break.any():
            break
        aligned[at_break] += 1
    moved = aligned != original
    if moved.any():
        con.register("reject_positions", pa.table({"original": original[moved], "aligned": aligned[moved]}))
        try:
            con.execute(read_sql("ingest/align_rejects.sql"))
        finally:
            con.unregister("reject_positions")


def _load(con, path: Path, prof: Profile, prepared: Prepared, header: list[str],
          cols: dict[str, str | None], summary: dict) -> dict:
    fields = _stage_and_classify(con, path, prof, prepared, header, cols)
    con.execute(read_sql("ingest/classify_duplicates.sql"), {"source": prof.source})
    rows_read, loaded, rejected, duplicate, scanned = con.execute(read_sql("ingest/counts.sql")).fetchone()
    _refuse_misfit(con, path, prof, rows_read, rejected)
    _checked_raw(con, prepared)
    # The last read is done: what is loaded must be what was hashed. The file is hashed again in a
    # thread of its own while the first inserts run (hashlib and DuckDB release the GIL; the insert
    # into reports compresses on one core), and checked before the commit.
    with _beside(_unchanged, path, summary) as unchanged, transaction(con):
        batch_id = con.execute(read_sql("ingest/insert_batch.sql"), {
            "source": prof.source, "profile": summary["profile"], "file": summary["file"], "sha256": summary["sha256"],
            "bytes": summary["bytes"], "rows_read": rows_read, "rows_loaded": loaded, "rows_rejected": rejected,
            "rows_duplicate": duplicate, "profile_sha256": prof.sha256 or None,
            "synthetic": summary["synthetic"],
        }).fetchone()[0]
        fs = field_sql(prof, fields, cols)
        _insert_reports(con, prof, fields, batch_id, fs)
        field_counts = _count_fields(con, fs, batch_id)
        con.execute(read_sql("ingest/insert_products.sql"), {"source": prof.source})
        _insert_types(con, prof, fields)
        insert_rule_values(con, prof, fields, batch_id)
        con.execute(read_sql("ingest/quarantine.sql"), {"batch_id": batch_id, "file": summary["file"]})
        without_code = con.execute(read_sql("ingest/products_without_code.sql"), {"batch_id": batch_id}).fetchone()[0]
        con.execute(read_sql("ingest/set_products_without_code.sql"), {"n": without_code, "batch_id": batch_id})
        _refuse_changed(path, unchanged)
        faults.reached("ingest:commit")
    faults.reached("ingest:committed")
    return {**summary, "batch_id": batch_id, "rows_read": rows_read, "rows_loaded": loaded, "rows_rejected": rejected,
            "rows_duplicate": duplicate, "products_without_code": without_code, "skipped": False,
            "line_numbers_exact": scanned == rows_read, "fields": field_counts,
            "invalid_values": sum(f["invalid"] for f in field_counts.values())}


def _check_date_formats(con: duckdb.DuckDBPyConnection, prof: Profile) -> None:
    """Each of the profile's date formats must be one that DuckDB's strptime understands."""
    for fmt in prof.date_formats:
        try:
            con.execute("select try_strptime('2000-01-01', $fmt)", {"fmt": fmt}).fetchall()
        except duckdb.Error as err:
            raise UserError(f"Profile '{_profile_label(prof)}': date format {fmt!r} is not a strptime format "
                            f"({str(err).splitlines()[0]}); nothing was loaded.") from None


def _refuse_misfit(con: duckdb.DuckDBPyConnection, path: Path, prof: Profile, rows_read: int, rejected: int) -> None:
    """Refuse a batch that does not fit its profile, before anything is written.

    Misfits: every data record rejected; a profile with product codes where at most
    ``MISFIT_SHARE`` of the codes present are numbers (decoded labels read as codes); a profile with
    product names only where all but ``MISFIT_SHARE`` of the names are numbers (codes read as labels). Nothing is recorded, so the right profile can load it next.
    """
    codes_present, codes_numeric, names_present, names_numeric = \
        con.execute(read_sql("ingest/product_fit.sql")).fetchone()
    if rows_read and rejected == rows_read:
        kind, n, example = con.execute(read_sql("ingest/top_rejection.sql")).fetchone()
        rows = "its only data row was" if rows_read == 1 else f"all {rows_read:,} data rows were"
        problem = f"{rows} rejected ({n:,} for {kind}" + (f", e.g. {example})" if example != kind else ")")
    elif codes_present and codes_numeric <= MISFIT_SHARE * codes_present:
        problem = (f"{codes_present - codes_numeric:,} of its {codes_present:,} product codes are not numbers "
                   "(are they decoded labels?)")
    elif names_present and names_numeric >= (1 - MISFIT_SHARE) * names_present:
        problem = (f"{names_numeric:,} of its {names_present:,} product names are numbers "
                   "(are they numeric codes?)")
    else:
        return
    raise UserError(f"File {path} does not fit profile '{_profile_label(prof)}': {problem}; "
                    f"nothing was loaded, {_other_profiles_hint(prof)}.")


def _other_profiles_hint(prof: Profile) -> str:
    """Suggest the shipped profiles of the same source that read products the other way."""
    style = (any(prof.product_codes), any(prof.product_names))
    others = []
    for name in shipped_profiles():
        other = load_profile(name)
        if name != prof.name and other.source == prof.source and (any(other.product_codes),
                                                                   any(other.product_names)) != style:
            others.append(f"--profile {name}")
    if others:
        return "try " + " or ".join(others)
    return "check the profile (or pass your own with --profile my.toml)"


def _checked_raw(con: duckdb.DuckDBPyConnection, prepared: Prepared) -> None:
    """checked_raw(rec, raw): the raw text of the records that the checks refused, read from the file."""
    rows = con.execute(read_sql("ingest/rejected_offsets.sql")).fetchall()
    raws = read_records(prepared.csv, [r[1] for r in rows], prepared.quote)
    con.register("checked_raw_rows", pa.table({"rec": pa.array([r[0] for r in rows], pa.int64()),
                                               "raw": pa.array(raws, pa.string())}))
    con.execute(read_sql("ingest/checked_raw.sql"))
    con.unregister("checked_raw_rows")


@dataclass(frozen=True)
class FieldSQL:
    """The profile's mapped report fields as SQL over ``classified`` (values bound in ``params``)."""

    mapped: tuple[FieldMap, ...]
    params: dict
    values: dict[str, str]        # field -> value expression
    unknown: dict[str, str]       # field -> "the text means unknown" expression
    raw: dict[str, str]           # field -> trimmed text expression (null when empty)


def field_sql(prof: Profile, fields: list[str], cols: dict[str, str | None]) -> FieldSQL:
    """SQL for the profile's fields whose column the file has (``field_<kind>.sql`` fragments); a
    field whose column is absent stays null and is not tallied."""
    mapped = tuple(f for f in prof.fields if cols.get(f.column))
    params: dict = {}
    values, unknown, raw = {}, {}, {}
    for n, fm in enumerate(mapped, 1):
        text = f"nullif(trim({_column(fields, fm.column)}), '')"
        if fm.kind == "age":
            params[f"neiss_{n}"] = fm.unit == "neiss"
        elif fm.kind == "category":
            params[f"keyed_{n}"] = bool(fm.keys)
            params[f"keys_{n}"], params[f"values_{n}"] = list(fm.keys) or [""], list(fm.values) or [""]
        raw[fm.field] = text
        values[fm.field] = _sql_body(read_sql(f"ingest/field_{fm.kind}.sql")).format(n=n, raw=text)
        unknown[fm.field] = _sql_body(read_sql(f"ingest/field_{fm.kind}_unknown.sql")).format(n=n, raw=text)
    return FieldSQL(mapped, params, values, unknown, raw)


def tally_fields(con: duckdb.DuckDBPyConnection, fs: FieldSQL, present: dict[str, int], loaded: int) -> dict[str, dict]:
    """``{field: {present, missing, invalid, example}}``: ``present`` (values stored per field) and
    ``loaded`` come from the caller; one scan of the new records counts the missing ones
    (``field_counts.sql``), and only fields with invalid values get a second look for an example."""
    if not fs.mapped:
        return {}
    query = render("ingest/field_counts.sql", counts=", ".join(
        f"count(*) filter (where {fs.raw[fm.field]} is null or ({fs.unknown[fm.field]}))" for fm in fs.mapped))
    missing = con.execute(query, bound(query, fs.params)).fetchone()
    out = {}
    for fm, m in zip(fs.mapped, missing):
        invalid = loaded - present[fm.field] - m
        example = None
        if invalid:
            raw = fs.raw[fm.field]
            query = render("ingest/field_counts.sql", counts=(
                f"min({raw}) filter (where {raw} is not null and not ({fs.unknown[fm.field]}) "
                f"and ({fs.values[fm.field]}) is null)"))
            example = con.execute(query, bound(query, fs.params)).fetchone()[0]
        out[fm.field] = {"present": present[fm.field], "missing": m, "invalid": invalid, "example": example}
    return out


def bound(query: str, params: dict) -> dict:
    """The parameters a statement uses (DuckDB refuses named parameters a statement lacks)."""
    return {k: v for k, v in params.items() if re.search(rf"\${re.escape(k)}\b", query)}


def present_fields(con: duckdb.DuckDBPyConnection, batch_id: int) -> tuple[dict[str, int], int]:
    """Non-null values per report field among the batch's stored reports, and their number."""
    row = con.execute(read_sql("ingest/present_fields.sql"), {"batch_id": batch_id}).fetchone()
    return dict(zip(FIELD_KINDS, row[:-1])), row[-1]


def record_fields(con: duckdb.DuckDBPyConnection, tallies: dict[str, dict], batch_id: int) -> None:
    """The batch's batch_fields rows, in one statement."""
    if not tallies:
        return
    columns = {name: [t[name] for t in tallies.values()] for name in ("present", "missing", "invalid", "example")}
    con.execute(read_sql("ingest/insert_batch_field.sql"), {"batch_id": batch_id, "field": list(tallies), **columns})


def _count_fields(con: duckdb.DuckDBPyConnection, fs: FieldSQL, batch_id: int) -> dict[str, dict]:
    """Tally the batch's fields and record them in batch_fields."""
    tallies = tally_fields(con, fs, *present_fields(con, batch_id))
    record_fields(con, tallies, batch_id)
    return tallies


def _insert_reports(con: duckdb.DuckDBPyConnection, prof: Profile, fields: list[str], batch_id: int,
                    fs: FieldSQL | None = None) -> None:
    """reports for the batch's new reports (``insert_reports.sql``); the text columns are read by name;
    the report fields of ``fs`` are read inline (no join)."""
    params: dict = {"source": prof.source, "batch_id": batch_id, **(fs.params if fs else {})}
    parts = []
    for name in prof.text_columns:
        parts.append(f"nullif(trim({_column(fields, name)}), '')")
    narrative = f"concat_ws(' | ', {', '.join(parts)})" if parts else "null::varchar"
    mapped = fs.mapped if fs else ()
    field_columns = "".join(f", {ident(fm.field)}" for fm in mapped)
    field_values = "".join(f", {fs.values[fm.field]}" for fm in mapped)
    con.execute(read_sql("ingest/insert_reports.sql").format(
        narrative_expr=narrative, field_columns=field_columns, field_values=field_values), params)


def _insert_types(con: duckdb.DuckDBPyConnection, prof: Profile, fields: list[str]) -> None:
    """report_types for the batch's new reports: all rules in one statement (``insert_types.sql``).

    Per type, a CASE tries its rules in profile order and yields the first that fires; the SQL
    structure comes from the rule fragments, every value (type, rule name, columns, values,
    regexes) is a bound parameter. A type with several regexes is first screened by one pass of
    their alternation (:func:`_screen`); the screens of rare types by one more, shared (:func:`_rare`).
    """
    params: dict = {"source": prof.source}
    by_type: dict[str, list[tuple[str, Rule]]] = {}
    for n, rule in enumerate(prof.rules, 1):
        params[f"rule_{n}"] = rule.name
        if rule.kind == "in":
            fragment, params[f"values_{n}"] = "rule_in.sql", list(rule.values)
        elif rule.kind == "keywords":
            fragment = "rule_keywords.sql"
            params[f"values_{n}"], params[f"upper_{n}"] = list(rule.values), not rule.case_sensitive
        else:
            flags = "" if rule.case_sensitive else "i"
            params[f"pattern_{n}"], params[f"flags_{n}"] = rule.pattern, flags
            fragment = "rule_pattern.sql"
            if rule.unless:
                fragment = "rule_pattern_unless.sql"
                params[f"unless_{n}"], params[f"replace_flags_{n}"] = rule.unless, "g" + flags
        body = _sql_body(read_sql(f"ingest/{fragment}"))
        if rule.kind == "in":       # one scalar test per column, any of them
            expression = "(" + " or ".join(body.format(n=n, column=_column(fields, c)) for c in rule.columns) + ")"
        else:
            expression = body.format(n=n, text=_rule_text(fields, rule.columns))
        by_type.setdefault(rule.type, []).append((f"when {expression} then $rule_{n}", rule))
    if not by_type:
        return
    screens = {t: _screen(con, t, [rule for _, rule in cases], fields, params)
               for t, (_, cases) in enumerate(by_type.items(), 1)}
    rare = _rare(con, {t: screen for t, screen in screens.items() if screen}, params)
    shared = _screen(con, 0, [rule for t, (_, cases) in enumerate(by_type.items(), 1) if t in rare
                              for _, rule in cases], fields, params) if len(rare) > 1 else None
    type_rules = []
    for t, (accident_type, cases) in enumerate(by_type.items(), 1):
        params[f"type_{t}"] = accident_type
        every = f"case {' '.join(case for case, _ in cases)} end"
        screen = screens[t]
        if screen:                  # where no regex of the type matches, only its other rules can fire
            if shared and t in rare:
                screen = f"shared_screen and {screen}"
            others = [case for case, rule in cases if rule.kind != "pattern"]
            every = (f"case when {screen} then {every}" + (f" else case {' '.join(others)} end" if others else "")
                     + " end")
        type_rules.append(f"struct_pack(accident_type := $type_{t}, rule := {every})")
    con.execute(read_sql("ingest/insert_types.sql").format(
        type_rules=", ".join(type_rules), shared_screen=shared or "false"), params)


def _rare(con: duckdb.DuckDBPyConnection, screens: dict[int, str], params: dict) -> set[int]:
    """The types whose screen passes at most :data:`RARE_SHARE` of the new records among the first
    :data:`SCREEN_SAMPLE` (``screen_shares.sql``): those share one more screen, the alternation of all their
    regexes, before their own (one pass instead of one per type). Only the speed depends on it."""
    if len(screens) < 2:
        return set()
    query = render("ingest/screen_shares.sql", shares=", ".join(f"avg(({s})::int)" for s in screens.values()))
    shares = con.execute(query, {"sample": SCREEN_SAMPLE, **bound(query, params)}).fetchone()
    return {t for t, share in zip(screens, shares) if share is not None and share <= RARE_SHARE}


def _screen(con: duckdb.DuckDBPyConnection, t: int, rules: list[Rule], fields: list[str], params: dict) -> str | None:
    """A test that holds wherever one of a type's pattern rules can fire: per rule text, one
    ``regexp_matches`` of the alternation of its rules' patterns and ``unless`` regexes
    (``rule_screen.sql``; where ``unless`` does not match, nothing is replaced, so the pattern
    itself must match); binds ``$screen_<t>_<g>`` into ``params``. None when it would not save a
    regex pass (fewer than two regexes) or RE2 cannot compile the alternation (too large)."""
    by_text: dict[str, list[str]] = {}
    for rule in rules:
        if rule.kind == "pattern":
            inline = "" if rule.case_sensitive else "i"
            by_text.setdefault(_rule_text(fields, rule.columns), []).extend(
                f"(?{inline}:{regex})" for regex in (rule.pattern, rule.unless) if regex)
    if sum(len(regexes) for regexes in by_text.values()) < 2:
        return None
    tests, bound_here, screen = [], {}, _sql_body(read_sql("ingest/rule_screen.sql"))
    for g, (text, regexes) in enumerate(by_text.items(), 1):
        bound_here[f"screen_{t}_{g}"] = "|".join(regexes)
        tests.append(screen.format(t=t, g=g, text=text))
    check = cursor(con)           # a failed statement would abort the caller's transaction: one of its own
    try:
        for regex in bound_here.values():
            check.execute(read_sql("ingest/regex_compiles.sql"), {"regex": regex}).fetchall()
    except duckdb.Error:
        return None
    finally:
        check.close()
    params.update(bound_here)
    return "(" + " or ".join(tests) + ")"


def insert_rule_values(con: duckdb.DuckDBPyConnection, prof: Profile, fields: list[str], batch_id: int) -> None:
    """report_rule_values for the batch's new reports (the profile's kept rule columns, from
    ``classified``) and the batch's ``rule_columns``."""
    kept = prof.kept_rule_columns()
    if kept:
        con.execute(read_sql("ingest/insert_rule_values.sql").format(values=", ".join(_column(fields, c) for c in kept)),
                    {"source": prof.source, "columns": kept})
    con.execute(read_sql("ingest/set_rule_columns.sql"), {"batch_id": batch_id, "columns": kept})


def _sql_body(text: str) -> str:
    """A SQL fragment without its comment lines."""
    return " ".join(line for line in text.splitlines() if not line.lstrip().startswith("--"))
