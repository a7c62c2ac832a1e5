"""Prior quality: k-fold cross-validation of the priors as predictions of unseen reports.

Every held-out (report, object, type) case is predicted from counts on the other folds and scored
(log-loss, Brier, calibration) for each smoothing mode and two baselines: the raw ratio
``count/total`` (the type's base rate where total is 0) and the base rate alone. Held-out reports
with two or more objects also give (pair, type) cases for the pair modes.
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
import pyarrow as pa

from priors import hierarchy, oracle, smoothing
from priors.build import normalise_params, prepare_facts
from priors.families import Families, load_families
from priors.inputs import connect_warehouse, register_table, select_inputs
from priors.losses import counts as _counts, log_loss
from priors.populations import ALL, Population, load_populations
from priors.queries import sql
from priors.store import PriorStore
from priors.vocabulary import Vocabulary, load_vocabulary
from warehouse.errors import UserError

BINS = 10
OBJECT_MODES = ("laplace", "empirical-bayes", "hierarchical", "raw", "base_rate")
PAIR_MODES = ("laplace", "shrunk", "shrunk/empirical-bayes", "hierarchical", "singles", "raw", "base_rate")
SUPPORT_EDGES = (0, 1, 3, 5, 10, 20, 40, 80, 160)   # bins of an object's training-fold total(o)
SUPPORT_MODES = ("laplace", "empirical-bayes", "hierarchical", "base_rate")


def load_cases(con, types: tuple[str, ...], folds: int, seed: int):
    """Arrays from the temp tables of select_inputs: incidence (report, object), folds, Y[report, type]."""
    register_table(con, "type_priors", pa.table({"accident_type": list(types), "position": list(range(len(types)))}))
    con.execute("create or replace temp table evaluation_reports as " + sql("evaluation_reports"), [str(seed), int(folds)])
    con.execute("create or replace temp table evaluation_incidence as " + sql("evaluation_incidence"))
    inc = con.sql("select report_index, object_index from evaluation_incidence order by report_index, object_index").to_arrow_table()
    objects = [r[0] for r in con.sql("select distinct object from evaluation_incidence order by object").fetchall()]
    typ = con.sql(sql("evaluation_types")).to_arrow_table()
    folds_of = con.sql("select fold from evaluation_reports order by report_index").to_arrow_table()
    fold = folds_of.column("fold").to_numpy().astype(np.int64)
    y = np.zeros((len(fold), len(types)), dtype=np.float64)
    if typ.num_rows:
        y[typ.column("report_index").to_numpy(), typ.column("type_index").to_numpy()] = 1.0
    return (inc.column("report_index").to_numpy().astype(np.int64), inc.column("object_index").to_numpy().astype(np.int64),
            objects, fold, y)


def pair_incidence(inc_report: np.ndarray, inc_object: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(report, object_a, object_b) for every two distinct objects of a report (a < b), vectorised.
    Incidence must be sorted by report (the SQL orders it)."""
    starts = np.flatnonzero(np.r_[True, inc_report[1:] != inc_report[:-1]])
    sizes = np.diff(np.r_[starts, len(inc_report)])
    reports, a_list, b_list = [], [], []
    for size in np.unique(sizes[sizes >= 2]):
        group_starts = starts[sizes == size]
        ia, ib = np.triu_indices(size, k=1)
        rows_a = (group_starts[:, None] + ia[None, :]).ravel()
        rows_b = (group_starts[:, None] + ib[None, :]).ravel()
        reports.append(inc_report[rows_a])
        a_list.append(inc_object[rows_a])
        b_list.append(inc_object[rows_b])
    if not reports:
        empty = np.empty(0, dtype=np.int64)
        return empty, empty, empty
    a, b = np.concatenate(a_list), np.concatenate(b_list)
    return np.concatenate(reports), np.minimum(a, b), np.maximum(a, b)


def pair_cases(inc_report: np.ndarray, inc_object: np.ndarray, n_objects: int):
    """:func:`pair_incidence` with each case's pair numbered: ``(report, object_a, object_b, pair_id,
    n_pairs)``, ``pair_id`` in 0..n_pairs-1 in the order of (object_a, object_b)."""
    pr, pa_, pb = pair_incidence(inc_report, inc_object)
    if not len(pr):
        return pr, pa_, pb, np.empty(0, np.int64), 0
    uniq, pair_id = np.unique(pa_ * max(n_objects, 1) + pb, return_inverse=True)
    return pr, pa_, pb, pair_id, len(uniq)


