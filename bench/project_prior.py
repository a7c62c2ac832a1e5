"""A real prior version for the scoring workloads, built the project's way (ingest → build →
store) from the seed reports, in a scratch folder."""
from __future__ import annotations

from pathlib import Path

from bench.workloads import neiss


def build(scratch: Path, **params):
    """Ingest the seed export, build and publish priors (``params``: more ``build_priors``
    keywords, e.g. ``populations``), load the version; returns ``(PriorVersion, Seed)``."""
    from priors.build import build_priors
    from priors.store import PriorStore
    from warehouse.ingest import ingest_files

    source = neiss.seed(scratch)
    db, priors_dir = scratch / "warehouse.duckdb", scratch / "priors"
    ingest_files(db, [source.path], source.profile, codes=source.codes)
    built = build_priors(db, priors_dir, **params)
    return PriorStore(priors_dir).load(built["version"]), source


def scene_labels(prior, excluded_extra: int = 4, unknown: tuple[str, ...] = ("robot",)) -> tuple[str, ...]:
    """Labels to draw scene objects from: the prior's kept objects, a few excluded ones and a
    label the prior does not know (every kind a real detector produces)."""
    table = prior.object_risk.drop_duplicates("object")
    kept = sorted(table.loc[~table["excluded"].astype(bool), "object"])
    dropped = sorted(table.loc[table["excluded"].astype(bool), "object"])[:excluded_extra]
    return tuple(kept) + tuple(dropped) + tuple(unknown)
