"""``homerisk score SOURCE --prior V [--frames SPEC] [--mode M] [--threshold T] [--household FILE]``: score scenes into a run."""
from __future__ import annotations

import os
import warnings
from pathlib import Path

import click

from flows import commands
from flows.cli.common import command_options, emit, progress
from flows.cli.detect import detector_options
from warehouse.errors import UserError


def parse_modes(values: tuple[str, ...]) -> tuple[str, ...]:
    """``--mode damped --mode paper`` or ``--mode damped,paper``; the first is the primary mode."""
    from estimator.propagation import DEFAULT_MODES, MODES  # lazy: keeps 'score --help' from loading numpy (~0.15 s)

    modes = tuple(dict.fromkeys(m.strip() for v in values for m in v.split(",") if m.strip()))
    unknown = [m for m in modes if m not in MODES]
    if unknown:
        raise UserError(f"--mode {', '.join(unknown)} is not a propagation mode; choose from {', '.join(MODES)}.")
    return modes or DEFAULT_MODES


def _human(out: dict) -> str:
    from estimator.household import title  # lazy: keeps 'score --help' from loading the core (~1 s)

    risky = ", ".join(f"{t} {n}" for t, n in out["risky_scenes"].items())
    levels = ", ".join(f"{t} {v:.3g}" for t, v in out["thresholds"].items())
    return (f"run {out['run']}: {out['scenes']} scenes, {out['objects']} objects, prior {out['prior_version']}, "
            f"modes {', '.join(out['modes'])}, surfaces {out['surfaces']}\n  risky scenes ({out['modes'][0]}, "
            f"thresholds {levels} [{out['threshold_rule']}]): "
            f"{risky or 'none'}\n  written: {out['path']}"
            + ("\n  household: " + "; ".join(f"{title(r)} → {r['population']}" for r in out["household"])
               if out.get("household") else "")
            + (f"\n  detector: {out['detector']['name']} (threshold {out['detector']['threshold']}): "
               f"{out['detections']} detections, {', '.join(f'{n} {k}' for k, n in out['detector']['fates'].items())}"
               + (f"; unmapped {', '.join(f'{k} ×{n}' for k, n in out['unmapped'].items())}" if out["unmapped"] else "")
               if out.get("detector") else "")
            + "".join(f"\nnote: {w}" for w in out.get("warnings", [])))


@click.command()
@click.argument("source", type=click.Path())
@click.option("--prior", "prior", default="latest", show_default=True, help="Prior version id or `latest`.")
@click.option("--frames", default=None, help="1-based NYU frame numbers, e.g. 1-20 or 1,5,9 (default: all).")
@click.option("--mode", "mode", multiple=True, metavar="MODE[,MODE]",
              help="Propagation modes, the first is the primary one (default: damped,paper).")
@click.option("--threshold", type=float, default=None,
              help="One threshold for every type (default: per type from the prior version, docs/estimator.md).")
@click.option("--thresholds", "thresholds_file", type=click.Path(dir_okay=False), default=None,
              help="Per-type thresholds file (written by 'homerisk evaluate --fit-thresholds').")
@click.option("--surfaces", type=click.Choice(["context", "paint"]), default="context", show_default=True,
              help="context: floors, walls, … raise their neighbours but are not painted and never decide; "
                   "paint: treat them as objects.")
@click.option("--classes", type=click.Path(dir_okay=False), default=None,
              help="Class names of 894-class label PNGs in frame folders (line k = id k, e.g. nyu894_names.txt).")
@click.option("--depth", type=click.Choice(["filled", "raw"]), default=None,
              help="Depth to take centroids from (NYU file and frame folders).")
@click.option("--household", type=click.Path(), default=None,
              help="Household TOML ([[resident]] name, age, sex): score for the people who live there.")
@click.option("--runner", default=None, metavar="threads|processes|dask[=ADDRESS]",
              help="Score in chunks on a Prefect task runner (recorded as a flow run).")
@click.option("--workers", type=int, default=None, help="Workers for --runner.")
@click.option("--chunk-size", type=int, default=None, help="Scenes per task with --runner (default 64).")
@click.option("--detector", default=None, metavar="NAME|PATH",
              help="Detect objects first (`default`: the shipped offline model; or an ONNX file); "
                   "frame folders then need no label PNG (docs/perception.md).")
@click.option("--detector-classes", type=click.Path(dir_okay=False), default=None,
              help="The detector's class names, one a line (default: from the model's metadata).")
