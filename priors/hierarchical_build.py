"""``--smoothing hierarchical`` in a build: the counts tables → :mod:`priors.hierarchy` → per-row priors.

The SQL formula stays ``(count + strength·prior) / (total + strength)``; only the priors differ:
per (population, object, type) row the hierarchy's prior and strength (its family's), and per
(population, pair, type) row the pair's prior (``pair_row_priors``, joined by pair_risk.sql).
"""
from __future__ import annotations

import numpy as np
import pyarrow as pa

from priors import hierarchy
from priors.families import Families
from priors.populations import ALL
from priors.vocabulary import Vocabulary

PAIR_ROW_SCHEMA = pa.schema([("population", pa.string()), ("object_a", pa.string()), ("object_b", pa.string()),
                             ("accident_type", pa.string()), ("prior", pa.float64())])


def empty_pair_rows() -> pa.Table:
    return PAIR_ROW_SCHEMA.empty_table()


class HierarchicalBuild:
    """The fits of one build: ``object_priors`` first (every population), then ``pair_priors``."""

    def __init__(self, families: Families, vocabulary: Vocabulary, types: tuple[str, ...]):
        self.families, self.vocabulary, self.types = families, vocabulary, types
        self.fits: dict[str, hierarchy.Fit] = {}
        self.totals: dict[str, np.ndarray] = {}
        self.pair_fits: dict[str, dict] = {}

    def object_priors(self, counts: pa.Table, names: tuple[str, ...]) -> tuple[pa.Table, dict[str, dict]]:
        """``counts``: object_counts rows (population, object, accident_type, count, total) ordered by
        population, object, type, every population with every object × type. Returns the
        ``object_priors`` table and per population its smoothing record."""
        cols = counts.to_pydict()
        n_types = len(self.types)
        pop = np.asarray(cols["population"], dtype=object)
        first = pop == ALL
        self.objects = list(np.asarray(cols["object"], dtype=object)[first][::n_types])
        self.family, self.family_names = self.families.index(self.objects, self.vocabulary)
        self.index = {o: i for i, o in enumerate(self.objects)}
        c = np.asarray(cols["count"], dtype=np.float64)
        n = np.asarray(cols["total"], dtype=np.float64)
        prior, strength, records = np.empty(len(c)), np.empty(len(c)), {}
        for name in names:
            sel = pop == name
            count, total = c[sel].reshape(-1, n_types), n[sel].reshape(-1, n_types)[:, 0]
            if name == ALL:
                fit = hierarchy.fit_all(count, total, self.family, len(self.family_names))
                label = "product family"
            else:
                fit = hierarchy.fit_population(count, total, self.family, len(self.family_names), self.fits[ALL])
                label = "population all, moved by the population's family rate"
            self.fits[name], self.totals[name] = fit, total
            prior[sel] = fit.prior.ravel()
            strength[sel] = fit.object_strength.ravel()
            records[name] = fit.record(self.types, self.family_names, label)
        table = pa.table({"population": cols["population"], "object": cols["object"],
                          "accident_type": cols["accident_type"], "prior_mean": prior, "strength": strength})
        return table, records

    def object_families(self) -> dict[str, str | None]:
        return {o: (self.family_names[f] if f >= 0 else None) for o, f in zip(self.objects, self.family)}

    def pair_priors(self, pair_counts: pa.Table, names: tuple[str, ...]) -> tuple[pa.Table, dict[str, dict]]:
        """``pair_counts`` rows (population, object_a, object_b, accident_type, count, total) ordered
        by population, pair, type. Returns ``pair_row_priors`` and per population per type
        ``{strength, mix, shift, tau, shrink_to_objects, prior_mean}`` (the pair_priors rows)."""
        cols = pair_counts.to_pydict()
        n_types = len(self.types)
        pop = np.asarray(cols["population"], dtype=object)
        c = np.asarray(cols["count"], dtype=np.float64)
        n = np.asarray(cols["total"], dtype=np.float64)
        a_names = np.asarray(cols["object_a"], dtype=object)
        b_names = np.asarray(cols["object_b"], dtype=object)
        parts, records = [], {}
        parent_keys: dict[tuple[str, str], int] = {}
        for name in names:
            sel = np.flatnonzero(pop == name)
            rows = sel[::n_types]
            a = np.array([self.index[o] for o in a_names[rows]], dtype=np.int64)
            b = np.array([self.index[o] for o in b_names[rows]], dtype=np.int64)
            count, total = c[sel].reshape(-1, n_types), n[rows]
            fit = self.fits[name]
            if name == ALL:
                fitted = hierarchy.fit_pairs(count, total, a, b, fit, self.totals[name], self.family, len(self.family_names))
                parent_keys = {(x, y): i for i, (x, y) in enumerate(zip(a_names[rows], b_names[rows]))}
            else:
                parent = self.pair_fits[ALL]
                at = np.array([parent_keys.get((x, y), -1) for x, y in zip(a_names[rows], b_names[rows])], dtype=np.int64)
                unseen = hierarchy.combine(self.fits[ALL].risk[a], self.fits[ALL].risk[b], parent["mix"][None, :],
                                           shift=parent["shift"][None, :])
                parent_phi = np.where((at >= 0)[:, None], parent["risk"][np.maximum(at, 0)], unseen)
                fitted = hierarchy.fit_population_pairs(count, total, a, b, fit, self.fits[ALL], parent, parent_phi)
            self.pair_fits[name] = fitted
            parts.append(pa.table({"population": pop[sel].tolist(), "object_a": a_names[sel].tolist(),
                                   "object_b": b_names[sel].tolist(),
                                   "accident_type": np.asarray(cols["accident_type"], dtype=object)[sel].tolist(),
                                   "prior": fitted["prior"].ravel()}, schema=PAIR_ROW_SCHEMA))
            records[name] = {t: {"prior_mean": float(fit.base[i]), "strength": float(fitted["strength"][i]),
                                 "mix": float(fitted["mix"][i]), "shift": float(fitted["shift"][i]),
                                 "family_pair_tau": fitted["tau"][i],
                                 "shrink_to_objects": True} for i, t in enumerate(self.types)}
        table = pa.concat_tables(parts) if parts else empty_pair_rows()
        return table, records
