"""Product families: NEISS product code ranges → a family (cutlery, cookware, beds, stairs, …).

A CSV ``code_from,code_to,family`` beside the vocabulary (``priors/data/families.csv``; source
and choices in docs/priors.md, "Hierarchical smoothing"). An object's family is the family of most
of its vocabulary product codes (a tie: the family of the first code the vocabulary lists); an
object without a product code, or whose codes no range covers, has none. The file's sha256 joins
the lineage (version id and manifest) of every ``--smoothing hierarchical`` version.
"""
from __future__ import annotations

import hashlib
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from priors.vocabulary import Vocabulary, csv_records, read_csv_bytes
from warehouse.errors import UserError

DEFAULT_PATH = Path(__file__).resolve().parent / "data" / "families.csv"
HEADER = ["code_from", "code_to", "family"]


@dataclass(frozen=True)
class Families:
    """A validated family table: its file, sha256 and ranges ``(code_from, code_to, family)``."""

    path: Path
    sha256: str
    content: bytes
    ranges: tuple[tuple[int, int, str], ...]

    def family_of(self, code: int) -> str | None:
        for low, high, name in self.ranges:
            if low <= code <= high:
                return name
        return None

    def of_objects(self, vocabulary: Vocabulary) -> dict[str, str]:
        """``{object: family}`` for every vocabulary object with a product code in some range."""
        codes: dict[str, list[int]] = {}
        for obj, match, value in vocabulary.rows:
            if match == "product_code":
                codes.setdefault(obj, []).append(int(value))
        out = {}
        for obj, listed in codes.items():
            found = [f for f in map(self.family_of, listed) if f is not None]
            if found:
                tally = Counter(found)
                best = max(tally.values())
                out[obj] = next(f for f in found if tally[f] == best)   # ties: the first listed code's
        return out

    def index(self, objects: list[str], vocabulary: Vocabulary) -> tuple[np.ndarray, list[str]]:
        """Per object (in the given order) the index of its family in the returned sorted list of
        families, -1 where it has none."""
        of = self.of_objects(vocabulary)
        names = sorted({of[o] for o in objects if o in of})
        position = {name: i for i, name in enumerate(names)}
        return np.array([position.get(of.get(o), -1) for o in objects], dtype=np.int64), names

    def record(self) -> dict:
        """What a version's manifest keeps of it."""
        return {"sha256": self.sha256, "path": str(self.path), "ranges": len(self.ranges),
                "families": len({r[2] for r in self.ranges})}


def load_families(path: str | Path | None = None) -> Families:
    """Read and validate a family CSV (the shipped one when ``path`` is None); UserError naming the line."""
    path = Path(path) if path is not None else DEFAULT_PATH
    content = read_csv_bytes(path, "Families")
    ranges: list[tuple[int, int, str]] = []
    for line_no, record in csv_records(content, path, "Families", HEADER):
        if len(record) != 3:
            raise UserError(f"Families file {path}, line {line_no}: expected 3 fields, found {len(record)}.")
        low, high, name = (f.strip() for f in record)
        if not (low.isdigit() and high.isdigit()):
            raise UserError(f"Families file {path}, line {line_no}: code_from and code_to must be integers.")
        if not name:
            raise UserError(f"Families file {path}, line {line_no}: the family name is empty.")
        low_i, high_i = int(low), int(high)
        if low_i > high_i:
            raise UserError(f"Families file {path}, line {line_no}: code_from {low_i} is above code_to {high_i}.")
        for a, b, other in ranges:
            if low_i <= b and a <= high_i:
                raise UserError(f"Families file {path}, line {line_no}: codes {low_i}–{high_i} overlap "
                                f"{a}–{b} ({other}).")
        ranges.append((low_i, high_i, name))
    if not ranges:
        raise UserError(f"Families file {path} has no ranges.")
    return Families(path=path, sha256=hashlib.sha256(content).hexdigest(), content=content, ranges=tuple(ranges))
