"""Households: score a scene for the people who live there (issue 12).

A household file (TOML) lists the residents::

    [[resident]]
    name = "Mia"
    age = 2            # years (a number; 1.5 is fine)
    [[resident]]
    name = "Grandpa"
    age = 81
    sex = "male"       # optional; matched against a population's ``sexes``

Each resident maps to the **most specific** population of the prior version that contains them
(:func:`population_for`). A household is at home, so a population's ``locations`` contain a
resident when they include ``home``. Specificity, in this order:

1. more conditions set (of age band, sex and location);
2. among equals, an age condition before a sex condition before a location condition (the
   location is the same for every resident of a household, so it says least about the person);
3. the narrower age band, then the fewer sexes, then the fewer locations;
4. the version's own order of populations.

So ``home-under-5`` before ``under-5`` before ``home`` before ``all``. A resident whom only
``all`` contains falls back to it (``Assignment.fallback``).

:class:`HouseholdPrior` answers the estimator's prior calls (``estimator.graph.Prior``) for a
household: an object's risk of type a is the **highest over the residents' risks**, where a
resident's risk comes from the most specific of the populations containing them whose share
filter keeps the object (an object a thin population has no reports of falls back along
``home-under-5`` → ``under-5`` → ``home`` → ``all``). An object that no resident keeps (so ``all``
excludes it as well) stays excluded, exactly as without a household. :meth:`HouseholdPrior.whose`
says which resident and population set each risk (the first resident in file order on a tie).
Pair correlations and the missing-pair φ are the version's ``all`` population's: which objects act
together in an accident is a property of the objects, and the populations split the pair evidence
thinly. Everything is looked up once per label, when the prior is built, never per frame or pixel.
"""
from __future__ import annotations

import math
import tomllib
from collections import deque
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Iterator, Mapping, Sequence

import numpy as np
import pandas as pd

from estimator.scoring import Scorer
from priors.populations import ALL, Population
from priors.store import UNKNOWN_REASON
from warehouse.errors import UserError

HOME = "home"
HOUSEHOLD_KEYS = ("resident",)
RESIDENT_KEYS = ("name", "age", "sex")
MAX_AGE = 130.0
MAX_RESIDENTS = 50                 # a household is a few people; far more is a mistake (or an attack)
MAX_FILE_BYTES = 64 * 1024         # a household file of 50 residents is ~3 KB
# the built-in populations a household's residents map to (what the demo and the bench build)
HOUSEHOLD_POPULATIONS = ("home", "under-5", "65-plus", "home-under-5", "home-65-plus")
POPULATION_HINT = ("build population priors with 'homerisk priors build --population "
                   f"{','.join(HOUSEHOLD_POPULATIONS)}'")


@dataclass(frozen=True)
class Resident:
    """One person of a household: a name, an age in years and optionally a sex."""

    name: str
    age: float
    sex: str | None = None

    @property
    def title(self) -> str:
        """``Grandpa (81)``."""
        return title(self.to_dict())

    def to_dict(self) -> dict:
        return {"name": self.name, "age": self.age, "sex": self.sex}


@dataclass(frozen=True)
class Household:
    """The residents of one home, in file order."""

    residents: tuple[Resident, ...]
    path: str | None = None

    def to_dict(self) -> dict:
        """Plain JSON (what a flow passes on and ``Household.from_dict`` reads back)."""
        return {"residents": [r.to_dict() for r in self.residents], "path": self.path}

    @classmethod
    def from_dict(cls, data: Mapping, where: str = "The household") -> "Household":
        """The ``to_dict`` form, or a parsed TOML file's ``{"resident": [...]}``, checked."""
        data = dict(data)
        path = data.pop("path", None)
        if "residents" in data and "resident" not in data:
            data["resident"] = data.pop("residents")
        return parse_household(data, where, path)


