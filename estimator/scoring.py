"""Score scenes against one prior version: graph → propagation → heatmaps → decisions.

``Scorer`` is loaded once (it indexes the prior's labels into dense tables) and then scores one
frame's arrays at a time with :meth:`Scorer.score`, without touching disk, or many frames with
:meth:`Scorer.score_many` through the batched torch path. Nothing here writes files; see
``estimator.runs`` for that.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator, Mapping, Sequence

import numpy as np

from estimator import geometry, kernels
from estimator.decisions import THRESHOLD_QUANTILE, highest_activation, map_mean, prior_thresholds, read_thresholds
from estimator.graph import Prior, SceneGraph, build_graph
from estimator.heatmaps import Canvas
from estimator.propagation import (DAMPED_KAPPA, DEFAULT_MODES, MODES, PAPER_EPSILON,
                                   PAPER_MAX_ITERATIONS, PAPER_TOLERANCE, contributions, propagate_damped)
from estimator.scene import Scene
from priors.roles import load_roles
from warehouse.errors import UserError
from warehouse.files import sha256_file

# how each mode's maps are normalised: the paper's maps are relative, damped ones absolute
MAP_NORMALISATION = {"paper": "max", "damped": "none"}
MAP_CHOICES = ("all", "final", "none")
BACKENDS = ("auto", "torch", "frame")
DENSE_LABEL_LIMIT = 3000
# surfaces (priors.roles): "context" = they raise others, receive nothing, are not painted and never
# decide a scene; "paint" = treated like every other object (the behaviour before roles)
SURFACE_CHOICES = ("context", "paint")


@dataclass
class Edges:
    """Explanation edges of one scene and mode, as parallel arrays: neighbour ``source[k]`` raised
    ``target[k]`` (indices into ``Scene.objects``) for type ``types[type_index[k]]`` by
    ``contribution[k]``, over an edge of weight ``weight[k]``."""

    type_index: np.ndarray
    source: np.ndarray
    target: np.ndarray
    weight: np.ndarray
    contribution: np.ndarray

    @classmethod
    def empty(cls) -> "Edges":
        return cls(*(np.zeros(0, np.int64) for _ in range(3)), np.zeros(0), np.zeros(0))

    @classmethod
    def concat(cls, parts: list["Edges"]) -> "Edges":
        if not parts:
            return cls.empty()
        return cls(*(np.concatenate([getattr(p, f) for p in parts])
                     for f in ("type_index", "source", "target", "weight", "contribution")))

    def __len__(self) -> int:
        return len(self.source)


@dataclass
class ModeResult:
    """One propagation mode's outcome for one scene; arrays are (objects × types), NaN = excluded."""

    mode: str
    risk_initial: np.ndarray
    risk_final: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    heatmaps: dict[str, np.ndarray]
    heatmaps_initial: dict[str, np.ndarray]
    edges: Edges
    max_risk: dict[str, float]
    risky: dict[str, bool]
    scene_type: str | None


