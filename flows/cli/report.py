"""``homerisk report --prior V [--run RUN]``: write the report of a prior version (and a run)."""
from __future__ import annotations

import json
from pathlib import Path

import click

from estimator.run_folders import resolve_run
from flows import commands
from flows.cli.common import command_options, emit
from warehouse.errors import UserError


@click.command()
@click.option("--prior", "prior", default="latest", show_default=True, help="Prior version id or `latest`.")
@click.option("--run", "run", default=None, help="A score run to include: id under $HOME/scores, `latest`, or a folder.")
@click.option("--quality", type=click.Path(dir_okay=False), default=None,
              help="JSON output of `homerisk priors evaluate V --json` for this version (default: computed from the warehouse).")
@click.option("--annotations", default=None,
              help="Human maps from this annotation file or set (default: the evaluation's file, else the run's set).")
@command_options()
def report(prior, run, quality, annotations, home, as_json):
    """Write $HOME/reports/<V>/index.html (self-contained) and index.md."""
    run_dir = resolve_run(home.scores, run) if run else None
    annotations = _annotations(home, run_dir, annotations)
    figures = None
    if quality:
        try:
            figures = json.loads(Path(quality).read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError, UnicodeDecodeError):
            raise UserError(f"--quality {quality} is not a readable JSON file.") from None
    path = commands.report(home, prior, run_dir, prior_quality=figures,  # a Prefect flow run
                           warehouse=home.warehouse, quality_origin=f"The figures in --quality {quality}",
                           **({"annotations": str(annotations)} if annotations else {}))
    emit({"path": str(path), "markdown": str(path.with_name("index.md")), "run": run_dir.name if run_dir else None},
         as_json, lambda out: f"Report: {out['path']}")


def _annotations(home, run_dir, given):
    """``--annotations`` (a file or a set name); else, for a run not yet evaluated, its set's file if any."""
    from annotation.store import FILE_NAME, find_annotations  # lazy: keeps 'report --help' from loading cv2 (~0.2 s)

    if given:
        if run_dir is None:
            raise UserError("--annotations needs --run: the human maps are drawn per scene of a run.")
        return find_annotations(home.annotations, given)
    if run_dir is None or (run_dir / "evaluation.json").is_file():
        return None
    own = home.annotations / run_dir.name / FILE_NAME
    return own if own.is_file() else None
