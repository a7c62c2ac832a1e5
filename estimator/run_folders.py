"""Find a score run by id, by ``latest``, or by its folder path (DESIGN §3: ``$HOME/scores/<RUN>``)."""
from __future__ import annotations

import json
from pathlib import Path

from warehouse.errors import UserError


def list_runs(scores_dir: str | Path) -> list[Path]:
    """Run folders under ``scores_dir``, newest first (by ``run.json``'s ``created_at``, then name)."""
    scores_dir = Path(scores_dir)
    if not scores_dir.is_dir():
        return []
    runs = []
    for run_json in scores_dir.glob("*/run.json"):
        if run_json.parent.name.startswith("."):      # .staging-<RUN>: a run that was never completed
            continue
        try:
            created = str(json.loads(run_json.read_text(encoding="utf-8")).get("created_at", ""))
        except (json.JSONDecodeError, UnicodeDecodeError, OSError):
            created = ""
        runs.append((created, run_json.parent.name, run_json.parent))
    return [path for _, _, path in sorted(runs, reverse=True)]


def resolve_run(scores_dir: str | Path, run: str) -> Path:
    """``run`` = a run id under ``scores_dir``, ``latest``, or a path to a run folder."""
    if run == "latest":
        runs = list_runs(scores_dir)
        if not runs:
            raise UserError(f"There is no score run under {scores_dir} yet; run `homerisk score` first.")
        return runs[0]
    for candidate in (Path(scores_dir) / run, Path(run)):
        if (candidate / "run.json").is_file():
            return candidate.resolve()
    raise UserError(f"Run {run!r} was found neither under {scores_dir} nor as a run folder.")


def run_source(meta: dict) -> tuple[str | None, object]:
    """The scene source a run was scored from and its frames, as ``run.json`` records them
    (``source`` a path, or a dict with ``path``/``source`` and ``frames``; else ``params.frames``)."""
    source = meta.get("source")
    frames = (meta.get("params") or {}).get("frames")
    if isinstance(source, dict):
        frames = source.get("frames", frames)
        source = source.get("path") or source.get("source")
    return (str(source) if source else None), frames