def parse_household(data: Mapping, where: str = "The household", path: str | None = None) -> Household:
    """Check a household's parsed TOML (``{"resident": [{name, age, sex?}, ...]}``); one sentence per problem."""
    unknown = sorted(set(data) - set(HOUSEHOLD_KEYS))
    if unknown:
        raise UserError(f"{where} has unknown key(s) {', '.join(unknown)}; it takes only [[resident]] tables.")
    entries = data.get("resident")
    if entries is None or (isinstance(entries, list) and not entries):
        raise UserError(f"{where} has no residents; add a [[resident]] table with a name and an age.")
    if not isinstance(entries, list) or not all(isinstance(e, Mapping) for e in entries):
        raise UserError(f"{where}: 'resident' must be a list of [[resident]] tables.")
    if len(entries) > MAX_RESIDENTS:
        raise UserError(f"{where} has {len(entries):,} residents, more than the {MAX_RESIDENTS} a household may have.")
    residents, seen = [], set()
    for number, entry in enumerate(entries, start=1):
        residents.append(_resident(entry, f"{where}: resident {number}"))
        if residents[-1].name in seen:
            raise UserError(f"{where} names the resident {residents[-1].name!r} twice; names must be unique.")
        seen.add(residents[-1].name)
    return Household(tuple(residents), path)


def _resident(entry: Mapping, where: str) -> Resident:
    unknown = sorted(set(entry) - set(RESIDENT_KEYS))
    if unknown:
        raise UserError(f"{where} has unknown key(s) {', '.join(unknown)}; allowed: {', '.join(RESIDENT_KEYS)}.")
    name = entry.get("name")
    if not isinstance(name, str) or not name.strip():
        raise UserError(f"{where} needs a name (a non-empty string).")
    name = name.strip()
    age = entry.get("age")
    if age is None:
        raise UserError(f"{where} ({name}) needs an age in years.")
    if isinstance(age, bool) or not isinstance(age, (int, float)) or not math.isfinite(age):
        raise UserError(f"{where} ({name}) has the age {age!r}, which is not a number of years.")
    if age < 0:
        raise UserError(f"{where} ({name}) has the negative age {age:g}.")
    if age > MAX_AGE:
        raise UserError(f"{where} ({name}) has the age {age:g}, above {MAX_AGE:g} years.")
    sex = entry.get("sex")
    if sex is not None and (not isinstance(sex, str) or not sex.strip()):
        raise UserError(f"{where} ({name}) has the sex {sex!r}; give a name such as \"female\" or leave it out.")
    return Resident(name, float(age), sex.strip().lower() if sex is not None else None)


def read_household(path: str | Path) -> Household:
    """Read and check a household TOML file (a bad file is one UserError naming it)."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if path.is_file() and size > MAX_FILE_BYTES:
            raise UserError(f"Household file {path} is {size:,} bytes, above the limit of {MAX_FILE_BYTES:,} "
                            f"(a household holds at most {MAX_RESIDENTS} residents).")
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UserError(f"Household file {path} does not exist.") from None
    except IsADirectoryError:
        raise UserError(f"Household file {path} is a folder, not a TOML file.") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise UserError(f"Household file {path} is not valid TOML ({err}).") from None
    except RecursionError:
        raise UserError(f"Household file {path} nests arrays or tables too deeply to read.") from None
    return parse_household(data, f"Household file {path}", str(path))


def as_household(value) -> Household:
    """A :class:`Household`, its ``to_dict`` form, or the path of a household file."""
    if isinstance(value, Household):
        return value
    if isinstance(value, Mapping):
        return Household.from_dict(value)
    if isinstance(value, (str, Path)):
        return read_household(value)
    raise UserError(f"A household is a Household, its dict or a TOML file's path, not {type(value).__name__}.")


# -- populations --------------------------------------------------------------------------
def contains(definition: Mapping, resident: Resident, location: str = HOME) -> bool:
    """Whether a population (its manifest form) contains a resident at ``location``: the meaning of
    ``priors.populations.Population.keeps`` (a condition that is set must hold; an unknown sex is in no sex)."""
    return Population.from_dict(dict(definition)).keeps(location, resident.age, resident.sex)


def specificity(definition: Mapping) -> tuple:
    """The sort key of the module's specificity rule (larger = more specific)."""
    age = definition.get("age_min") is not None or definition.get("age_max") is not None
    sex = definition.get("sexes") is not None
    location = definition.get("locations") is not None
    low = float(definition.get("age_min") or 0.0)
    high = float(definition["age_max"]) if definition.get("age_max") is not None else math.inf
    return (age + sex + location, age, sex, location, -(high - low),
            -len(definition.get("sexes") or ()), -len(definition.get("locations") or ()))