def cross_validate(inc_report, inc_object, n_objects, fold, y, *, k: float, folds: int,
                   family: np.ndarray | None = None, n_families: int = 0) -> dict[str, dict]:
    """Predictions of every held-out case per mode: ``{"objects": {mode: p[cases, T]}, "pairs": {...},
    "y_objects": y[cases, T], "y_pairs": ..., "fitted": per fold strengths}``. ``family`` [objects]
    (index, -1 = none) is the product family of each object for ``hierarchical``."""
    n_types = y.shape[1]
    family = np.full(n_objects, -1, dtype=np.int64) if family is None else family
    pr, pa_, pb, pair_id, n_pairs = pair_cases(inc_report, inc_object, n_objects)
    out_obj = {m: [] for m in OBJECT_MODES}
    out_pair = {m: [] for m in PAIR_MODES}
    y_obj, y_pair, fitted, support, case_objects = [], [], [], [], []
    inc_fold, pair_fold = fold[inc_report], fold[pr]
    pair_a_of = np.zeros(n_pairs, dtype=np.int64)
    pair_b_of = np.zeros(n_pairs, dtype=np.int64)
    pair_a_of[pair_id], pair_b_of[pair_id] = pa_, pb
    for f in range(folds):
        train, test = inc_fold != f, inc_fold == f
        count, total = _counts(inc_object[train], y[inc_report[train]], n_objects)
        base = np.array([smoothing.pooled_rate(count[:, t], total) for t in range(n_types)])
        strength = np.array([smoothing.fit_strength(count[:, t], total, base[t]) for t in range(n_types)])
        c, n = count[inc_object[test]], total[inc_object[test]][:, None]
        lap = smoothing.smooth(c, n, 1.0 / n_types, k * n_types)
        eb = smoothing.smooth(c, n, base[None, :], strength[None, :])
        tree = hierarchy.fit_all(count, total, family, n_families)
        out_obj["laplace"].append(lap)
        out_obj["empirical-bayes"].append(eb)
        out_obj["hierarchical"].append(tree.risk[inc_object[test]])
        out_obj["raw"].append(np.where(n > 0, c / np.maximum(n, 1), base[None, :]))
        out_obj["base_rate"].append(np.broadcast_to(base, c.shape).copy())
        y_obj.append(y[inc_report[test]])
        support.append(total[inc_object[test]])
        case_objects.append(inc_object[test])
        fold_fit = {"base_rate": base.tolist(), "strength": strength.tolist(),
                    "hierarchical": {"family_strength": tree.family_strength.tolist(), "strength": tree.strength.tolist(),
                                     "family_blend": tree.blend.tolist()}}
        if len(pr):
            ptrain, ptest = pair_fold != f, pair_fold == f
            pcount, ptotal = _counts(pair_id[ptrain], y[pr[ptrain]], n_pairs)
            lap_single = smoothing.smooth(count, total[:, None], 1.0 / n_types, k * n_types)
            eb_single = smoothing.smooth(count, total[:, None], base[None, :], strength[None, :])
            q_lap_train = (lap_single[pa_[ptrain]] + lap_single[pb[ptrain]]) / 2
            q_eb_train = (eb_single[pa_[ptrain]] + eb_single[pb[ptrain]]) / 2
            # strengths fitted on the training pairs (one row per distinct pair, its prior from its objects)
            first = np.unique(pair_id[ptrain], return_index=True)
            ids, idx = first
            s_lap = np.array([smoothing.fit_strength(pcount[ids, t], ptotal[ids], q_lap_train[idx, t]) for t in range(n_types)])
            s_eb = np.array([smoothing.fit_strength(pcount[ids, t], ptotal[ids], q_eb_train[idx, t]) for t in range(n_types)])
            pc, pn = pcount[pair_id[ptest]], ptotal[pair_id[ptest]][:, None]
            q_lap = (lap_single[pa_[ptest]] + lap_single[pb[ptest]]) / 2
            q_eb = (eb_single[pa_[ptest]] + eb_single[pb[ptest]]) / 2
            out_pair["laplace"].append(smoothing.smooth(pc, pn, 1.0 / n_types, k * n_types))
            out_pair["shrunk"].append(smoothing.smooth(pc, pn, q_lap, s_lap[None, :]))
            out_pair["shrunk/empirical-bayes"].append(smoothing.smooth(pc, pn, q_eb, s_eb[None, :]))
            pairs_fit = _pair_fit(pcount, ptotal, ids, pair_a_of, pair_b_of, tree, total, family, n_families)
            out_pair["hierarchical"].append(pairs_fit["risk_of"](pair_id[ptest], pa_[ptest], pb[ptest]))
            out_pair["singles"].append(q_lap)
            out_pair["raw"].append(np.where(pn > 0, pc / np.maximum(pn, 1), base[None, :]))
            out_pair["base_rate"].append(np.broadcast_to(base, pc.shape).copy())
            y_pair.append(y[pr[ptest]])
            fold_fit.update(pair_strength_shrunk=s_lap.tolist(), pair_strength_shrunk_eb=s_eb.tolist(),
                            pair_hierarchical={k: pairs_fit[k].tolist() for k in ("strength", "mix", "shift", "tau")})
        fitted.append(fold_fit)
    stack = lambda parts, width: np.concatenate(parts) if parts else np.empty((0, width))
    return {"objects": {m: stack(v, n_types) for m, v in out_obj.items()},
            "pairs": {m: stack(v, n_types) for m, v in out_pair.items()},
            "y_objects": stack(y_obj, n_types), "y_pairs": stack(y_pair, n_types), "fitted": fitted,
            "support": np.concatenate(support) if support else np.empty(0),
            "case_objects": np.concatenate(case_objects) if case_objects else np.empty(0, np.int64)}


