"""Reading export files in bounded memory: hashing, decoding checks, transcoding, record boundaries.

DuckDB reads only UTF-8, so other encodings (cp932, latin-1, ...) are transcoded in chunks through
Python's codecs into a temporary UTF-8 file, and ``.xlsx`` workbooks are streamed (openpyxl
read-only) into a temporary CSV. :func:`scan_records` finds where each data record starts (a
newline ends a record when an even number of quote characters precede it) and on which physical
line, vectorised with NumPy, chunk by chunk.
"""
from __future__ import annotations

import codecs
import csv
import datetime as dt
import hashlib
import io
import mmap
import threading
from pathlib import Path
from typing import Callable
from zipfile import BadZipFile

import numpy as np

from warehouse.errors import UserError

CHUNK = 8 << 20
NL, CR = 10, 13


class Stopped(Exception):
    """A pass over a file was stopped by its ``stop`` event (its caller is unwinding)."""


class RecordTooLong(Exception):
    """A record longer than the scan's limit: its physical line and its length in bytes."""

    def __init__(self, line: int, length: int):
        super().__init__(line, length)
        self.line, self.length = line, length


def _check(stop: threading.Event | None) -> None:
    if stop is not None and stop.is_set():
        raise Stopped()


def sha256_file(path: Path, stop: threading.Event | None = None) -> str:
    """The file's sha256 (hex); ``stop`` (checked per 8 MiB chunk) ends it with :class:`Stopped`."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(CHUNK), b""):
            _check(stop)
            digest.update(chunk)
    return digest.hexdigest()


def stage_copy(path: Path, copy: Path, stop: threading.Event | None = None) -> str:
    """Copy ``path`` to ``copy`` and return the sha256 of the very bytes written: the ingest reads the
    copy, so what it loads is what was hashed, whatever happens to ``path`` meanwhile (issue 27)."""
    digest = hashlib.sha256()
    copy.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "rb") as src, open(copy, "wb") as dst:
        for chunk in iter(lambda: src.read(CHUNK), b""):
            _check(stop)
            digest.update(chunk)
            dst.write(chunk)
    return digest.hexdigest()


def _decode_error(path: Path, encoding: str, err: UnicodeDecodeError, offset: int, lines_before: int) -> UserError:
    return UserError(f"File {path} is not valid {encoding} (byte {offset + err.start} on line {lines_before + 1}); "
                     "check the profile's encoding.")


def transcode(path: Path, encoding: str, out: Path) -> None:
    """Write ``path`` (in ``encoding``) to ``out`` as UTF-8, chunk by chunk; undecodable bytes are a UserError."""
    decoder = codecs.getincrementaldecoder(encoding)("strict")
    offset = lines = 0
    with open(path, "rb") as src, open(out, "w", encoding="utf-8", newline="") as dst:
        for chunk in iter(lambda: src.read(CHUNK), b""):
            try:
                dst.write(decoder.decode(chunk))
            except UnicodeDecodeError as err:
                raise _decode_error(path, encoding, err, offset, lines + chunk.count(b"\n", 0, err.start)) from None
            except UnicodeError as err:        # e.g. utf-16 without a BOM, or lone surrogates
                raise UserError(f"File {path} cannot be read as {encoding} near byte {offset} ({err}); "
                                "check the profile's encoding.") from None
            offset += len(chunk)
            lines += chunk.count(b"\n")
        try:
            dst.write(decoder.decode(b"", final=True))
        except UnicodeDecodeError as err:
            raise _decode_error(path, encoding, err, offset, lines) from None
        except UnicodeError as err:
            raise UserError(f"File {path} cannot be read as {encoding} at its end ({err}); "
                            "check the profile's encoding.") from None


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, dt.datetime):
        return value.date().isoformat() if value.time() == dt.time() else value.isoformat(sep=" ")
    if isinstance(value, dt.date):
        return value.isoformat()
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    text = str(value)
    return text.replace("\r\n", " ").replace("\n", " ").replace("\r", " ")


def xlsx_to_csv(path: Path, out: Path) -> None:
    """Stream the first sheet of a workbook into a UTF-8 CSV whose line k is sheet row k.

    Newlines inside cells become spaces and empty rows become blank lines, so line numbers stay
    those of the sheet; rows shorter than the header are padded (a spreadsheet has no field count).
    """
    import openpyxl  # lazy: openpyxl (~0.25 s) only for a .xlsx export

    try:
        workbook = openpyxl.load_workbook(path, read_only=True, data_only=True)
    except (BadZipFile, OSError, KeyError, ValueError) as err:
        raise UserError(f"File {path} is not a readable .xlsx workbook ({err}).") from None
    try:
        sheet = workbook.worksheets[0]
        width = None
        with open(out, "w", encoding="utf-8", newline="") as dst:
            writer = csv.writer(dst, lineterminator="\n")
            for row in sheet.iter_rows(values_only=True):
                cells = [_cell(v) for v in row]
                if width is None:
                    while cells and cells[-1] == "":
                        cells.pop()
                    width = len(cells)
                elif not any(cells):
                    dst.write("\n")
                    continue
                else:
                    while len(cells) > width and cells[-1] == "":
                        cells.pop()
                    cells += [""] * (width - len(cells))
                writer.writerow(cells)
    finally:
        workbook.close()


def read_header(path: Path, delimiter: str, quote: str) -> list[str]:
    """The header fields of a UTF-8 delimited file (BOM stripped)."""
    with open(path, "rb") as fh:
        line = fh.readline(1 << 20).decode("utf-8-sig")
    if not line.strip():
        return []
    if "\r" in line.rstrip("\r\n"):
        raise UserError(f"File {path} ends its lines with a bare carriage return (CR, old Mac style); "
                        "convert it to LF or CRLF line endings first.")
    options = {"delimiter": delimiter}
    options.update({"quotechar": quote} if quote else {"quoting": csv.QUOTE_NONE})
    try:
        return [h.strip() for h in next(csv.reader(io.StringIO(line), **options))]
    except csv.Error as err:
        raise UserError(f"File {path}: its header line cannot be read as delimited text ({err}).") from None


def scan_records(path: Path, quote: str, sink: Callable[[np.ndarray, np.ndarray], None],
                 check_utf8: bool = False, stop: threading.Event | None = None,
                 max_record_bytes: int | None = None, past_limit: Callable[[], None] | None = None) -> int:
    """Call ``sink(byte_offsets, line_numbers)`` for the non-blank data records, chunk by chunk.

    The first record is the header. With ``check_utf8`` the same pass raises a UserError at the
    first byte that is not UTF-8. A record (header included, its newline not) longer than
    ``max_record_bytes`` raises :class:`RecordTooLong` once its end is found (memory stays one
    chunk); ``past_limit()`` is called as soon as an unfinished record passes the limit. ``stop``
    (checked per chunk) ends it with :class:`Stopped`. Returns the number of data records.
    """
    decoder = codecs.getincrementaldecoder("utf-8")("strict") if check_utf8 else None
    qbyte = quote.encode()[0] if quote else None
    nl_seen = q_seen = 0                  # newlines / quotes in earlier chunks
    start = 0                             # byte offset where the current record began
    start_line = 1                        # its physical line
    is_header = True
    last_byte = -1                        # final byte of the previous chunk
    total = 0
    base = 0
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(CHUNK), b""):
            _check(stop)
            if decoder is not None and not (chunk.isascii() and decoder.getstate()[0] == b""):
                try:                          # an ASCII chunk with nothing pending is valid UTF-8: no decode
                    decoder.decode(chunk)
                except UnicodeDecodeError as err:
                    raise _decode_error(path, "utf-8", err, base, nl_seen + chunk.count(b"\n", 0, err.start)) from None
            buf = np.frombuffer(chunk, dtype=np.uint8)
            nl = np.flatnonzero(buf == NL)
            if qbyte is not None:
                qpos = np.flatnonzero(buf == qbyte)
                quotes_before = q_seen + np.searchsorted(qpos, nl)
                term = (quotes_before & 1) == 0
                q_seen += len(qpos)
            else:
                term = np.ones(len(nl), dtype=bool)
            t_local = nl[term]
            t_lines = nl_seen + np.flatnonzero(term) + 1          # physical line that each terminator ends
            if len(t_local):
                starts = np.empty(len(t_local), dtype=np.int64)
                starts[0] = start
                starts[1:] = base + t_local[:-1] + 1
                lines = np.empty(len(t_local), dtype=np.int64)
                lines[0] = start_line
                lines[1:] = t_lines[:-1] + 1
                ends = base + t_local
                length = ends - starts
                if max_record_bytes is not None:
                    _refuse_long(length, lines, max_record_bytes)
                prev = np.where(t_local > 0, buf[np.maximum(t_local - 1, 0)], last_byte)
                blank = (length == 0) | ((length == 1) & (prev == CR))
                keep = ~blank
                if is_header:
                    keep[0] = False
                    is_header = False
                if keep.any():
                    sink(starts[keep], lines[keep])
                    total += int(keep.sum())
                start = int(base + t_local[-1] + 1)
                start_line = int(t_lines[-1] + 1)
            nl_seen += len(nl)
            last_byte = int(buf[-1])
            base += len(chunk)
            if past_limit is not None and max_record_bytes is not None and base - start > max_record_bytes:
                past_limit()
                past_limit = None
    if decoder is not None:
        try:
            decoder.decode(b"", final=True)
        except UnicodeDecodeError as err:
            raise _decode_error(path, "utf-8", err, base, nl_seen) from None
    if max_record_bytes is not None:
        _refuse_long(np.array([base - start]), np.array([start_line]), max_record_bytes)
    if base > start and not is_header:
        tail_is_blank = base - start == 1 and last_byte == CR
        if not tail_is_blank:
            sink(np.array([start], dtype=np.int64), np.array([start_line], dtype=np.int64))
            total += 1
    return total


def _refuse_long(length: np.ndarray, lines: np.ndarray, limit: int) -> None:
    over = np.flatnonzero(length > limit)
    if over.size:
        raise RecordTooLong(int(lines[over[0]]), int(length[over[0]]))


def read_records(path: Path, offsets, quote: str) -> list[str]:
    """The raw text of the records starting at ``offsets`` (without their line ending)."""
    qbyte = quote.encode() if quote else None
    out = []
    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        for start in offsets:
            end = start
            while True:
                nl = mm.find(b"\n", end)
                if nl < 0:
                    nl = len(mm)
                    break
                if qbyte is None or mm[start:nl].count(qbyte) % 2 == 0:
                    break
                end = nl + 1
            out.append(mm[start:nl].rstrip(b"\r").decode("utf-8", errors="replace"))
    return out