def population_for(resident: Resident, definitions: Mapping[str, Mapping]) -> str:
    """The most specific population of ``definitions`` (name → manifest form, in the version's
    order) that contains ``resident``; ``all`` when no other does."""
    order = list(definitions)
    candidates = [name for name in order if contains(definitions[name], resident)]
    if not candidates:
        return ALL
    return max(candidates, key=lambda name: (specificity(definitions[name]), -order.index(name)))


@dataclass(frozen=True)
class Assignment:
    """A resident and the population whose prior speaks for them."""

    resident: Resident
    population: str
    fallback: bool          # no population but ``all`` contains the resident

    def to_dict(self) -> dict:
        return {**self.resident.to_dict(), "population": self.population, "fallback": self.fallback}


def definitions(prior_or_manifest) -> dict[str, dict]:
    """Population name → manifest form, in the version's order, from a loaded prior
    (``population_defs``) or a manifest (``params.populations``; versions without it hold ``all`` only)."""
    if isinstance(prior_or_manifest, Mapping):
        listed = (prior_or_manifest.get("params") or {}).get("populations") or [{"name": ALL}]
        return {d["name"]: dict(d) for d in listed}
    names = tuple(getattr(prior_or_manifest, "populations", None) or (ALL,))
    defs = dict(getattr(prior_or_manifest, "population_defs", None) or {ALL: {"name": ALL}})
    return {name: defs[name] for name in names}


def assign(household: Household, populations: Mapping[str, Mapping], version: str) -> list[Assignment]:
    """Map each resident to one of ``populations`` (:func:`definitions`); a version holding only
    ``all`` is refused (its sentence says how to build population priors)."""
    if len(populations) < 2:
        raise UserError(f"Prior version {version} holds only the population 'all', so it cannot score "
                        f"for a household; {POPULATION_HINT}.")
    out = []
    for resident in household.residents:
        name = population_for(resident, populations)
        out.append(Assignment(resident, name, name == ALL))
    return out


def fallback_sentence(assignments: Sequence[Assignment], version: str) -> str | None:
    """One line naming the residents whom no population but ``all`` covers (None if there are none)."""
    names = [a.resident.title for a in assignments if a.fallback]
    if not names:
        return None
    verb = "is" if len(names) == 1 else "are"
    return (f"{', '.join(names)} {verb} in no population of prior version {version} but 'all', "
            f"so scored with 'all'.")


@dataclass
class Whose:
    """Whom one scene's risks are for: per object and type the resident who sets the prior and the
    population it comes from (indices into ``mapping`` and ``populations``; -1: unknown label)."""

    resident: np.ndarray
    population: np.ndarray
    mapping: list[dict]
    populations: tuple[str, ...]

    def name(self, k: int, a: int) -> str | None:
        return self.mapping[self.resident[k, a]]["name"] if self.resident[k, a] >= 0 else None

    def population_name(self, k: int, a: int) -> str | None:
        return self.populations[self.population[k, a]] if self.population[k, a] >= 0 else None

    def describe(self, k: int, a: int, accident_type: str, risk: float) -> str | None:
        """``fall 0.62 for Grandpa (81): home-65-plus`` (None for an unknown label)."""
        if self.resident[k, a] < 0:
            return None
        return describe(accident_type, risk, {**self.mapping[self.resident[k, a]],
                                              "population": self.population_name(k, a)})


