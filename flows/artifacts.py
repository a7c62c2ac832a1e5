"""Prefect artifacts: what a build published (Markdown + top rows) and what a score run found.

The ``*_summary`` functions are plain (tested without Prefect); ``publish_*`` hand them to Prefect.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import pandas as pd
from prefect import get_run_logger
from prefect.artifacts import create_markdown_artifact, create_table_artifact

TOP_ROWS = 15


def artifact_key(*parts: str) -> str:
    """Prefect keys allow lowercase letters, digits and dashes only."""
    return re.sub(r"[^a-z0-9-]+", "-", "-".join(parts).lower()).strip("-")[:120]


def top_risks(object_risk: pd.DataFrame, n: int = TOP_ROWS) -> list[dict]:
    """The ``n`` kept (object, type) rows of highest smoothed risk, ties by count then name."""
    kept = object_risk[~object_risk["excluded"].astype(bool)]
    ordered = kept.sort_values(["risk", "count", "object", "accident_type"], ascending=[False, False, True, True])
    return [{"object": r["object"], "accident_type": r["accident_type"], "risk": round(float(r["risk"]), 4),
             "count": int(r["count"]), "total": int(r["total"])} for r in ordered.head(n).to_dict("records")]


def build_summary(manifest: dict, object_risk: pd.DataFrame, report_path: str | Path | None) -> tuple[str, list[dict]]:
    """Markdown (version, parameters, lineage, top risks, report link) and the top rows."""
    rows = top_risks(object_risk)
    params = manifest.get("params", {})
    lines = [f"# Prior version `{manifest['version']}`", "",
             f"Created {manifest.get('created_at', '?')} by code `{manifest.get('code_version', '?')}`.", "",
             "**Parameters:** " + ", ".join(f"`{k}={json.dumps(v, ensure_ascii=False)}`" for k, v in sorted(params.items())),
             "", "## Lineage", "", "| file | profile | sha256 | rows loaded |", "|---|---|---|---|"]
    for batch in manifest.get("inputs", []):
        lines.append(f"| {batch.get('file', '?')} | {batch.get('profile', '?')} | `{str(batch.get('sha256', ''))[:12]}` "
                     f"| {batch.get('rows_loaded', batch.get('rows', '?'))} |")
    vocabulary = manifest.get("vocabulary")
    vocab_sha = vocabulary.get("sha256") if isinstance(vocabulary, dict) else vocabulary
    lines += ["", f"Vocabulary sha256 `{str(vocab_sha)[:12]}`; tables: "
              + ", ".join(f"{name} ({t.get('rows', '?')} rows)" for name, t in manifest.get("tables", {}).items()), ""]
    lines += ["## Top risks", "", "| object | type | risk | count | total |", "|---|---|---|---|---|"]
    lines += [f"| {r['object']} | {r['accident_type']} | {r['risk']:.4f} | {r['count']} | {r['total']} |" for r in rows]
    if report_path:
        lines += ["", f"[Report]({Path(report_path).resolve().as_uri()}) — `{report_path}`"]
    return "\n".join(lines) + "\n", rows


def run_summary(run_dir: str | Path) -> tuple[str, list[dict]]:
    """Markdown for a score run (prior, scenes, risky scenes per type, top objects) and per-type rows."""
    run_dir = Path(run_dir)
    run = json.loads((run_dir / "run.json").read_text())
    scenes = pd.read_parquet(run_dir / "scenes.parquet")
    objects = pd.read_parquet(run_dir / "objects.parquet")
    per_type = (scenes.groupby("accident_type")
                .agg(scenes=("scene_id", "nunique"), risky=("risky", "sum"), max_risk=("max_risk", "max"))
                .reset_index())
    rows = [{"accident_type": r.accident_type, "scenes": int(r.scenes), "risky": int(r.risky),
             "max_risk": round(float(r.max_risk), 4)} for r in per_type.itertuples()]
    kept = objects[~objects["excluded"].astype(bool)]
    top = kept.sort_values(["risk_final", "scene_id", "object_id"], ascending=[False, True, True]).head(10)
    lines = [f"# Score run `{run.get('run', run_dir.name)}`", "",
             f"Prior `{run.get('prior_version')}`, source `{run.get('source')}`, "
             f"{scenes['scene_id'].nunique()} scenes, {objects[['scene_id', 'object_id']].drop_duplicates().shape[0]} objects.",
             "", "| type | scenes | risky | max risk |", "|---|---|---|---|"]
    lines += [f"| {r['accident_type']} | {r['scenes']} | {r['risky']} | {r['max_risk']:.4f} |" for r in rows]
    lines += ["", "## Highest final risks", "", "| scene | object | label | type | risk |", "|---|---|---|---|---|"]
    lines += [f"| {r.scene_id} | {r.object_id} | {r.label} | {r.accident_type} | {float(r.risk_final):.4f} |"
              for r in top.itertuples()]
    return "\n".join(lines) + "\n", rows


def publish_build(manifest: dict, object_risk: pd.DataFrame, report_path: str | Path | None) -> None:
    markdown, rows = build_summary(manifest, object_risk, report_path)
    version = manifest["version"]
    create_markdown_artifact(markdown=markdown, key="prior-version",
                             description=f"Prior version {version}: lineage, top risks, report")
    create_table_artifact(table=rows, key="prior-top-risks", description=f"Top risks of prior version {version}")


def publish_run(run_dir: str | Path) -> None:
    markdown, rows = run_summary(run_dir)
    create_markdown_artifact(markdown=markdown, key="score-run", description=f"Score run {Path(run_dir).name}")
    create_table_artifact(table=rows, key="score-run-types", description=f"Risky scenes per type, run {Path(run_dir).name}")


def best_effort(publish, *args) -> None:
    """Artifacts are a record of the work, not the work: a failure to publish one (Prefect's database
    cannot grow, its server went away) is a warning in the run's log, never a failed command."""
    try:
        publish(*args)
    except Exception as err:  # noqa: BLE001
        get_run_logger().warning("artifacts not published: %s: %s", type(err).__name__, err)