@detector_options("--detector-threshold")
@command_options()
def score(source, prior, frames, mode, threshold, thresholds_file, surfaces, classes, depth, household, runner,
          workers, chunk_size, detector, detector_classes, det_threshold, input_size, class_map, home, as_json):
    """Score the scenes of SOURCE (NYU .mat, frame folder, scene JSON) into $HOME/scores/<RUN>/."""
    from estimator.sources import parse_frames, source_kind

    source_kind(source)  # a missing or unknown source is refused before anything loads
    modes = parse_modes(mode)
    wanted = parse_frames(frames)
    if not detector and (detector_classes or det_threshold is not None or input_size or class_map):
        raise UserError("--detector-classes, --detector-threshold, --input-size and --class-map need --detector.")
    if threshold is not None and not 0.0 <= threshold <= 1.0:
        raise UserError(f"--threshold {threshold} is outside [0, 1].")
    if threshold is not None and thresholds_file:
        raise UserError("Give --threshold or --thresholds, not both.")
    level = threshold if threshold is not None else (str(Path(thresholds_file).resolve()) if thresholds_file else "prior")
    from estimator.runs import read_run
    from priors.store import PriorStore  # lazy: after the source check: 'score /nonexistent' loads no pandas or cv2 (~1 s)

    store = PriorStore(home.priors)
    version = store.resolve(prior)
    params = {"frames": frames, "depth": depth, "classes": str(Path(classes).resolve()) if classes else None}
    source_options = {k: v for k, v in (("depth", depth), ("classes", params["classes"])) if v}
    options = {"modes": list(modes), "threshold": level, "surfaces": surfaces}
    notes = []
    if household:   # checked here, before anything runs: one sentence per problem
        from estimator.household import assign, definitions, fallback_sentence, read_household

        residents = read_household(household)
        note = fallback_sentence(assign(residents, definitions(store.manifest(version)), version), version)
        notes += [note] if note else []
        options["household"] = os.path.abspath(household)   # the path, never the data, is the flow's parameter

    from estimator.scene import NoDepthWarning

    detected = None
    if detector:   # detect first (checked before any frame is read), then score the scene JSON it wrote
        from perception.detect import detect_source, make_detector, new_detection_id

        source_kind(source)
        model = make_detector(detector, home.models, classes=detector_classes, threshold=det_threshold,
                              input_size=input_size)
        scenes_json = home.detections / new_detection_id() / "scenes.json"
        with progress(as_json, "detect", total=len(wanted) if wanted else None) as advance:
            detected = detect_source(source, model, scenes_json, frames=frames, class_map=class_map,
                                     source_options=source_options, progress=advance)
        params.update(frames=None, depth=None, classes=None, detector={
            **detected["model"], "scenes_json": detected["path"], "source": os.path.realpath(source),
            "frames": frames, "unmapped": detected["unmapped"], "fates": detected["fates"]})
        source, frames, source_options = detected["path"], None, {}
    with progress(as_json, "score", total=len(wanted) if wanted else None) as advance, \
            warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", NoDepthWarning)
        run_dir = commands.score(home, source, version, frames, options=options,
                                 source_options=source_options or None, batch={}, params=params,
                                 runner=runner, workers=workers, chunk_size=chunk_size,
                                 run_source=os.path.realpath(source), progress=advance)  # a Prefect flow run
    depth_warnings = list(dict.fromkeys(str(w.message) for w in caught if issubclass(w.category, NoDepthWarning)))
    for message in depth_warnings:
        click.echo(f"warning: {message}", err=True)
    run = read_run(run_dir)
    risky = run.scenes[run.scenes["risky"]].groupby("accident_type")["scene_id"].nunique()
    out = {"run": run.meta["run"], "path": str(run_dir), "prior_version": version, "modes": run.modes,
           "scenes": run.meta["scenes"], "objects": run.meta["objects"], "threshold": threshold,
           "thresholds": run.meta["params"].get("thresholds", {}), "threshold_rule": run.meta["params"].get("threshold_rule"),
           "surfaces": run.meta["params"].get("surfaces", surfaces),
           "risky_scenes": {t: int(risky.get(t, 0)) for t in run.meta.get("types", [])},
           "warnings": notes + depth_warnings}
    if household:
        out.update(household=run.meta.get("household"))
    if detected:
        out.update(detector=run.meta.get("detector"), detections=detected["detections"], unmapped=detected["unmapped"])
    emit(out, as_json, _human)