@dataclass
class SceneResult:
    """Everything scored for one scene, per mode (the first mode is the primary one)."""

    scene_id: str
    width: int
    height: int
    types: tuple[str, ...]
    threshold: dict[str, float]                  # per accident type
    objects: list
    prior: np.ndarray
    excluded: np.ndarray
    reasons: list[str | None]
    modes: dict[str, ModeResult]
    meta: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)   # the Scorer's parameters (recorded in run.json)
    centroids: np.ndarray | None = None          # objects × 3 metres (NaN: no valid depth)
    roles: list[str] | None = None               # per object: "object" | "surface" (priors.roles)
    whose: "Whose | None" = None                  # with a household: who sets each risk (estimator.household)
    baseline: "SceneResult | None" = None        # the same scene for population ``all`` (household runs)

    def role(self, k: int) -> str:
        return self.roles[k] if self.roles is not None else "object"

    @property
    def primary(self) -> ModeResult:
        return next(iter(self.modes.values()))

    def _mode(self, mode: str | None) -> ModeResult:
        if mode is None:
            return self.primary
        if mode not in self.modes:
            raise UserError(f"Mode {mode!r} was not scored for scene {self.scene_id}; scored: {', '.join(self.modes)}.")
        return self.modes[mode]

    def object_rows(self, mode: str | None = None) -> list[dict]:
        """One row per (object, type): the columns of ``objects.parquet`` (DESIGN §7)."""
        m = self._mode(mode)
        rows = []
        cents = self.centroids if self.centroids is not None else np.full((len(self.objects), 3), np.nan)
        for k, obj in enumerate(self.objects):
            x, y, z = (_num(v) for v in cents[k])
            for a, name in enumerate(self.types):
                rows.append({
                    "scene_id": self.scene_id, "object_id": obj.id, "label": obj.label, "accident_type": name,
                    "prior": _num(self.prior[k, a]), "risk_initial": _num(m.risk_initial[k, a]),
                    "risk_final": _num(m.risk_final[k, a]), "excluded": bool(self.excluded[k]),
                    "exclusion_reason": self.reasons[k], "depth_valid": bool(np.isfinite(cents[k]).all()),
                    "x": x, "y": y, "z": z, "role": self.role(k), "resident": self.resident(k, a),
                    "population": None if self.whose is None else self.whose.population_name(k, a),
                })
        return rows

    def scene_rows(self, mode: str | None = None) -> list[dict]:
        """One row per type: the columns of ``scenes.parquet`` (DESIGN §7) plus the scene's type."""
        m = self._mode(mode)
        return [{"scene_id": self.scene_id, "accident_type": name, "max_risk": m.max_risk[name],
                 "risky": m.risky[name], "scene_type": m.scene_type, "threshold": self.threshold[name],
                 "iterations": int(m.iterations[a]), "converged": bool(m.converged[a])}
                for a, name in enumerate(self.types)]

    def edge_rows(self, mode: str | None = None) -> list[dict]:
        """Explanation edges: the columns of ``edges.parquet`` (docs/architecture.md)."""
        e = self._mode(mode).edges
        ids = [o.id for o in self.objects]
        return [{"scene_id": self.scene_id, "accident_type": self.types[t], "from_object": ids[s],
                 "to_object": ids[d], "weight": w, "contribution": c}
                for t, s, d, w, c in zip(e.type_index.tolist(), e.source.tolist(), e.target.tolist(),
                                         e.weight.tolist(), e.contribution.tolist())]

    def resident(self, k: int, a: int) -> str | None:
        """The name of the resident who sets object ``k``'s risk of type ``a`` (None without a household)."""
        return None if self.whose is None else self.whose.name(k, a)

    def for_whom(self, object_id, accident_type: str) -> str | None:
        """Whom an object's risk is for: ``"fall 0.62 for Grandpa (81): home-65-plus"`` (its initial
        risk and the resident whose population sets it); None without a household or for an unknown label."""
        ids = [o.id for o in self.objects]
        if object_id not in ids:
            raise UserError(f"Scene {self.scene_id} has no object {object_id!r}.")
        if accident_type not in self.types:
            raise UserError(f"Accident type {accident_type!r} was not scored; scored: {', '.join(self.types)}.")
        k, a = ids.index(object_id), self.types.index(accident_type)
        return None if self.whose is None else self.whose.describe(k, a, accident_type, float(self.prior[k, a]))

    def explain(self, object_id, accident_type: str, mode: str | None = None) -> list[dict]:
        """Which neighbours raised ``object_id``'s risk of ``accident_type``, largest first."""
        e = self._mode(mode).edges
        ids = [o.id for o in self.objects]
        if object_id not in ids:
            raise UserError(f"Scene {self.scene_id} has no object {object_id!r}.")
        if accident_type not in self.types:
            raise UserError(f"Accident type {accident_type!r} was not scored; scored: {', '.join(self.types)}.")
        hits = np.flatnonzero((e.target == ids.index(object_id)) & (e.type_index == self.types.index(accident_type)))
        hits = hits[np.argsort(-e.contribution[hits], kind="stable")]
        return [{"from_object": ids[e.source[k]], "label": self.objects[e.source[k]].label,
                 "role": self.role(int(e.source[k])), "weight": float(e.weight[k]), "contribution": float(e.contribution[k])} for k in hits]