class HouseholdPrior:
    """The estimator's prior (``estimator.graph.Prior``) for a household: per object and type the
    highest of the residents' risks, the resident who sets it, and the ``all`` population's pair φ.

    A resident's risk for an object comes from the most specific of the resident's populations
    whose share filter keeps the object (so an object a thin population has no reports of falls
    back to a broader one that has: ``home-under-5`` → ``under-5`` → ``home`` → ``all``). Only
    residents who keep the object compete; an object no resident keeps (``all`` excludes it too)
    stays excluded with the highest of their risks painted. Built once; lookups are by label."""

    def __init__(self, prior, household: Household):
        self.base = prior
        self.household = household
        populations = definitions(prior)
        self.assignments = assign(household, populations, prior.version)
        self.version = prior.version
        self.manifest = prior.manifest
        self.types = tuple(prior.types)
        self.surfaces = getattr(prior, "surfaces", None)    # roles are the version's (LabelTables reads them)
        chains = [[name for name in sorted(populations, key=lambda n: (specificity(populations[n]),
                                                                        -list(populations).index(n)), reverse=True)
                   if contains(populations[name], a.resident)] or [ALL] for a in self.assignments]
        self.populations = tuple(dict.fromkeys(name for chain in chains for name in chain))
        views = {name: prior.population(name) for name in self.populations}
        labels = sorted(set().union(*(set(v.object_risk["object"]) for v in views.values())))
        self.labels = labels
        self._index = {label: k for k, label in enumerate(labels)}
        n, t, r = len(labels), len(self.types), len(self.assignments)
        risk = {p: np.asarray(v.risk_matrix(labels), dtype=np.float64).reshape(n, t) for p, v in views.items()}
        status = {p: [v.is_excluded(label) for label in labels] for p, v in views.items()}
        kept = {p: np.array([not s[0] for s in status[p]], dtype=bool) & ~np.isnan(risk[p]).any(axis=1)
                for p in self.populations}
        # per resident and object: the first population of the resident's chain that keeps it
        pick = np.full((r, n), -1, dtype=np.int64)
        for i, chain in enumerate(chains):
            for name in reversed(chain):
                pick[i, kept[name]] = self.populations.index(name)
        stacked = np.stack([risk[p] for p in self.populations])                       # P × n × T
        keeps = pick >= 0                                                              # r × n
        own = np.array([self.populations.index(chain[-1]) for chain in chains], dtype=np.int64)  # broadest
        source = np.where(keeps, pick, own[:, None])                                   # r × n
        per = stacked[source, np.arange(n)[None, :]]                                   # r × n × T
        any_kept = keeps.any(axis=0)
        candidates = np.where(any_kept[None, :, None], np.where(keeps[:, :, None], per, -np.inf),
                              np.where(np.isnan(per), -np.inf, per))
        who = np.argmax(candidates, axis=0) if r else np.zeros((n, t), np.int64)     # first resident on ties
        best = np.take_along_axis(candidates, who[None], axis=0)[0] if r else np.full((n, t), -np.inf)
        unknown = ~np.isfinite(best)
        self._risk = np.where(unknown, np.nan, best)
        self._who = np.where(unknown, -1, who).astype(np.int64)
        self._population = np.where(unknown, -1, source[who, np.arange(n)[:, None]]).astype(np.int64) \
            if r else np.full((n, t), -1, np.int64)
        self._excluded = ~any_kept
        self._reason: list[str | None] = [None] * n
        for k in np.flatnonzero(self._excluded):
            self._reason[k] = status[self.populations[own[0]]][k][1] if r else UNKNOWN_REASON
        # LabelTables indexes the labels from here (estimator.scoring)
        self.object_risk = pd.DataFrame({"object": labels})

    # -- the estimator's prior calls ---------------------------------------------------------
    def _t(self, accident_type: str) -> int:
        if accident_type not in self.types:
            raise UserError(f"Accident type '{accident_type}' is not in prior version {self.version} "
                            f"(its types: {', '.join(self.types)}).")
        return self.types.index(accident_type)

    def _rows(self, labels: Sequence[str]) -> np.ndarray:
        return np.fromiter((self._index.get(label, -1) for label in labels), dtype=np.int64, count=len(labels))

    def risk(self, label: str, accident_type: str) -> float | None:
        k = self._index.get(label)
        if k is None or np.isnan(self._risk[k, self._t(accident_type)]):
            return None
        return float(self._risk[k, self._t(accident_type)])

    def is_excluded(self, label: str) -> tuple[bool, str | None]:
        k = self._index.get(label)
        if k is None:
            return True, UNKNOWN_REASON
        return bool(self._excluded[k]), self._reason[k]

    def risk_matrix(self, labels: Sequence[str]) -> np.ndarray:
        idx = self._rows(labels)
        out = np.full((len(idx), len(self.types)), np.nan)
        out[idx >= 0] = self._risk[idx[idx >= 0]]
        return out

    def phi_tensor(self, labels: Sequence[str]) -> np.ndarray:
        return self.base.phi_tensor(labels)

    def missing_phi(self, accident_type: str) -> float:
        return self.base.missing_phi(accident_type)

    # -- who a risk is for ---------------------------------------------------------------------
    def whose(self, labels: Sequence[str]) -> Whose:
        """For one scene's labels: the resident and population setting each risk (-1: unknown label)."""
        idx = self._rows(labels)
        resident = np.full((len(idx), len(self.types)), -1, dtype=np.int64)
        population = resident.copy()
        resident[idx >= 0] = self._who[idx[idx >= 0]]
        population[idx >= 0] = self._population[idx[idx >= 0]]
        return Whose(resident, population, self.mapping, self.populations)

    @property
    def mapping(self) -> list[dict]:
        """What a run records: each resident with their population (and whether it is the fallback)."""
        return [a.to_dict() for a in self.assignments]

    @property
    def params(self) -> dict:
        """The household part of the Scorer's parameters (``run.json``)."""
        return {"path": self.household.path, "residents": self.mapping, "phi_population": ALL,
                "rule": "max over residents; per object the resident's most specific population that keeps it"}


