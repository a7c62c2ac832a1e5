"""Roles of scene classes: ``object`` (a thing that can cause an accident) or ``surface`` (the
building around it: floor, walls, ceiling, windows, doors).

A CSV ``object,role`` beside the vocabulary (``priors/data/roles.csv``); a class it does not list
is an ``object``. The vocabulary CSV (``object,match,value``, DESIGN §7) stays as it is, so other
tools keep reading it; the roles file's sha256 and its surfaces go into each version's manifest
and version id (a version's lineage), and its bytes are kept in ``priors/roles/<sha256>.csv``.
How the estimator uses them: docs/estimator.md ("Surfaces").
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

from priors.vocabulary import csv_records, read_csv_bytes
from warehouse.errors import UserError

DEFAULT_PATH = Path(__file__).resolve().parent / "data" / "roles.csv"
ROLES = ("object", "surface")
HEADER = ["object", "role"]


@dataclass(frozen=True)
class Roles:
    """A validated roles table: its file, the file's sha256, and the classes that are surfaces."""

    path: Path
    sha256: str
    content: bytes
    surfaces: frozenset[str]

    def role(self, label: str) -> str:
        return "surface" if label in self.surfaces else "object"

    def record(self) -> dict:
        """What a version's manifest keeps of it."""
        return {"sha256": self.sha256, "path": str(self.path), "surfaces": sorted(self.surfaces)}


def load_roles(path: str | Path | None = None) -> Roles:
    """Read and validate a roles CSV (the shipped one when ``path`` is None); UserError naming the line."""
    path = Path(path) if path is not None else DEFAULT_PATH
    content = read_csv_bytes(path, "Roles")
    return parse_roles(content, path)


def parse_roles(content: bytes, path: Path) -> Roles:
    seen: dict[str, int] = {}
    surfaces = set()
    for line_no, record in csv_records(content, path, "Roles", HEADER):
        if len(record) != 2:
            raise UserError(f"Roles file {path}, line {line_no}: expected 2 fields, found {len(record)}.")
        obj, role = (f.strip() for f in record)
        if not obj:
            raise UserError(f"Roles file {path}, line {line_no}: the object name is empty.")
        if role not in ROLES:
            raise UserError(f"Roles file {path}, line {line_no}: role '{role}' is not one of {', '.join(ROLES)}.")
        if obj in seen:
            raise UserError(f"Roles file {path}, line {line_no} names '{obj}' again (first on line {seen[obj]}).")
        seen[obj] = line_no
        if role == "surface":
            surfaces.add(obj)
    return Roles(path=path, sha256=hashlib.sha256(content).hexdigest(), content=content, surfaces=frozenset(surfaces))


def manifest_surfaces(manifest: dict) -> frozenset[str]:
    """The surfaces a version's manifest records; a version built before roles existed gets the
    shipped table's (so old versions score the same way as new ones)."""
    record = manifest.get("roles")
    if record is None:
        return load_roles().surfaces
    return frozenset(record.get("surfaces", ()))