def _num(value) -> float | None:
    value = float(value)
    return None if np.isnan(value) else value


class LabelTables:
    """A prior's risks and pair φ indexed by label into dense arrays, so that a frame's graph is
    a few array lookups; it answers the same calls as the prior (``graph.Prior``)."""

    def __init__(self, prior: Prior):
        self.prior = prior
        self.version = prior.version
        self.types = tuple(prior.types)
        self._excluded: dict[str, tuple[bool, str | None]] = {}
        surfaces = getattr(prior, "surfaces", None)
        if surfaces is None:   # a prior without roles: the shipped table's surfaces
            surfaces = load_roles().surfaces
        self.surfaces = frozenset(surfaces)
        self._missing = np.array([prior.missing_phi(a) for a in self.types], dtype=np.float64)
        frame = getattr(prior, "object_risk", None)
        labels = sorted(set(frame["object"])) if frame is not None and "object" in frame else []
        self.dense = 0 < len(labels) <= DENSE_LABEL_LIMIT
        if self.dense:
            self.index = {label: k for k, label in enumerate(labels)}
            self.risk = np.asarray(prior.risk_matrix(labels), dtype=np.float64).reshape(len(labels), len(self.types))
            # the diagonal holds the version's φ for a same-label pair (the pair table never does)
            self.phi = np.asarray(prior.phi_tensor(labels), dtype=np.float64).reshape(len(self.types), len(labels), len(labels))

    def is_excluded(self, label: str) -> tuple[bool, str | None]:
        if label not in self._excluded:
            excluded, reason = self.prior.is_excluded(label)
            self._excluded[label] = (bool(excluded), reason)
        return self._excluded[label]

    def missing_phi(self, accident_type: str) -> float:
        return float(self._missing[self.types.index(accident_type)])

    def surface_mask(self, labels: Sequence[str]) -> np.ndarray:
        """Per label: whether its role is ``surface``."""
        surfaces = self.surfaces
        return np.fromiter((label in surfaces for label in labels), dtype=bool, count=len(labels))

    def prior_risk(self, labels: Sequence[str]) -> np.ndarray:
        """``R(o, a)`` for every label (rows of NaN for labels the prior does not know)."""
        out = np.full((len(labels), len(self.types)), np.nan)
        for k, label in enumerate(labels):
            if self.dense:
                if label in self.index:
                    out[k] = self.risk[self.index[label]]
            else:
                values = [self.prior.risk(label, a) for a in self.types]
                if all(v is not None for v in values):
                    out[k] = values
        return out

    def risk_matrix(self, labels: Sequence[str]) -> np.ndarray:
        if not self.dense:
            return self.prior.risk_matrix(labels)
        return self.risk[[self.index[label] for label in labels]]

    def phi_tensor(self, labels: Sequence[str]) -> np.ndarray:
        if not self.dense:
            return self.prior.phi_tensor(labels)
        idx = np.array([self.index[label] for label in labels], dtype=np.intp)
        return self.phi[:, idx[:, None], idx[None, :]]


@dataclass
class _Prepared:
    scene: Scene
    graph: SceneGraph
    weights: dict[str, np.ndarray]
    prior: np.ndarray
    excluded: np.ndarray
    reasons: list[str | None]
    centroids: np.ndarray
    surface: np.ndarray      # per object: role "surface"
    hidden: np.ndarray       # per object: surfaces under surfaces="context" (not painted, never decide)
    whose: object = None     # with a household: estimator.household.Whose


