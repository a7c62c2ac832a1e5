"""What a report says about one prior version: lineage, diff, top objects and pairs, exclusions."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from reports import charts

TOP_OBJECTS = 10
TOP_PAIRS = 10
DIFF_ROWS = 30
SYNTHETIC_MARKERS = ("synthetic", "demo")


@dataclass
class Picture:
    """A PNG that the HTML embeds as a data URI and the Markdown links as a file beside it."""

    name: str
    data: bytes
    caption: str
    kind: str = "png"          # file extension and image/<kind> MIME type ("png" or "jpeg")

    @property
    def file_name(self) -> str:
        return f"{self.name}.{'jpg' if self.kind == 'jpeg' else self.kind}"


def synthetic_inputs(manifest: dict) -> list[str]:
    """The file names of the version's synthetic input batches (``inputs[].synthetic``, recorded by
    ingest from the generator's marker); for a manifest from before that flag, the batches whose
    file, profile or source name says so."""
    inputs = manifest.get("inputs") or []
    name = lambda b: Path(str(b.get("file") or b.get("path") or "?")).name
    if any("synthetic" in b for b in inputs):
        return [name(b) for b in inputs if b.get("synthetic")]
    marked = [name(b) for b in inputs
              if any(m in " ".join(str(b.get(k, "")) for k in ("file", "profile", "source")).lower()
                     for m in SYNTHETIC_MARKERS)]
    if not marked and (manifest.get("synthetic") or (manifest.get("params") or {}).get("synthetic")):
        marked = ["(the version is marked synthetic)"]
    return marked


def is_synthetic(manifest: dict) -> bool:
    """True when the version's inputs include a synthetic batch (:func:`synthetic_inputs`)."""
    return bool(synthetic_inputs(manifest))


def lineage(manifest: dict) -> dict:
    """Inputs, parameters, vocabulary and tables of the version, flattened for the templates."""
    inputs = []
    for batch in manifest.get("inputs") or []:
        inputs.append({
            "file": batch.get("file") or batch.get("path") or "?",
            "sha256": str(batch.get("sha256") or "")[:12],
            "profile": batch.get("profile") or batch.get("source") or "",
            "rows": batch.get("rows_loaded", batch.get("rows", "")),
        })
    vocabulary = manifest.get("vocabulary")
    vocab = vocabulary.get("sha256") if isinstance(vocabulary, dict) else vocabulary
    tables = [{"name": name, "path": info.get("path", ""), "rows": info.get("rows", ""),
               "sha256": str(info.get("sha256", ""))[:12]}
              for name, info in (manifest.get("tables") or {}).items() if isinstance(info, dict)]
    params = [{"name": k, "value": param_text(v)} for k, v in (manifest.get("params") or {}).items()]
    return {"version": manifest.get("version"), "created_at": manifest.get("created_at"),
            "code_version": manifest.get("code_version"), "params": params, "inputs": inputs,
            "vocabulary": str(vocab or "")[:12], "vocabulary_detail": vocabulary if isinstance(vocabulary, dict) else None,
            "tables": tables}


def top_objects(object_risk: pd.DataFrame, types) -> dict[str, list[dict]]:
    """Per type, the objects seen in at least one report with the highest smoothed risk (ties: more
    reports first), excluded ones included and marked (``excluded``, ``exclusion_reason``), so that a
    reader sees the real hazards and why some of them do not propagate."""
    seen = object_risk[object_risk["total"] > 0]
    out = {}
    for kind in types:
        rows = seen[seen["accident_type"] == kind].sort_values(["risk", "total", "object"], ascending=[False, False, True])
        rows = rows.head(TOP_OBJECTS)[["object", "count", "total", "share", "risk_raw", "risk", "excluded",
                                        "exclusion_reason"]]
        records = rows.to_dict("records")
        for r in records:
            r["excluded"] = bool(r["excluded"])
            reason = r["exclusion_reason"]
            r["exclusion_reason"] = (str(reason) if isinstance(reason, str) and reason else "excluded") if r["excluded"] else None
        out[kind] = records
    return out


def top_pairs(pair_risk: pd.DataFrame, types) -> dict[str, list[dict]]:
    """Per type, the pairs with the highest φ among those seen together in at least one report of it."""
    out = {}
    for kind in types:
        rows = pair_risk[(pair_risk["accident_type"] == kind) & (pair_risk["count"] > 0)]
        rows = rows.sort_values(["phi", "total", "object_a", "object_b"], ascending=[False, False, True, True])
        out[kind] = rows.head(TOP_PAIRS)[["object_a", "object_b", "count", "total", "phi"]].to_dict("records")
    return out


def excluded(object_risk: pd.DataFrame) -> list[dict]:
    """One row per excluded object with its report count, share and reason."""
    rows = object_risk[object_risk["excluded"].astype(bool)]
    rows = rows.drop_duplicates("object").sort_values(["total", "object"], ascending=[False, True])
    return rows[["object", "total", "share", "exclusion_reason"]].to_dict("records")


def diff_rows(diff: dict | None) -> dict | None:
    """``priors diff``: changed parameters, counts, and the first changed rows as ``value a → b`` cells."""
    if diff is None:
        return None
    changed = list(diff.get("changed") or [])
    counts = {k: len(v) for k, v in diff.items() if isinstance(v, list)}
    rows = []
    for row in changed[:DIFF_ROWS]:
        a, b = row.get("a") or {}, row.get("b") or {}
        item = row.get("object") or " + ".join(str(row.get(k)) for k in ("object_a", "object_b") if row.get(k))
        moves = [f"{c} {_short(a.get(c))} → {_short(b.get(c))}" for c in b if a.get(c) != b.get(c)]
        rows.append({"table": row.get("table", ""), "item": item, "type": row.get("accident_type", ""),
                     "change": "; ".join(moves)})
    params = [{"name": k, "a": param_text(v.get("a")), "b": param_text(v.get("b"))}
              for k, v in (diff.get("params") or {}).items()]
    return {"counts": counts, "columns": ["table", "item", "type", "change"], "rows": rows, "params": params,
            "more": max(0, len(changed) - DIFF_ROWS)}


def _short(value) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def prior_pictures(objects: dict[str, list[dict]], pairs: dict[str, list[dict]]) -> list[Picture]:
    """Bar charts of the top objects and top pairs per type."""
    pictures = [Picture("top_objects", charts.bar_panels(
        {k: [(r["object"], float(r["risk"]), bool(r.get("excluded"))) for r in v] for k, v in objects.items()},
        "smoothed risk R(o, a)", "Objects most prone to each accident type"), "Top objects per accident type")]
    if any(pairs.values()):
        pictures.append(Picture("top_pairs", charts.bar_panels(
            {k: [(f"{r['object_a']} + {r['object_b']}", float(r["phi"])) for r in v] for k, v in pairs.items()},
            "pair correlation φ_accrel", "Object pairs most often in one accident of each type"), "Top pairs per accident type"))
    return pictures


def param_text(value):
    """A parameter as a person reads it: lists joined, mappings as ``key value`` pairs, population
    definitions by name; numbers and strings unchanged."""
    if isinstance(value, (list, tuple)):
        return ", ".join(str(v["name"]) if isinstance(v, dict) and "name" in v else str(param_text(v)) for v in value)
    if isinstance(value, dict):
        return "; ".join(f"{k} {param_text(v)}" for k, v in value.items())
    return value