def describe(accident_type: str, risk: float, resident: Mapping) -> str:
    """``fall 0.62 for Grandpa (81): home-65-plus`` (``resident``: a row of ``HouseholdPrior.mapping``)."""
    return f"{accident_type} {risk:.2f} for {title(resident)}: {resident['population']}"


def title(resident: Mapping) -> str:
    """``Grandpa (81)`` from a mapping row."""
    return f"{resident['name']} ({float(resident['age']):g})"


# -- the ``all`` baseline beside a household's scores ----------------------------------------
def baseline_scorer(scorer):
    """A plain :class:`estimator.scoring.Scorer` of the household scorer's version for population
    ``all``: its primary mode and threshold, maps after propagation only (what the report sets beside
    the household's maps). Built once and kept on the household scorer."""
    cached = getattr(scorer, "_baseline_scorer", None)
    if cached is None:
        cached = Scorer(scorer.prior, modes=scorer.modes[:1], threshold=dict(scorer.threshold),
                        surfaces=scorer.surfaces, maps="none" if scorer.maps == "none" else "final",
                        epsilon=scorer.paper_params["epsilon"], tolerance=scorer.paper_params["tolerance"],
                        max_iterations=scorer.paper_params["max_iterations"], kappa=scorer.damped_params["kappa"])
        scorer._baseline_scorer = cached
    return cached


def with_baselines(scorer, scenes, score) -> Iterator:
    """``score(scenes)`` (the household scorer's results, in order), each result carrying
    ``baseline``: the same scene scored for ``all`` (reusing its centroids, so depth is not read twice)."""
    plain = baseline_scorer(scorer)
    pending: deque = deque()

    def feed():
        for scene in scenes:
            pending.append(scene)
            yield scene

    for result in score(feed()):
        scene = pending.popleft()
        cents = result.centroids
        objects = [replace(o, centroid_m=tuple(float(v) for v in cents[k])) if np.isfinite(cents[k]).all()
                   else replace(o, centroid_m=None) for k, o in enumerate(scene.objects)]
        result.baseline = plain.score(replace(scene, objects=objects, depth_m=None))
        yield result
