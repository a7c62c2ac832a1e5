"""How far a set is: annotators, scenes each has done, and Fleiss' κ so far."""
from __future__ import annotations

from evaluation.annotations import agreement, parse_annotation
from annotation.store import AnnotationStore


def set_status(store: AnnotationStore, name: str) -> dict:
    """``set``, ``annotations`` (path), ``scenes`` (in the set, when ``set.json`` says), ``lines``,
    ``annotators`` (``name``, ``scenes`` done), ``scenes_annotated``, ``agreement`` (Fleiss' κ, risk and type)."""
    meta = store.read_meta() or {}
    rows = store.rows()
    per: dict[str, int] = {}
    for r in rows:
        per[r["annotator"]] = per.get(r["annotator"], 0) + 1
    total = len(meta.get("scene_ids") or []) or None
    parsed = [parse_annotation(r, store.types) for r in rows]
    agree = agreement(parsed, store.types) if parsed else None
    return {
        "set": name, "annotations": str(store.path), "scenes": total, "lines": len(rows),
        "scenes_annotated": len({r["scene_id"] for r in rows}),
        "annotators": [{"name": k, "scenes": v} for k, v in sorted(per.items())],
        "agreement": ({"fleiss_kappa_risk": agree["fleiss_kappa_risk"], "fleiss_kappa_type": agree["fleiss_kappa_type"],
                       "raters_per_scene": agree["raters_per_scene"]} if agree else None),
        "source": meta.get("source"), "run": meta.get("run"),
    }