def _pair_fit(pcount, ptotal, ids, pair_a_of, pair_b_of, tree, total, family, n_families) -> dict:
    """The hierarchical pair fit on the training pairs ``ids`` (distinct pair ids), with
    ``risk_of(pair_ids, a, b)``: φ of held-out cases (a pair unseen in training: its prior)."""
    fitted = hierarchy.fit_pairs(pcount[ids], ptotal[ids], pair_a_of[ids], pair_b_of[ids], tree, total, family, n_families)
    return _held_out(fitted, ids, len(pair_a_of),
                     lambda pair_ids, a, b: hierarchy.combine(tree.risk[a], tree.risk[b], fitted["mix"][None, :],
                                                              shift=fitted["shift"][None, :]))


def _population_pair_fit(pcount, ptotal, ids, pair_a_of, pair_b_of, tree, all_tree, all_pairs) -> dict:
    """:func:`_pair_fit` for a population below ``all`` (``all_pairs``: ``all``'s :func:`_pair_fit`)."""
    a, b = pair_a_of[ids], pair_b_of[ids]
    fitted = hierarchy.fit_population_pairs(pcount[ids], ptotal[ids], a, b, tree, all_tree, all_pairs,
                                            all_pairs["risk_of"](ids, a, b))
    mix = fitted["mix"][None, :]

    def unseen(pair_ids, a_test, b_test):
        return hierarchy.expit(hierarchy.logit(all_pairs["risk_of"](pair_ids, a_test, b_test))
                               + hierarchy.logit(hierarchy.combine(tree.risk[a_test], tree.risk[b_test], mix))
                               - hierarchy.logit(hierarchy.combine(all_tree.risk[a_test], all_tree.risk[b_test], mix)))

    return _held_out(fitted, ids, len(pair_a_of), unseen)


def _held_out(fitted: dict, ids: np.ndarray, n_pairs: int, unseen) -> dict:
    """``fitted`` (rows = the training pairs ``ids``) with ``risk_of(pair_ids, a, b)``: the fitted φ of
    a training pair, ``unseen(pair_ids, a, b)`` for the others."""
    row = np.full(n_pairs, -1, dtype=np.int64)
    row[ids] = np.arange(len(ids))

    def risk_of(pair_ids, a, b):
        r = row[pair_ids]
        return np.where((r >= 0)[:, None], fitted["risk"][np.maximum(r, 0)], unseen(pair_ids, a, b))

    return {**fitted, "risk_of": risk_of}


POPULATION_MODES = ("population/hierarchical", "population/empirical-bayes", "population/empirical-bayes-flat",
                    "population/laplace", "population/raw", "all/hierarchical", "all/empirical-bayes", "all/laplace",
                    "base_rate")
