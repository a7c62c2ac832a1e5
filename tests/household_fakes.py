"""A prior version with populations (the interface of issue 11) built from dictionaries: the
``all`` view is a ``FakePrior``; ``population(name)`` returns the other views."""
from __future__ import annotations

import numpy as np

from estimator_fakes import KITCHEN, FakePrior

BUILTIN = {
    "all": {"name": "all", "locations": None, "age_min": None, "age_max": None, "sexes": None},
    "home": {"name": "home", "locations": ["home"], "age_min": None, "age_max": None, "sexes": None},
    "under-5": {"name": "under-5", "locations": None, "age_min": None, "age_max": 5.0, "sexes": None},
    "65-plus": {"name": "65-plus", "locations": None, "age_min": 65.0, "age_max": None, "sexes": None},
    "home-under-5": {"name": "home-under-5", "locations": ["home"], "age_min": None, "age_max": 5.0, "sexes": None},
    "home-65-plus": {"name": "home-65-plus", "locations": ["home"], "age_min": 65.0, "age_max": None, "sexes": None},
}


class ViewPrior(FakePrior):
    """A FakePrior whose ``risk_matrix`` gives NaN rows for unknown labels (the store's contract)."""

    def risk_matrix(self, labels):
        out = np.full((len(labels), len(self.types)), np.nan)
        for k, label in enumerate(labels):
            if label in self._risks:
                out[k] = [self._risks[label][a] for a in self.types]
        return out


class FakePopulationPrior(ViewPrior):
    """``views``: population name -> FakePrior (``all`` is this object itself)."""

    def __init__(self, base: FakePrior, views: dict[str, FakePrior], definitions: dict | None = None):
        super().__init__(base._risks, {p: v for p, v in base._pairs.items()}, k=base.k, types=base.types,
                         excluded=base._excluded, version=base.version)
        defs = {**BUILTIN, **(definitions or {})}
        names = ["all", *[n for n in views if n != "all"]]
        self.population_defs = {n: defs[n] for n in names}
        self.manifest["params"]["populations"] = list(self.population_defs.values())
        self._views = {"all": self, **views}

    @property
    def populations(self) -> tuple[str, ...]:
        return tuple(self.population_defs)

    def population(self, name: str):
        return self._views[name]


def _scaled(base: FakePrior, factors: dict[str, dict[str, float]], excluded=None, drop=()) -> FakePrior:
    risks = {o: {a: min(1.0, r[a] * factors.get(o, {}).get(a, 1.0)) for a in base.types}
             for o, r in base._risks.items() if o not in drop}
    return ViewPrior(risks, base._pairs, k=base.k, types=base.types,
                     excluded=base._excluded if excluded is None else excluded, version=base.version)


# toddlers: knives and stoves worse; older adults: falls from chairs and towels worse
UNDER_5 = _scaled(KITCHEN, {"knife": {"cut": 1.1}, "stove": {"fire": 1.3}}, excluded={})
OVER_65 = _scaled(KITCHEN, {"chair": {"fall": 1.1}, "towel": {"fall": 1.2}}, drop=("lamp",))
HOME = _scaled(KITCHEN, {"stove": {"fire": 1.05}})
POPULATED = FakePopulationPrior(KITCHEN, {"home": HOME, "under-5": UNDER_5, "65-plus": OVER_65,
                                          "home-under-5": UNDER_5, "home-65-plus": OVER_65})
ONLY_ALL = FakePopulationPrior(KITCHEN, {})


def publish_populated(priors_dir, prior: FakePopulationPrior = POPULATED, version: str = "v-populated") -> str:
    """Publish a fake prior with populations through the real store (one row set per population)."""
    import hashlib

    import pandas as pd
    import pyarrow as pa

    from priors.store import SCHEMAS, publish

    OBJECT_SCHEMA, PAIR_SCHEMA = SCHEMAS["object_risk"], SCHEMAS["pair_risk"]   # with the population column

    objects, pairs = [], []
    for name in prior.populations:
        view = prior.population(name)
        objects.append(view.object_risk.assign(population=name, count=1, total=3, share=0.1,
                                               risk_raw=view.object_risk["risk"]))
        pairs.append(view.pair_risk.assign(population=name, count=1, total=3))
    objects = pd.concat(objects, ignore_index=True).reindex(columns=OBJECT_SCHEMA.names)
    pairs = pd.concat(pairs, ignore_index=True).reindex(columns=PAIR_SCHEMA.names)
    manifest = {"version": version, "params": {"k": 1.0, "types": list(prior.types), "min_share": 0.005,
                                               "populations": list(prior.population_defs.values())},
                "smoothing": {}, "inputs": [], "reports": 1, "code_version": "test",
                "vocabulary": {"sha256": hashlib.sha256(b"vocab").hexdigest()}}
    publish(priors_dir, manifest, {"object_risk": pa.Table.from_pandas(objects, schema=OBJECT_SCHEMA, preserve_index=False),
                                   "pair_risk": pa.Table.from_pandas(pairs, schema=PAIR_SCHEMA, preserve_index=False)},
            b"vocab")
    return version