class Scorer:
    """Score scenes against one prior version: ``Scorer(prior).score(scene) -> SceneResult``.

    ``modes``: propagation modes, the first is the primary one (default ``damped`` then ``paper``,
    see docs/estimator.md); ``threshold``: a scene is risky for a type when its map (or, without
    maps, its riskiest object) exceeds the type's threshold: ``"prior"`` (per type, from the prior
    version: ``estimator.decisions.prior_thresholds``), a number (every type), a mapping type →
    number, or the path of a thresholds file (``homerisk evaluate --fit-thresholds``); ``maps``:
    which heatmaps to make (``"all"``: before and after propagation, ``"final"``, ``"none"``);
    ``surfaces``: ``"context"`` (surfaces raise others but receive nothing, are not painted and
    never decide a scene) or ``"paint"`` (surfaces are objects like any other).
    ``prior``: anything that answers the estimator's prior protocol (``estimator.graph.Prior``): a
    ``priors.store.PriorVersion``, or, to score for the people who live there, an
    ``estimator.household.HouseholdPrior`` (it also has ``base``, the version, and ``whose``): each
    object's initial risk is then the highest over the residents' population priors, and
    ``SceneResult.whose`` says whose.
    """

    def __init__(self, prior: Prior, modes: Sequence[str] = DEFAULT_MODES, threshold="prior", *,
                 maps: str = "all", epsilon: float = PAPER_EPSILON, tolerance: float = PAPER_TOLERANCE,
                 max_iterations: int = PAPER_MAX_ITERATIONS, kappa: float = DAMPED_KAPPA,
                 surfaces: str = "context"):
        modes = tuple(dict.fromkeys(modes))
        unknown = [m for m in modes if m not in MODES]
        if not modes or unknown:
            raise UserError(f"Unknown propagation mode {', '.join(unknown) or '(none given)'}; choose from {', '.join(MODES)}.")
        if surfaces not in SURFACE_CHOICES:
            raise UserError(f"Unknown surfaces choice {surfaces!r}; choose from {', '.join(SURFACE_CHOICES)}.")
        if maps not in MAP_CHOICES:
            raise UserError(f"Unknown heatmap choice {maps!r}; choose from {', '.join(MAP_CHOICES)}.")
        if kappa <= 0:
            raise UserError(f"The damping kappa must be positive, not {kappa}.")
        self.household = prior if callable(getattr(prior, "whose", None)) else None   # a HouseholdPrior
        self.prior = prior.base if self.household is not None else prior     # the version (thresholds, baseline)
        self.tables = LabelTables(prior)
        self.types = self.tables.types
        self.modes = modes
        self.surfaces = surfaces
        self.threshold, self._threshold_record = self._thresholds(threshold)
        self.maps = maps
        self.paper_params = {"epsilon": float(epsilon), "tolerance": float(tolerance), "max_iterations": int(max_iterations)}
        self.damped_params = {"kappa": float(kappa)}
        self._params = self.params
        if "paper" in modes:   # compile (or load from numba's cache) now, not on the first frame
            kernels.paper_kernel(np.zeros((1, 2)), np.zeros((1, 2, 2)), 1e-8, 1e-4, 1)
        geometry.warm_up()   # the centroid kernel, likewise

    @property
    def params(self) -> dict:
        """The parameters that determine the scores (for a run's ``run.json``)."""
        params = {"modes": list(self.modes), **self._threshold_record, "maps": self.maps,
                  "surfaces": self.surfaces, "surface_classes": sorted(self.tables.surfaces),
                  "types": list(self.types), "paper": dict(self.paper_params), "damped": dict(self.damped_params),
                  "map_normalisation": {m: MAP_NORMALISATION[m] for m in self.modes}, "sigma_px": 3.0}
        if self.household is not None:
            params["household"] = self.household.params
        return params

    def _thresholds(self, spec) -> tuple[dict[str, float], dict]:
        """Per-type thresholds and what ``run.json`` records of them (``threshold`` stays the single
        number when one was given, else null; ``thresholds`` per type; ``threshold_rule``)."""
        types = self.types
        if isinstance(spec, str) and spec == "prior":
            values = prior_thresholds(self.prior, self.tables.surfaces if self.surfaces == "context" else ())
            return values, {"threshold": None, "thresholds": values, "threshold_rule": f"prior quantile {THRESHOLD_QUANTILE}"}
        if isinstance(spec, (str, Path)):
            data = read_thresholds(spec, types)
            values = {t: float(data["thresholds"][t]) for t in types}
            return values, {"threshold": None, "thresholds": values, "threshold_rule": "file",
                            "thresholds_file": {"path": str(Path(spec).resolve()), "sha256": sha256_file(Path(spec)),
                                                **{k: data[k] for k in ("annotations", "mode", "run", "cross_validated") if k in data}}}
        if isinstance(spec, Mapping):
            missing = [t for t in types if t not in spec]
            if missing:
                raise UserError(f"No threshold given for {', '.join(missing)}.")
            values = {t: float(spec[t]) for t in types}
            rule = "given"
        else:
            values = {t: float(spec) for t in types}
            rule = "uniform"
        bad = [f"{t} {v}" for t, v in values.items() if not 0.0 <= v <= 1.0]
        if bad:
            raise UserError(f"The threshold {', '.join(bad)} is outside [0, 1].")
        return values, {"threshold": values[types[0]] if rule == "uniform" and types else None,
                        "thresholds": values, "threshold_rule": rule}

    # -- one frame -------------------------------------------------------------------------
    def score(self, scene: Scene) -> SceneResult:
        """Score one frame's arrays (no disk I/O)."""
        prepared = self._prepare(scene)
        return self._finish(prepared, {m: self._propagate_frame(prepared, m) for m in self.modes})

    # -- many frames -----------------------------------------------------------------------
    def score_many(self, scenes: Iterable[Scene], *, backend: str = "auto", batch_size: int = 64,
                   device=None) -> list[SceneResult]:
        """Score many scenes, propagating each chunk of ``batch_size`` scenes in one batch."""
        return list(self.iter_score_many(scenes, backend=backend, batch_size=batch_size, device=device))

    def iter_score_many(self, scenes: Iterable[Scene], *, backend: str = "auto", batch_size: int = 64,
                        device=None) -> Iterator[SceneResult]:
        """Like :meth:`score_many`, yielding results chunk by chunk (for long runs)."""
        if backend not in BACKENDS:
            raise UserError(f"Unknown backend {backend!r}; choose from {', '.join(BACKENDS)}.")
        chunk: list[_Prepared] = []
        for scene in scenes:
            chunk.append(self._prepare(scene))
            if len(chunk) >= batch_size:
                yield from self._score_chunk(chunk, backend, device)
                chunk = []
        if chunk:
            yield from self._score_chunk(chunk, backend, device)

    def _score_chunk(self, chunk: list[_Prepared], backend: str, device) -> Iterator[SceneResult]:
        import torch  # lazy: torch (~1 s to import) only where a batch is scored

        from estimator import batched

        per_mode: dict[str, list] = {}
        for mode in self.modes:
            use_torch = backend == "torch" or (backend == "auto" and (mode == "damped" or torch.cuda.is_available()))
            if not use_torch:
                per_mode[mode] = [self._propagate_frame(p, mode) for p in chunk]
                continue
            batch = batched.pad([p.graph.prior_risk for p in chunk], [p.weights[mode] for p in chunk], device=device)
            params = self.paper_params if mode == "paper" else self.damped_params
            out = batched.propagate_batched(mode, batch, **params)
            results = []
            for b, p in enumerate(chunk):
                initial, final = out.scene(b, p.graph.n)
                results.append((initial, final, out.iterations[b].cpu().numpy(), out.converged[b].cpu().numpy()))
            per_mode[mode] = results
        for k, p in enumerate(chunk):
            yield self._finish(p, {m: per_mode[m][k] for m in self.modes})

    # -- steps -----------------------------------------------------------------------------
    def _prepare(self, scene: Scene) -> _Prepared:
        _validate(scene)
        labels = scene.labels
        status = [self.tables.is_excluded(label) for label in labels]
        excluded = np.array([s[0] for s in status], dtype=bool)
        centroids = _centroids(scene)
        located = np.isfinite(centroids).all(axis=1).tolist()   # one call, not one per object
        graph = build_graph(labels, [c if ok else None for c, ok in zip(centroids, located)], self.tables, excluded)
        weights = {m: graph.weights(m) for m in self.modes}
        whose = self.household.whose(labels) if self.household is not None else None
        surface = self.tables.surface_mask(labels)
        hidden = surface if self.surfaces == "context" else np.zeros(len(labels), dtype=bool)
        receivers = hidden[graph.nodes]
        if receivers.any():   # surfaces receive no context: no edge into them (every mode, every backend)
            for w in weights.values():
                w[:, receivers, :] = 0.0
        return _Prepared(scene, graph, weights, self.tables.prior_risk(labels), excluded, [s[1] for s in status],
                         centroids, surface, hidden, whose)

    def _propagate_frame(self, p: _Prepared, mode: str):
        """(initial (n, T), final (n, T), iterations (T,), converged (T,)) for one scene."""
        g, w = p.graph, p.weights[mode]
        if mode == "paper":
            initial, final, iterations, converged = kernels.paper_kernel(
                np.ascontiguousarray(g.prior_risk.T), np.ascontiguousarray(w), self.paper_params["epsilon"],
                self.paper_params["tolerance"], self.paper_params["max_iterations"])
            return initial.T, final.T, iterations, converged
        runs = [propagate_damped(g.prior_risk[:, a], w[a], **self.damped_params) for a in range(len(self.types))]
        final = np.stack([r.final for r in runs], axis=1) if runs else np.zeros((g.n, 0))
        t = len(self.types)
        return g.prior_risk.copy(), final.reshape(g.n, t), np.ones(t, np.int64), np.ones(t, bool)

    def _finish(self, p: _Prepared, propagated: dict) -> SceneResult:
        scene, g = p.scene, p.graph
        n_obj, t = len(scene.objects), len(self.types)
        # the painted objects: known labels, surfaces left out under surfaces="context"
        known = np.flatnonzero(~np.isnan(p.prior).any(axis=1) & ~p.hidden) if n_obj else np.zeros(0, np.int64)
        hide = p.hidden.any()
        boxes, painted = _boxes(scene, known)
        has_maps = self.maps != "none" and scene.width > 0 and scene.height > 0
        canvas = Canvas(scene.instance_map, n_obj, shape=(scene.height, scene.width), boxes=boxes) if has_maps else None
        modes = {}
        for mode in self.modes:
            initial_n, final_n, iterations, converged = propagated[mode]
            # excluded objects take no part in propagation and keep their prior (NaN: unknown label)
            initial, final = p.prior.copy(), p.prior.copy()
            initial[g.nodes], final[g.nodes] = initial_n, final_n
            paint_final, paint_initial = final, initial
            if hide:   # surfaces give context only: not on the maps
                paint_final, paint_initial = final.copy(), initial.copy()
                paint_final[p.hidden], paint_initial[p.hidden] = np.nan, np.nan
            how = MAP_NORMALISATION[mode]
            maps, maps_initial, peaks, means = {}, {}, {}, {}
            if canvas is not None:
                for a, name in enumerate(self.types):
                    maps[name], peaks[name] = canvas.heatmap_peak(paint_final[:, a], how)
                    if how == "max":   # every paper map peaks at 1, so its tie-break mean is asked:
                        means[name] = map_mean(maps[name])   # now, while the map is still in cache
                    if self.maps == "all":
                        maps_initial[name] = canvas.heatmap(paint_initial[:, a], how)
            max_risk, risky, scene_type = self._decide(maps if painted else {}, peaks, final, known, g.n, means)
            w = p.weights[mode]   # every type's contributions in one call (fixed cost per frame)
            c = contributions(mode, initial_n.T, final_n.T, w, **(self.damped_params if mode == "damped" else {}))
            a, i, j = np.nonzero(c > 0)
            edges = Edges(a.astype(np.int64), g.nodes[j], g.nodes[i], w[a, i, j], c[a, i, j])
            modes[mode] = ModeResult(mode, initial, final, np.asarray(iterations), np.asarray(converged, dtype=bool),
                                     maps, maps_initial, edges, max_risk, risky, scene_type)
        return SceneResult(scene.scene_id, scene.width, scene.height, self.types, self.threshold, list(scene.objects),
                           p.prior, p.excluded, p.reasons, modes, dict(scene.meta), self._params, p.centroids,
                           ["surface" if v else "object" for v in p.surface.tolist()], p.whose)

    def _decide(self, maps: dict, peaks: dict, final: np.ndarray, known: np.ndarray, nodes: int,
                means: dict | None = None):
        """``max_risk``, ``risky`` per type and the scene's type for one mode.

        The activation of a type is its map's maximum, or without a painted map its riskiest
        object's final risk. A scene with no object left to propagate (none, or all excluded or
        unknown) has activation 0 for every type, is risky for none and has no type: the paper's
        maps are divided by their maximum, so an excluded object alone would otherwise make it
        "risky". The type follows ``estimator.decisions.highest_activation`` (ties: highest mean).
        """
        if nodes == 0 or not len(known):
            return {name: 0.0 for name in self.types}, {name: False for name in self.types}, None
        if maps:
            max_risk = {name: peaks[name] for name in self.types}
            known_means = means or {}
            mean = lambda name: known_means[name] if name in known_means else map_mean(maps[name])   # noqa: E731
        else:
            kept = final[known]
            max_risk = {name: float(np.nanmax(kept[:, a])) for a, name in enumerate(self.types)}
            mean = lambda name: float(np.nanmean(kept[:, self.types.index(name)]))   # noqa: E731
        risky = {name: value > self.threshold[name] for name, value in max_risk.items()}
        return max_risk, risky, highest_activation(self.types, max_risk, mean)