POPULATION_PAIR_MODES = ("population/hierarchical", "population/shrunk/empirical-bayes", "population/laplace",
                         "all/hierarchical", "all/shrunk/empirical-bayes", "base_rate")


def population_cross_validate(inc_report, inc_object, n_objects, fold, y, member, *, k: float, folds: int,
                              family: np.ndarray | None = None, n_families: int = 0) -> dict:
    """Held-out predictions for the (report, object) and (report, pair) cases of a population's own
    reports (``member[report]``), per mode of :data:`POPULATION_MODES` and :data:`POPULATION_PAIR_MODES`:
    the population's priors fitted on its training reports only (``hierarchical`` = below ``all``'s
    hierarchy, :func:`priors.hierarchy.fit_population`; ``empirical-bayes`` = shrunk towards the
    ``all`` empirical-Bayes risk of the object with a strength fitted by marginal likelihood; ``-flat``
    towards the population's own base rate; ``laplace`` = the paper's formula; ``raw``) against the
    ``all`` priors fitted on every training report. Pairs: the population's pairs shrunk towards its
    own single risks (``shrunk/empirical-bayes``) or by the hierarchy, against ``all``'s pair priors.
    Same folds as :func:`cross_validate`."""
    n_types = y.shape[1]
    family = np.full(n_objects, -1, dtype=np.int64) if family is None else family
    out = {m: [] for m in POPULATION_MODES}
    out_pair = {m: [] for m in POPULATION_PAIR_MODES}
    y_out, y_pair = [], []
    inc_fold, inc_member = fold[inc_report], member[inc_report]
    pr, pa_, pb, pair_id, n_pairs = pair_cases(inc_report, inc_object, n_objects)
    pair_a_of, pair_b_of = np.zeros(n_pairs, dtype=np.int64), np.zeros(n_pairs, dtype=np.int64)
    pair_a_of[pair_id], pair_b_of[pair_id] = pa_, pb
    pair_fold, pair_member = fold[pr], member[pr]
    for f in range(folds):
        train, test = inc_fold != f, (inc_fold == f) & inc_member
        count, total = _counts(inc_object[train], y[inc_report[train]], n_objects)
        ptrain = train & inc_member
        pcount, ptotal = _counts(inc_object[ptrain], y[inc_report[ptrain]], n_objects)
        base = np.array([smoothing.pooled_rate(count[:, t], total) for t in range(n_types)])
        strength = np.array([smoothing.fit_strength(count[:, t], total, base[t]) for t in range(n_types)])
        all_eb = smoothing.smooth(count, total[:, None], base[None, :], strength[None, :])      # objects × T
        pbase = np.array([smoothing.pooled_rate(pcount[:, t], ptotal) for t in range(n_types)])
        h_strength = np.array([smoothing.fit_strength(pcount[:, t], ptotal, all_eb[:, t]) for t in range(n_types)])
        f_strength = np.array([smoothing.fit_strength(pcount[:, t], ptotal, pbase[t]) for t in range(n_types)])
        all_tree = hierarchy.fit_all(count, total, family, n_families)
        pop_tree = hierarchy.fit_population(pcount, ptotal, family, n_families, all_tree)
        pop_eb = smoothing.smooth(pcount, ptotal[:, None], all_eb, h_strength[None, :])
        objs = inc_object[test]
        c, n = pcount[objs], ptotal[objs][:, None]
        out["population/hierarchical"].append(pop_tree.risk[objs])
        out["population/empirical-bayes"].append(pop_eb[objs])
        out["population/empirical-bayes-flat"].append(smoothing.smooth(c, n, pbase[None, :], f_strength[None, :]))
        out["population/laplace"].append(smoothing.smooth(c, n, 1.0 / n_types, k * n_types))
        out["population/raw"].append(np.where(n > 0, c / np.maximum(n, 1), all_eb[objs]))
        out["all/hierarchical"].append(all_tree.risk[objs])
        out["all/empirical-bayes"].append(all_eb[objs])
        out["all/laplace"].append(smoothing.smooth(count[objs], total[objs][:, None], 1.0 / n_types, k * n_types))
        out["base_rate"].append(np.broadcast_to(base, c.shape).copy())
        y_out.append(y[inc_report[test]])
        if n_pairs:
            qtrain, qtest = pair_fold != f, (pair_fold == f) & pair_member
            qptrain = qtrain & pair_member
            all_pairs = None
            for scope, chosen, tree, singles, obj_total in (("all", qtrain, all_tree, all_eb, total),
                                                            ("population", qptrain, pop_tree, pop_eb, ptotal)):
                qc, qn = _counts(pair_id[chosen], y[pr[chosen]], n_pairs)
                ids = np.unique(pair_id[chosen])
                q_ids = (singles[pair_a_of[ids]] + singles[pair_b_of[ids]]) / 2
                s_eb = np.array([smoothing.fit_strength(qc[ids, t], qn[ids], q_ids[:, t]) for t in range(n_types)])
                test_ids = pair_id[qtest]
                q_test = (singles[pa_[qtest]] + singles[pb[qtest]]) / 2
                out_pair[f"{scope}/shrunk/empirical-bayes"].append(
                    smoothing.smooth(qc[test_ids], qn[test_ids][:, None], q_test, s_eb[None, :]))
                fitted = (_pair_fit(qc, qn, ids, pair_a_of, pair_b_of, tree, obj_total, family, n_families)
                          if scope == "all" else _population_pair_fit(qc, qn, ids, pair_a_of, pair_b_of, tree, all_tree, all_pairs))
                all_pairs = fitted
                out_pair[f"{scope}/hierarchical"].append(fitted["risk_of"](test_ids, pa_[qtest], pb[qtest]))
                if scope == "population":
                    out_pair["population/laplace"].append(
                        smoothing.smooth(qc[test_ids], qn[test_ids][:, None], 1.0 / n_types, k * n_types))
            out_pair["base_rate"].append(np.broadcast_to(base, (int(qtest.sum()), n_types)).copy())
            y_pair.append(y[pr[qtest]])
    stack = lambda parts: np.concatenate(parts) if parts else np.empty((0, n_types))
    return {"predictions": {m: stack(v) for m, v in out.items()}, "y": stack(y_out),
            "pair_predictions": {m: stack(v) for m, v in out_pair.items()}, "y_pairs": stack(y_pair)}


