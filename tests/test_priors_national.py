"""National figures (DESIGN §1b): survey-weighted totals, CVs, weighted shares and CPSC's unstable
flag, computed in SQL, checked against samplics (Taylor linearisation, PSUs nested in strata) on
the real 10,000-report sample and by hand on a small design."""
from __future__ import annotations

import warnings

import duckdb
import numpy as np
import pandas as pd
import pytest

from priors.build import build_priors
from priors.inputs import connect_warehouse, select_inputs
from priors.populations import load_populations
from priors.store import PriorStore
from priors.vocabulary import load_vocabulary
from warehouse.ingest import ingest_files

REL = 1e-9
OBJECTS = ("knife", "stairs", "bed", "floor", "chair", "bathtub", "door", "table")


def _domains(db) -> pd.DataFrame:
    """Per report: weight, stratum, psu, location, age, sex, its types and objects (from the build's
    own vocabulary mapping; populations and types read independently of the build's SQL)."""
    con = connect_warehouse(db)
    try:
        select_inputs(con, load_vocabulary())
        reports = con.sql("select r.source, r.report_id, r.weight, r.stratum, r.psu, r.location, r.age_years, r.sex "
                          "from reports as r semi join selected_reports as s using (source, report_id) "
                          "order by r.source, r.report_id").df()
        objects = con.sql("select source, report_id, object from report_objects").df()
        types = con.sql("select source, report_id, accident_type from report_types").df()
    finally:
        con.close()
    return reports, objects, types


def _samplics(y, x, reports, param):
    from samplics import PopParam, TaylorEstimator
    if not np.any(y):          # samplics divides by the estimate for its CV: an empty domain is 0 ± 0
        return 0.0, 0.0
    est = TaylorEstimator(PopParam.total if param == "total" else PopParam.ratio)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        kwargs = dict(y=y, samp_weight=reports["weight"].to_numpy(), stratum=reports["stratum"].to_numpy(),
                      psu=reports["psu"].to_numpy())
        if param == "ratio":
            kwargs["x"] = x
        est.estimate(**kwargs)
    return float(est.point_est), float(est.stderror)


def _close(a, b):
    return abs(a - b) <= REL * max(abs(a), abs(b), 1e-300)


def test_national_figures_match_samplics_on_the_real_sample(tmp_path, neiss_10000):
    pytest.importorskip("samplics")
    db = tmp_path / "w.duckdb"
    ingest_files(db, [neiss_10000], "neiss-decoded")
    built = build_priors(db, tmp_path / "priors", populations="home,65-plus,under-5")
    version = PriorStore(tmp_path / "priors").load(built["version"])
    table = version.rows("object_risk", every_population=True).set_index(["population", "object", "accident_type"])
    reports, objects, types = _domains(db)
    key = reports["source"] + "|" + reports["report_id"]
    pops = {p.name: p for p in load_populations("home,65-plus,under-5")}
    checked = 0
    for pop_name, pop in pops.items():
        member = np.array([pop.keeps(loc, None if pd.isna(age) else age, sex)
                           for loc, age, sex in zip(reports["location"], reports["age_years"], reports["sex"])])
        for obj in OBJECTS:
            keys = set(objects.loc[objects["object"] == obj, "source"] + "|" + objects.loc[objects["object"] == obj, "report_id"])
            x = (key.isin(keys).to_numpy() & member).astype(float)
            assert x.sum() > 0, (pop_name, obj)
            total, total_se = _samplics(x, None, reports, "total")
            for t in ("cut", "fire", "fall"):
                typed = set(types.loc[types["accident_type"] == t, "source"] + "|" + types.loc[types["accident_type"] == t, "report_id"])
                y = x * key.isin(typed).to_numpy()
                row = table.loc[(pop_name, obj, t)]
                est, se = _samplics(y, None, reports, "total")
                assert _close(row["national_total"], total) and _close(row["national_estimate"], est), (pop_name, obj, t)
                assert _close(row["national_total_cv"], total_se / total)
                if est > 0:
                    assert _close(row["national_estimate_cv"], se / est), (pop_name, obj, t, row["national_estimate_cv"], se / est)
                ratio, ratio_se = _samplics(y, x, reports, "ratio")
                assert _close(row["share_weighted"], ratio) and _close(row["share_weighted_se"], ratio_se), (pop_name, obj, t)
                assert row["unstable"] == bool(y.sum() < 20 or est < 1200 or (est > 0 and se / est > 0.33))
                checked += 1
    assert checked == len(pops) * len(OBJECTS) * 3
    # the pair table, on its most frequent pair
    pairs = version.rows("pair_risk", every_population=True)
    top = pairs[pairs["population"] == "all"].sort_values("total").iloc[-1]
    both = set.intersection(*[set(objects.loc[objects["object"] == o, "source"] + "|" + objects.loc[objects["object"] == o, "report_id"])
                              for o in (top["object_a"], top["object_b"])])
    x = key.isin(both).to_numpy().astype(float)
    total, total_se = _samplics(x, None, reports, "total")
    assert _close(top["national_total"], total) and _close(top["national_total_cv"], total_se / total)
    assert version.manifest["national"]["reports_without_design"] == 0
    assert version.manifest["national"]["strata"] == 5 and version.manifest["national"]["psus"] == 92
