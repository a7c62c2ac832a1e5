"""Populations (DESIGN §1b): named filters over a report's location, age (years) and sex.

A population keeps a report when every condition it sets holds: ``location`` is one of
``locations``, ``age_min <= age_years < age_max``, ``sex`` is one of ``sexes``. A condition left
``None`` keeps every report, including those whose field is unknown; a condition that is set
never keeps a report whose field is null (an unknown age is in no age band).

Built-in: ``all`` (every report: the paper's population), ``home``, ``under-5``, ``65-plus``,
``home-under-5``, ``home-65-plus``. Users declare more in a TOML file::

    [[population]]
    name = "women-80-plus-at-home"
    locations = ["home"]          # warehouse location values (see docs/warehouse.md)
    age_min = 80                  # years, inclusive
    age_max = 120                 # years, exclusive
    sexes = ["female"]

Every version holds ``all`` (first): the store's default view and the empirical-Bayes parent.
"""
from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

from warehouse.errors import UserError

ALL = "all"
NAME_RE = re.compile(r"^[a-z0-9][a-z0-9._-]{0,63}$")
KEYS = ("name", "locations", "age_min", "age_max", "sexes")


@dataclass(frozen=True)
class Population:
    """One named filter; ``None`` fields do not filter."""

    name: str
    locations: tuple[str, ...] | None = None
    age_min: float | None = None     # years, inclusive
    age_max: float | None = None     # years, exclusive
    sexes: tuple[str, ...] | None = None

    def to_dict(self) -> dict:
        """``{"name", "locations": list|None, "age_min", "age_max", "sexes": list|None}`` (manifest form)."""
        return {"name": self.name,
                "locations": list(self.locations) if self.locations is not None else None,
                "age_min": self.age_min, "age_max": self.age_max,
                "sexes": list(self.sexes) if self.sexes is not None else None}

    @classmethod
    def from_dict(cls, data: dict, where: str = "population") -> "Population":
        """The inverse of :meth:`to_dict`, checked (a bad entry is a UserError naming ``where``)."""
        if not isinstance(data, dict):
            raise UserError(f"{where} must be a table with a name.")
        unknown = sorted(set(data) - set(KEYS))
        if unknown:
            raise UserError(f"{where} has unknown key(s) {', '.join(unknown)}; allowed: {', '.join(KEYS)}.")
        name = data.get("name")
        if not isinstance(name, str) or not NAME_RE.match(name):
            raise UserError(f"{where} needs a name of lower-case letters, digits, '.', '_' or '-' "
                            f"(not {name!r}).")
        where = f"{where} '{name}'"
        age_min, age_max = (_age(data.get(k), f"{where} {k}") for k in ("age_min", "age_max"))
        if age_min is not None and age_max is not None and age_min >= age_max:
            raise UserError(f"{where}: age_min {age_min:g} must be below age_max {age_max:g}.")
        return cls(name=name, locations=_names(data.get("locations"), f"{where} locations"),
                   age_min=age_min, age_max=age_max, sexes=_names(data.get("sexes"), f"{where} sexes"))

    def keeps(self, location: str | None, age_years: float | None, sex: str | None) -> bool:
        """Whether one report with these fields belongs to the population (the SQL filter's meaning)."""
        if self.locations is not None and location not in self.locations:
            return False
        if self.sexes is not None and sex not in self.sexes:
            return False
        if self.age_min is not None and (age_years is None or age_years < self.age_min):
            return False
        if self.age_max is not None and (age_years is None or age_years >= self.age_max):
            return False
        return True


def _age(value, where: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 <= value <= 200):
        raise UserError(f"{where} must be a number of years between 0 and 200, not {value!r}.")
    return float(value)


def _names(value, where: str) -> tuple[str, ...] | None:
    if value is None:
        return None
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, str) and v.strip() for v in value):
        raise UserError(f"{where} must be a non-empty list of names.")
    return tuple(dict.fromkeys(v.strip().lower() for v in value))


MAX_POPULATIONS = 64      # per build: each is a branch of the counting SQL (DuckDB's expression depth is 1,000)

BUILTIN: dict[str, Population] = {p.name: p for p in (
    Population(ALL),
    Population("home", locations=("home",)),
    Population("under-5", age_max=5.0),
    Population("65-plus", age_min=65.0),
    Population("home-under-5", locations=("home",), age_max=5.0),
    Population("home-65-plus", locations=("home",), age_min=65.0),
)}


def read_population_file(path: str | Path) -> list[Population]:
    """The ``[[population]]`` entries of a TOML file (a bad file is a UserError naming it)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UserError(f"Population file {path} does not exist.") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise UserError(f"Population file {path} is not valid TOML ({err}).") from None
    except RecursionError:
        raise UserError(f"Population file {path} nests arrays or tables too deeply to read.") from None
    entries = data.get("population")
    if not isinstance(entries, list) or not entries:
        raise UserError(f"Population file {path} declares no [[population]] table.")
    if len(entries) > MAX_POPULATIONS:
        raise UserError(f"Population file {path} declares {len(entries):,} populations, more than the "
                        f"{MAX_POPULATIONS} one build may hold.")
    return [Population.from_dict(e, f"Population file {path}: entry {i}") for i, e in enumerate(entries, 1)]


def load_populations(names: str | Sequence[str] | None = None, file: str | Path | None = None) -> list[Population]:
    """The populations of one build: ``all`` first, then those named (built-in or from ``file``).

    ``names`` is a list or a comma-separated string; None (and no file) means ``all`` only. With a
    file and no names, every population of the file is taken. A name that is neither built in
    nor in the file, or a file entry that redefines a built-in differently, is a UserError.
    """
    declared = read_population_file(file) if file else []
    known = dict(BUILTIN)
    for p in declared:
        if p.name in BUILTIN and BUILTIN[p.name] != p:
            raise UserError(f"Population file {file} redefines the built-in population '{p.name}'; choose another name.")
        if p.name in known and p.name not in BUILTIN and known[p.name] != p:
            raise UserError(f"Population file {file} declares '{p.name}' twice.")
        known[p.name] = p
    if isinstance(names, str):
        wanted = [n.strip() for n in names.split(",")]
        if any(not n for n in wanted):
            raise UserError(f"--population '{names}' has an empty name; separate the names with single commas.")
    elif names is not None:
        wanted = [str(n).strip() for n in names]
    else:
        wanted = [p.name for p in declared]
    unknown = [n for n in wanted if n not in known]
    if unknown:
        raise UserError(f"Unknown population(s) {', '.join(unknown)}; built-in: {', '.join(BUILTIN)}"
                        + (f"; in {file}: {', '.join(p.name for p in declared)}" if declared else "")
                        + " (or declare it in a TOML file with --populations FILE).")
    ordered = [ALL] + [n for n in dict.fromkeys(wanted) if n != ALL]
    if len(ordered) > MAX_POPULATIONS:
        raise UserError(f"{len(ordered):,} populations are more than the {MAX_POPULATIONS} one build may hold.")
    return [known[n] for n in ordered]


def from_manifest(params: dict) -> list[Population]:
    """The populations a manifest's ``params`` records (``[all]`` for versions made before populations)."""
    return [Population.from_dict(d) for d in params.get("populations") or [BUILTIN[ALL].to_dict()]]


def names_of(populations: Iterable[Population]) -> tuple[str, ...]:
    return tuple(p.name for p in populations)