def scores(predictions: dict[str, np.ndarray], y: np.ndarray, types: tuple[str, ...]) -> dict:
    """Mean log-loss and Brier per mode, per type and overall (all cases × types)."""
    out = {"log_loss": {}, "brier": {}}
    for mode, p in predictions.items():
        if len(y) == 0:
            out["log_loss"][mode] = out["brier"][mode] = None
            continue
        ll, br = log_loss(p, y), (p - y) ** 2
        out["log_loss"][mode] = {"overall": float(ll.mean()), **{t: float(ll[:, i].mean()) for i, t in enumerate(types)}}
        out["brier"][mode] = {"overall": float(br.mean()), **{t: float(br[:, i].mean()) for i, t in enumerate(types)}}
    return out


def by_support(predictions: dict[str, np.ndarray], y: np.ndarray, support: np.ndarray,
               edges: Sequence[int] = SUPPORT_EDGES) -> list[dict]:
    """Mean log-loss (all types) of the held-out object cases, binned by the object's total(o) in
    the training folds: from how many reports an object's prior beats the base rate (what
    ``min_share`` should keep). Empty bins are left out; the last bin is open."""
    bounds = list(edges) + [None]
    out = []
    for low, high in zip(bounds[:-1], bounds[1:]):
        chosen = (support >= low) & ((support < high) if high is not None else True)
        if not chosen.any():
            continue
        out.append({"total_from": int(low), "total_below": None if high is None else int(high), "cases": int(chosen.sum()),
                    "log_loss": {m: float(log_loss(predictions[m][chosen], y[chosen]).mean())
                                     for m in SUPPORT_MODES if m in predictions}})
    return out


def calibration(predictions: dict[str, np.ndarray], y: np.ndarray, bins: int = BINS) -> dict[str, list[dict]]:
    """Per mode, equal-width bins of the predicted probability (all types pooled): cases, mean
    prediction, observed rate; empty bins left out."""
    out = {}
    edges = np.linspace(0, 1, bins + 1)
    for mode, p in predictions.items():
        flat_p, flat_y = p.ravel(), y.ravel()
        which = np.clip(np.digitize(flat_p, edges[1:-1]), 0, bins - 1)
        n = np.bincount(which, minlength=bins)
        sp = np.bincount(which, weights=flat_p, minlength=bins)
        sy = np.bincount(which, weights=flat_y, minlength=bins)
        out[mode] = [{"bin": [float(edges[i]), float(edges[i + 1])], "cases": int(n[i]),
                      "mean_predicted": float(sp[i] / n[i]), "observed": float(sy[i] / n[i])}
                     for i in range(bins) if n[i]]
    return out


