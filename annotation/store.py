"""``$HOME/annotations/<set>/annotations.jsonl``: one DESIGN §7 line per (scene, annotator).

Every save re-reads the file, replaces that person's line for the scene (or appends it) and
rewrites the whole file atomically — a temporary file in the same folder, fsync, rename, fsync of
the folder — under a lock file beside it, so that concurrent saves from threads or processes
(two servers on one set) never lose a line and a reader never sees half a file.
"""
from __future__ import annotations

import json
import os
import re
import tempfile
from pathlib import Path

from filelock import FileLock, Timeout

from evaluation.annotations import annotation_row, read_annotations
from warehouse.errors import UserError

SET_NAME = re.compile(r"\A[A-Za-z0-9][A-Za-z0-9._-]{0,99}\Z")   # \Z: no trailing newline
FILE_NAME = "annotations.jsonl"
LOCK_TIMEOUT_S = 30.0


def set_name(name: str) -> str:
    """``name`` if it can be a set (a plain folder name), else a :class:`UserError`."""
    if not isinstance(name, str) or not SET_NAME.match(name) or name in (".", ".."):
        raise UserError(f"Annotation set name {name!r} must be 1–100 letters, digits, '.', '_' or '-', starting with a letter or digit.")
    return name


def default_set_name(source: str | Path) -> str:
    """A set name from a source's file or folder name (``nyu_depth_v2_labeled.mat`` → ``nyu_depth_v2_labeled``)."""
    stem = Path(str(source).rstrip("/\\")).stem
    cleaned = re.sub(r"[^A-Za-z0-9._-]+", "_", stem).strip("._-")[:100]
    return cleaned or "scenes"


def set_dir(annotations_root: str | Path, name: str) -> Path:
    """``<root>/<name>``; ``name`` is checked first, so it can never leave ``root``."""
    return Path(annotations_root) / set_name(name)


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_atomic(path: Path, text: str) -> None:
    """Replace ``path`` with ``text``: temporary file in the same folder, fsync, rename, fsync the folder."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o644)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _fsync_dir(path.parent)


class AnnotationStore:
    """The annotation file of one set; ``types`` are the accident types a line may name."""

    def __init__(self, folder: str | Path, types, *, lock_timeout: float = LOCK_TIMEOUT_S):
        self.folder = Path(folder)
        self.path = self.folder / FILE_NAME
        self.types = tuple(types)
        self._lock = FileLock(str(self.path) + ".lock", timeout=lock_timeout)

    def _read(self) -> list[dict]:
        if not self.path.is_file() or self.path.stat().st_size == 0:
            return []
        return [annotation_row(a) for a in read_annotations(self.path, self.types)]

    def rows(self, annotator: str | None = None) -> list[dict]:
        """The stored lines (one annotator's, if given), in file order."""
        rows = self._read()
        return rows if annotator is None else [r for r in rows if r["annotator"] == annotator]

    def remove_leftovers(self) -> list[Path]:
        """Remove the temporary files that a killed save left in the set's folder (``.annotations.jsonl.*.tmp``,
        ``.set.json.*.tmp``), under the set's lock so that no save in progress loses its file; the removed paths."""
        if not self.folder.is_dir():
            return []
        try:
            with self._lock:
                stale = [p for name in (FILE_NAME, "set.json") for p in self.folder.glob(f".{name}.*.tmp")]
                for path in stale:
                    path.unlink(missing_ok=True)
        except Timeout:
            raise UserError(f"{self.path} stayed locked by another writer for {self._lock.timeout:g} s.") from None
        return stale

    def check(self) -> int:
        """Read the file once (a :class:`UserError` if a line is bad); the number of lines."""
        return len(self._read())

    def save(self, row: dict) -> dict:
        """Store one checked line, replacing that annotator's earlier line for the scene."""
        key = (row["scene_id"], row["annotator"])
        try:
            with self._lock:
                rows = self._read()
                for i, old in enumerate(rows):
                    if (old["scene_id"], old["annotator"]) == key:
                        rows[i] = row
                        break
                else:
                    rows.append(row)
                write_atomic(self.path, "".join(json.dumps(r, ensure_ascii=False) + "\n" for r in rows))
        except Timeout:
            raise UserError(f"{self.path} stayed locked by another writer for {self._lock.timeout:g} s.") from None
        return row

    def write_meta(self, meta: dict) -> None:
        """``set.json`` beside the annotations: where the scenes come from, their ids and the types."""
        with self._lock:
            write_atomic(self.folder / "set.json", json.dumps(meta, indent=2, ensure_ascii=False, default=str) + "\n")

    def read_meta(self) -> dict | None:
        path = self.folder / "set.json"
        if not path.is_file():
            return None
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except (json.JSONDecodeError, UnicodeDecodeError):
            raise UserError(f"{path} is not valid JSON.") from None


def find_annotations(annotations_root: str | Path, value: str | Path) -> Path:
    """An annotation file given as a path, or as the name of a set under ``annotations_root``."""
    path = Path(value)
    if path.is_file() or not SET_NAME.match(str(value)):
        return path
    in_set = Path(annotations_root) / str(value) / FILE_NAME
    if in_set.is_file():
        return in_set
    root = Path(annotations_root)
    sets = sorted(p.parent.name for p in root.glob(f"*/{FILE_NAME}")) if root.is_dir() else []
    raise UserError(f"Annotation file {value} does not exist, and there is no annotation set {str(value)!r} under {root} ("
                    + (f"its sets: {', '.join(sets)}" if sets else "it has no set yet")
                    + f"; collect one with 'homerisk annotate --run RUN --set {value}').")