def final_risks(result: SceneResult, mode: str, types: Sequence[str] | None = None) -> dict[str, list[float]]:
    """Each object's final risk per type in ``mode``, as painted (unknown labels: 0)."""
    m = result._mode(mode)
    return {a: np.nan_to_num(m.risk_final[:, result.types.index(a)], nan=0.0).tolist() for a in (types or result.types)}


def heatmaps_after(result: SceneResult, mode: str, types: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """The maps after propagation in ``mode``, per type."""
    m = result._mode(mode)
    return {a: m.heatmaps[a] for a in (types or result.types)}


def _centroids(scene: Scene) -> np.ndarray:
    """Objects × 3: ``centroid_m`` where given, else from the depth map (median of the mask's
    valid back-projected pixels, ``estimator.geometry``), else NaN."""
    n = len(scene.objects)
    out = np.full((n, 3), np.nan)
    missing = []
    for k, obj in enumerate(scene.objects):
        if obj.centroid_m is not None:
            out[k] = obj.centroid_m
        else:
            missing.append(k)
    if missing and scene.instance_map is not None and scene.depth_m is not None and scene.intrinsics is not None:
        computed, _ = geometry.object_centroids(scene.instance_map, scene.depth_m, scene.intrinsics, n)
        out[missing] = computed[missing]
    return out


def _boxes(scene: Scene, nodes: np.ndarray) -> tuple[list, bool]:
    """Objects (among ``nodes``, the painted ones) to paint as their bbox, and whether any gets painted."""
    objects = scene.objects
    unsure = [k for k in nodes if objects[k].pixels <= 0]
    if scene.instance_map is None:
        has_mask = set()
    elif unsure:
        counts = np.bincount(scene.instance_map.ravel(), minlength=len(objects) + 1)
        has_mask = {k for k in nodes if counts[k + 1] > 0}
    else:
        has_mask = set(int(k) for k in nodes)
    boxes = [(int(k), tuple(objects[k].bbox)) for k in nodes if k not in has_mask and objects[k].bbox is not None]
    return boxes, bool(has_mask or boxes)


def _validate(scene: Scene) -> None:
    """One clear sentence for arrays that do not fit the scene."""
    h, w = scene.height, scene.width
    for name, array, tail in (("instance map", scene.instance_map, ()), ("depth map", scene.depth_m, ()),
                              ("RGB image", scene.rgb, (3,))):
        if array is not None and tuple(array.shape) != (h, w, *tail):
            want = "×".join(str(v) for v in (h, w, *tail))
            raise UserError(f"Scene {scene.scene_id}: the {name} is {'×'.join(map(str, array.shape))}, "
                            f"but the scene is {want}.")
    inst = scene.instance_map
    if inst is not None:
        if not np.issubdtype(inst.dtype, np.integer):
            raise UserError(f"Scene {scene.scene_id}: the instance map must hold integer ids, not {inst.dtype}.")
        if inst.size and (int(inst.max()) > len(scene.objects) or int(inst.min()) < 0):
            raise UserError(f"Scene {scene.scene_id}: the instance map holds ids outside 0..{len(scene.objects)} "
                            f"(one per object).")