def evaluate_priors(db_path: str | Path, *, priors_dir: str | Path | None = None, version: str | None = None,
                    folds: int = 5, seed: int = 0, k: float = 1.0, types: Sequence[str] = ("cut", "fire", "fall"),
                    vocabulary: str | Path | Vocabulary | None = None,
                    batches: Sequence[int] | None = None, sources: Sequence[str] | None = None,
                    population: str | None = None, populations_file: str | Path | None = None,
                    families: str | Path | Families | None = None, oracle: bool = False) -> dict:
    """Cross-validated prior quality. With ``version`` (id or ``latest``), its parameters, input
    batches and stored vocabulary are used; otherwise the given ones over the selected batches.

    ``population`` (a built-in name, one of the version's, or one of ``populations_file``) adds
    ``population``: log-loss and Brier on that population's own held-out reports, its priors
    against the ``all`` priors (:func:`population_cross_validate`). ``families``: the product family
    table of the ``hierarchical`` modes (default: the version's stored copy, else the shipped one).
    ``oracle`` adds ``oracle``: the bounds of :mod:`priors.oracle` for the objects, the pairs (and
    the population), each against its held-out empirical-Bayes log-loss."""
    if not (isinstance(folds, int) and folds >= 2):
        raise UserError(f"--folds must be an integer of at least 2, not {folds}.")
    chosen_sha = None
    chosen_population = None
    if version is not None:
        store = PriorStore(priors_dir)
        version = store.resolve(version)
        manifest = store.manifest(version)
        k, types = manifest["params"]["k"], manifest["params"]["types"]
        vocab_path = store.vocabulary_path(version)
        vocabulary = load_vocabulary(vocab_path if vocab_path.exists() else None)
        if vocabulary.sha256 != manifest["vocabulary"]["sha256"]:
            raise UserError(f"The vocabulary of prior version {version} is not stored in {store.dir / 'vocabularies'}.")
        chosen_sha = [i["sha256"] for i in manifest["inputs"]]
        stored = store.families_path(version)
        if families is None and stored is not None and stored.is_file():
            families = load_families(stored)
        if population is not None and populations_file is None:
            stored = {d["name"]: d for d in manifest["params"].get("populations") or []}
            if population in stored:
                chosen_population = Population.from_dict(stored[population])
    params = normalise_params(k, 0.0, types, "laplace", "laplace")
    types = tuple(params["types"])
    vocab = vocabulary if isinstance(vocabulary, Vocabulary) else load_vocabulary(vocabulary, types)
    con = connect_warehouse(db_path)
    try:
        if chosen_sha is not None:
            rows = con.execute("select batch_id, sha256 from batches where list_contains(?, sha256)", [chosen_sha]).fetchall()
            if len(rows) != len(set(chosen_sha)):
                raise UserError(f"The warehouse {db_path} no longer holds every input batch of prior version {version}.")
            batches = [r[0] for r in rows]
        inputs = select_inputs(con, vocab, batches=batches, sources=sources)
        n_reports = con.execute("select count(*) from selected_reports").fetchall()[0][0]
        if folds > n_reports:
            raise UserError(f"--folds {folds} is more than the {n_reports:,} reports of the selected inputs; "
                            "each fold needs at least one report.")
        inc_report, inc_object, objects, fold, y = load_cases(con, types, folds, seed)
        if population is not None:
            if chosen_population is None:
                chosen_population = load_populations([population], populations_file)[-1]
            prepare_facts(con, types, load_populations() + ([chosen_population] if chosen_population.name != ALL else []))
            member = con.sql(sql("evaluation_members"), params=[1 if chosen_population.name != ALL else 0]) \
                .to_arrow_table().column("member").to_numpy(zero_copy_only=False).astype(bool)
    finally:
        con.close()
    if len(inc_report) == 0:
        raise UserError("No report of the selected inputs maps to a vocabulary object; nothing to evaluate.")
    family_table = families if isinstance(families, Families) else load_families(families)
    family, family_names = family_table.index(objects, vocab)
    cv = cross_validate(inc_report, inc_object, len(objects), fold, y, k=params["k"], folds=folds,
                        family=family, n_families=len(family_names))
    obj_scores = scores(cv["objects"], cv["y_objects"], types)
    pair_scores = scores(cv["pairs"], cv["y_pairs"], types)
    out = {
        "version": version,
        "folds": folds,
        "seed": seed,
        "params": {"k": params["k"], "types": list(types)},
        "inputs": [b["sha256"] for b in inputs],
        "reports": int(len(fold)),
        "cases": int(len(cv["y_objects"])),
        "pair_cases": int(len(cv["y_pairs"])),
        "log_loss": obj_scores["log_loss"],
        "brier": obj_scores["brier"],
        "pairs": {"log_loss": pair_scores["log_loss"], "brier": pair_scores["brier"],
                  "calibration": calibration(cv["pairs"], cv["y_pairs"])},
        "calibration": calibration(cv["objects"], cv["y_objects"]),
        "support": by_support(cv["objects"], cv["y_objects"], cv["support"]),
        "fitted": cv["fitted"],
    }
    if population is not None:
        pcv = population_cross_validate(inc_report, inc_object, len(objects), fold, y, member, k=params["k"], folds=folds,
                                        family=family, n_families=len(family_names))
        pop_scores = scores(pcv["predictions"], pcv["y"], types)
        pop_pair_scores = scores(pcv["pair_predictions"], pcv["y_pairs"], types)
        out["population"] = {"name": chosen_population.name, "definition": chosen_population.to_dict(),
                             "reports": int(member.sum()), "cases": int(len(pcv["y"])),
                             "log_loss": pop_scores["log_loss"], "brier": pop_scores["brier"],
                             "pair_cases": int(len(pcv["y_pairs"])),
                             "pairs": {"log_loss": pop_pair_scores["log_loss"], "brier": pop_pair_scores["brier"]}}
    if oracle:
        out["oracle"] = _oracle(out, inc_report, inc_object, len(objects), y, family, len(family_names),
                                member if population is not None else None)
        out["oracle"]["objects"]["by_support"] = oracle_by_support(cv)
    return out


