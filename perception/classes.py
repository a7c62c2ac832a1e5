"""Detector class names, and the table from detector classes to prior objects.

Class names come from ``--classes FILE`` (line k = the model's class index k − 1) or from the ONNX
model's metadata (``names``, as Ultralytics exports write it: ``{0: 'person', …}``; or ``classes``,
a JSON list). The class map ``priors/data/detector_classes.csv`` (``detector_class,object``; an empty
object means "known, no prior object") sits beside the prior vocabulary; its sha256 joins a run's
lineage. A class the map lacks that is itself a vocabulary object maps to itself (a model trained
on prior objects needs no table); anything else is unmapped, counted and listed, never dropped silently.
"""
from __future__ import annotations

import ast
import csv
import hashlib
import io
import json
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from estimator.classes import load_names_file
from priors.vocabulary import load_vocabulary
from warehouse.errors import UserError

CLASS_MAP = "detector_classes.csv"


def normal(name: str) -> str:
    """Case, spaces, dashes and underscores do not matter: ``Dining_Table`` = ``diningtable``."""
    return re.sub(r"[^0-9a-z]+", "", name.lower())


def read_classes_file(path: str | Path) -> list[str]:
    """``--classes FILE``: one class name a line (blank trailing lines ignored)."""
    return list(load_names_file(path).names)


def classes_from_metadata(meta: dict, model_path) -> list[str] | None:
    """Class names from a model's metadata: ``names`` (Ultralytics: ``{0: 'person', …}``) or ``classes``."""
    if "names" in meta:
        try:
            names = ast.literal_eval(meta["names"])
        except (ValueError, SyntaxError):
            raise UserError(f"{model_path}: its metadata 'names' is not a list or an index → name mapping.") from None
        if isinstance(names, dict):
            keys = sorted(names)
            if keys != list(range(len(keys))):
                raise UserError(f"{model_path}: its metadata 'names' must number the classes 0..N-1.")
            return [str(names[k]) for k in keys]
        if isinstance(names, (list, tuple)):
            return [str(n) for n in names]
        raise UserError(f"{model_path}: its metadata 'names' is not a list or an index → name mapping.")
    if "classes" in meta:
        try:
            names = json.loads(meta["classes"])
        except json.JSONDecodeError:
            names = [n.strip() for n in meta["classes"].splitlines() if n.strip()]
        return [str(n) for n in names]
    return None


@dataclass(frozen=True)
class ClassMap:
    """Detector class → prior object (None: known, but no prior object)."""

    path: str
    sha256: str
    table: dict[str, str | None]
    vocabulary: frozenset[str]

    def object(self, detector_class: str) -> str | None:
        key = normal(detector_class)
        if key in self.table:
            return self.table[key]
        return next((o for o in self.vocabulary if normal(o) == key), None)


def load_class_map(path: str | Path | None = None, vocabulary: frozenset[str] | None = None) -> ClassMap:
    """The shipped table, or a user's CSV with the same two columns."""
    if path is None:
        data = resources.files("priors").joinpath("data", CLASS_MAP).read_bytes()
        where = f"priors/data/{CLASS_MAP}"
    else:
        path = Path(path)
        if not path.is_file():
            raise UserError(f"Class map {path} does not exist.")
        data, where = path.read_bytes(), str(path)
    try:
        rows = list(csv.DictReader(io.StringIO(data.decode("utf-8-sig"))))
    except UnicodeDecodeError:
        raise UserError(f"Class map {where} is not UTF-8 text.") from None
    if not rows or not {"detector_class", "object"} <= set(rows[0]):
        raise UserError(f"Class map {where} must be a CSV with columns detector_class,object.")
    if vocabulary is None:
        vocabulary = frozenset(load_vocabulary().objects)
    table: dict[str, str | None] = {}
    for line, row in enumerate(rows, start=2):
        name, obj = (row["detector_class"] or "").strip(), (row["object"] or "").strip()
        if not name:
            raise UserError(f"Class map {where} line {line} has no detector_class.")
        if obj and obj not in vocabulary:
            raise UserError(f"Class map {where} line {line} maps {name!r} to {obj!r}, which is not a prior vocabulary object.")
        table[normal(name)] = obj or None
    return ClassMap(where, hashlib.sha256(data).hexdigest(), table, frozenset(vocabulary))
