"""Class-id → name tables for label images (NYU-40, NYU-13, or a user's 894-name list).

Id 0 always means "unlabeled"; id ``k`` (1-based) is line ``k`` of the names file. The 40- and
13-class tables ship in ``estimator/data/``; the 894 names are the user's file (``--classes``)
or, for a labeled ``.mat``, the ``names`` cell inside the file.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from warehouse.errors import UserError

BUILTIN = {"nyu40": "nyu40_names.txt", "nyu13": "nyu13_names.txt"}


@dataclass(frozen=True)
class ClassTable:
    """Names for ids 1..len(names); ``name(0)`` is None (unlabeled)."""

    set_name: str
    names: tuple[str, ...]

    def name(self, class_id: int) -> str | None:
        if class_id == 0:
            return None
        if not 1 <= class_id <= len(self.names):
            raise UserError(f"Class id {class_id} is outside the {self.set_name} table (ids 1..{len(self.names)}).")
        return self.names[class_id - 1]

    def check_ids(self, ids: np.ndarray, where: str) -> None:
        """Refuse label images whose ids exceed the table."""
        top = int(ids.max()) if ids.size else 0
        if top > len(self.names):
            raise UserError(f"{where} has class id {top} but the {self.set_name} table has only {len(self.names)} names.")


def builtin(set_name: str) -> ClassTable:
    """The shipped ``nyu40`` or ``nyu13`` table."""
    if set_name not in BUILTIN:
        raise UserError(f"Unknown class table {set_name!r}; use one of {', '.join(BUILTIN)} or a names file.")
    text = resources.files("estimator").joinpath("data", BUILTIN[set_name]).read_text(encoding="utf-8")
    return ClassTable(set_name, tuple(line.strip() for line in text.splitlines() if line.strip()))


def load_names_file(path: str | Path) -> ClassTable:
    """A names file: plain text, line k = class id k; or a CSV whose first two columns are id, name."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"Class names file {path} does not exist.")
    text = path.read_text(encoding="utf-8-sig")
    if path.suffix.lower() == ".csv":
        rows = list(csv.reader(text.splitlines()))
        body = rows[1:] if rows and not rows[0][0].strip().isdigit() else rows
        try:
            pairs = sorted((int(r[0]), r[1].strip()) for r in body if r)
        except (ValueError, IndexError):
            raise UserError(f"Class names CSV {path} must have id,name as its first two columns.") from None
        if [i for i, _ in pairs] != list(range(1, len(pairs) + 1)):
            raise UserError(f"Class names CSV {path} must list ids 1..N without gaps.")
        names = tuple(n for _, n in pairs)
    else:
        names = tuple(line.strip() for line in text.splitlines())
        while names and not names[-1]:
            names = names[:-1]
    if not names or any(not n for n in names):
        raise UserError(f"Class names file {path} is empty or has a blank line (line k must name class id k).")
    return ClassTable(path.stem, names)


def class_table(spec: str | Path | ClassTable) -> ClassTable:
    """``nyu40`` / ``nyu13`` / a names file path / an existing table."""
    if isinstance(spec, ClassTable):
        return spec
    if isinstance(spec, str) and spec in BUILTIN:
        return builtin(spec)
    return load_names_file(spec)
