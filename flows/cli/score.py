"""``homerisk score SOURCE --prior V [--frames SPEC] [--mode M] [--threshold T]``: score scenes into a run."""
from __future__ import annotations

import click

from flows.cli.common import command_options, emit, progress
from warehouse.errors import UserError


def parse_modes(values: tuple[str, ...]) -> tuple[str, ...]:
    """``--mode damped --mode paper`` or ``--mode damped,paper``; the first is the primary mode."""
    from estimator.propagation import DEFAULT_MODES, MODES

    modes = tuple(dict.fromkeys(m.strip() for v in values for m in v.split(",") if m.strip()))
    unknown = [m for m in modes if m not in MODES]
    if unknown:
        raise UserError(f"--mode {', '.join(unknown)} is not a propagation mode; choose from {', '.join(MODES)}.")
    return modes or DEFAULT_MODES


def _human(out: dict) -> str:
    risky = ", ".join(f"{t} {n}" for t, n in out["risky_scenes"].items())
    return (f"run {out['run']}: {out['scenes']} scenes, {out['objects']} objects, prior {out['prior_version']}, "
            f"modes {', '.join(out['modes'])}\n  risky scenes ({out['modes'][0]}, threshold {out['threshold']}): "
            f"{risky or 'none'}\n  written: {out['path']}")


@click.command()
@click.argument("source", type=click.Path())
@click.option("--prior", "prior", default="latest", show_default=True, help="Prior version id or `latest`.")
@click.option("--frames", default=None, help="1-based NYU frame numbers, e.g. 1-20 or 1,5,9 (default: all).")
@click.option("--mode", "mode", multiple=True, metavar="MODE[,MODE]",
              help="Propagation modes, the first is the primary one (default: damped,paper).")
@click.option("--threshold", type=float, default=0.5, show_default=True,
              help="A scene is risky for a type when its heatmap exceeds this.")
@click.option("--depth", type=click.Choice(["filled", "raw"]), default=None,
              help="Depth to take centroids from (NYU file and frame folders).")
@click.option("--runner", default=None, metavar="threads|processes|dask[=ADDRESS]",
              help="Score in chunks on a Prefect task runner (recorded as a flow run).")
@click.option("--workers", type=int, default=None, help="Workers for --runner.")
@click.option("--chunk-size", type=int, default=None, help="Scenes per task with --runner (default 64).")
@command_options()
def score(source, prior, frames, mode, threshold, depth, runner, workers, chunk_size, home, as_json):
    """Score the scenes of SOURCE (NYU .mat, frame folder, scene JSON) into $HOME/scores/<RUN>/."""
    import os
    import warnings

    from estimator.runs import read_run
    from estimator.sources import parse_frames
    from priors.store import PriorStore

    modes = parse_modes(mode)
    wanted = parse_frames(frames)
    if not 0.0 <= threshold <= 1.0:
        raise UserError(f"--threshold {threshold} is outside [0, 1].")
    store = PriorStore(home.priors)
    version = store.resolve(prior)
    params = {"frames": frames, "depth": depth}
    from flows import commands

    from estimator.scene import NoDepthWarning

    with progress(as_json, "score", total=len(wanted) if wanted else None) as advance, \
            warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", NoDepthWarning)
        run_dir = commands.score(home, source, version, frames, options={"modes": list(modes), "threshold": threshold},
                                 source_options={"depth": depth} if depth else None, batch={}, params=params,
                                 runner=runner, workers=workers, chunk_size=chunk_size,
                                 run_source=os.path.realpath(source), progress=advance)  # a Prefect flow run
    depth_warnings = list(dict.fromkeys(str(w.message) for w in caught if issubclass(w.category, NoDepthWarning)))
    for message in depth_warnings:
        click.echo(f"warning: {message}", err=True)
    run = read_run(run_dir)
    risky = run.scenes[run.scenes["risky"]].groupby("accident_type")["scene_id"].nunique()
    out = {"run": run.meta["run"], "path": str(run_dir), "prior_version": version, "modes": run.modes,
           "scenes": run.meta["scenes"], "objects": run.meta["objects"], "threshold": threshold,
           "risky_scenes": {t: int(risky.get(t, 0)) for t in run.meta.get("types", [])}, "warnings": depth_warnings}
    emit(out, as_json, _human)
