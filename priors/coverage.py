"""Vocabulary coverage on what is in the warehouse (``homerisk priors vocabulary``)."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

from priors.inputs import connect_warehouse, select_inputs
from priors.queries import sql
from priors.vocabulary import Vocabulary, load_vocabulary, read_class_names


def vocabulary_coverage(db_path: str | Path, vocabulary: str | Path | Vocabulary | None = None, *,
                        classes: str | Path | None = None, top: int = 20,
                        batches: Sequence[int] | None = None, sources: Sequence[str] | None = None) -> dict:
    """Reports that map to at least one object, the most frequent unmapped products, the
    vocabulary objects no report maps to, and (given a class-name file) classes the vocabulary lacks."""
    vocab = vocabulary if isinstance(vocabulary, Vocabulary) else load_vocabulary(vocabulary)
    con = connect_warehouse(db_path)
    try:
        select_inputs(con, vocab, batches=batches, sources=sources)
        reports = con.execute("select count(*) from selected_reports").fetchall()[0][0]
        mapped = con.execute("select count(*) from (select distinct source, report_id from report_objects)").fetchall()[0][0]
        unmapped = con.execute(sql("coverage_products"), [int(top)]).fetchall()
        per_object = con.execute(sql("coverage_objects")).fetchall()
    finally:
        con.close()
    result = {
        "vocabulary": {"path": str(vocab.path), "sha256": vocab.sha256, "rows": len(vocab.rows), "objects": len(vocab.objects)},
        "reports": int(reports),
        "mapped_reports": int(mapped),
        "mapped_share": (mapped / reports) if reports else 0.0,
        "unmapped_products": [{"product_code": code, "product_name": name, "reports": int(n)} for code, name, n in unmapped],
        "objects": [{"object": o, "reports": int(n)} for o, n in per_object],
        "objects_without_reports": sorted(o for o, n in per_object if n == 0),
    }
    if classes is not None:
        known = set(vocab.objects)
        result["classes_not_in_vocabulary"] = [c for c in dict.fromkeys(read_class_names(classes)) if c not in known]
    return result