def oracle_by_support(cv: dict, edges: Sequence[int] = (0, 20, 160)) -> list[dict]:
    """Where the room of :func:`priors.oracle.bounds` lies: per bin of the object's training-fold
    total, the held-out empirical-Bayes and hierarchical losses and the true-rate estimate of
    those cases, each summed and divided by all cases × types (the bins add up to the totals)."""
    keys, y_cases = cv["case_objects"], cv["y_objects"]
    truth = oracle.true_rate_losses(keys, y_cases, int(keys.max()) + 1 if len(keys) else 0)
    bounds = list(edges) + [None]
    out = []
    for low, high in zip(bounds[:-1], bounds[1:]):
        chosen = (cv["support"] >= low) & ((cv["support"] < high) if high is not None else True)
        share = lambda losses: float(losses[chosen].sum() / y_cases.size)
        out.append({"total_from": int(low), "total_below": None if high is None else int(high), "cases": int(chosen.sum()),
                    **{m: share(log_loss(cv["objects"][m], y_cases)) for m in ("empirical-bayes", "hierarchical")},
                    "true_rates": share(truth)})
    return out


def _oracle(out: dict, inc_report, inc_object, n_objects, y, family, n_families, member) -> dict:
    """:func:`priors.oracle.bounds` of the objects, the pairs and (``member``) the population's
    objects, against the held-out empirical-Bayes (pairs: ``shrunk``) log-loss in ``out``."""
    pr, _, _, pair_id, n_pairs = pair_cases(inc_report, inc_object, n_objects)
    result = {"objects": oracle.bounds(inc_object, y[inc_report], n_objects, family=family, n_families=n_families,
                                       reference=out["log_loss"]["empirical-bayes"]["overall"])}
    if len(pr):
        result["pairs"] = oracle.bounds(pair_id, y[pr], n_pairs,
                                        reference=out["pairs"]["log_loss"]["shrunk"]["overall"])
    if member is not None:
        chosen = member[inc_report]
        result["population"] = oracle.bounds(
            inc_object[chosen], y[inc_report[chosen]], n_objects, family=family, n_families=n_families,
            reference=out["population"]["log_loss"]["population/empirical-bayes"]["overall"])
    return result
