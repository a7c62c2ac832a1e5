"""``homerisk detect SOURCE --model NAME|PATH [--classes FILE] [--threshold T] [--input-size WxH] [--out FILE]``."""
from __future__ import annotations

from pathlib import Path

import click

from flows.cli.common import command_options, emit, progress
from perception.models import list_models as listing
from warehouse.errors import UserError


def _human_list(out: dict) -> str:
    lines = []
    for m in out["models"]:
        state = (f"sha256 {m['sha256'][:16]}…, {len(m['classes'] or [])} classes" if m["installed"]
                 else f"not installed: {m['install']}")
        lines.append(f"{m['name']}{' (default)' if m['default'] else ''}: {m['about']}\n  {state}\n  licence: {m['licence']}")
    lines.append("Any ONNX detector by path also works: --model my/yolov8s.onnx [--classes coco.txt] (docs/perception.md).")
    return "\n".join(lines)


def _human(out: dict) -> str:
    fates = ", ".join(f"{n} {k}" for k, n in out["fates"].items()) or "none"
    unmapped = ", ".join(f"{k} ×{n}" for k, n in out["unmapped"].items())
    return (f"{out['scenes']} scenes, {out['objects']} objects; {out['detections']} detections ({fates}) "
            f"by {out['model']['name']} (threshold {out['model']['threshold']}, input "
            f"{'x'.join(map(str, out['model']['input_size']))})"
            + (f"\n  unmapped classes (no prior object): {unmapped}" if unmapped else "")
            + f"\n  written: {out['path']}")


def detector_options(threshold_flag: str):
    """The options ``detect`` and ``score --detector`` share (``score`` has its own ``--threshold``)."""
    return lambda func: _with_options(func, threshold_flag)


def _with_options(func, threshold_flag: str):
    for option in reversed([
        click.option(threshold_flag, "det_threshold", type=float, default=None,
                     help="Detection score threshold (default: the model's own, else 0.25)."),
        click.option("--input-size", default=None, metavar="WxH",
                     help="The model's input size, e.g. 416x416 (default: the model's own)."),
        click.option("--class-map", type=click.Path(dir_okay=False), default=None,
                     help="detector_class,object CSV (default: priors/data/detector_classes.csv)."),
    ]):
        func = option(func)
    return func


@click.command()
@click.argument("source", type=click.Path(), required=False)
@click.option("--model", default="default", show_default=True,
              help="`default`, a shipped model name (see --list) or the path of an ONNX detector.")
@click.option("--classes", type=click.Path(dir_okay=False), default=None,
              help="The model's class names, one a line (default: from the model's metadata).")
@detector_options("--threshold")
@click.option("--frames", default=None, help="1-based NYU frame numbers, e.g. 1-20 or 1,5,9 (default: all).")
@click.option("--depth", type=click.Choice(["filled", "raw"]), default=None,
              help="Depth for masks and centroids (NYU file and frame folders).")
@click.option("--label-classes", type=click.Path(dir_okay=False), default=None,
              help="Names of 894-class label PNGs in frame folders (line k = id k).")
@click.option("--out", type=click.Path(dir_okay=False), default=None,
              help="Scene JSON to write (default: $HOME/detections/<id>/scenes.json).")
@click.option("--list", "list_models", is_flag=True, help="List the models that can be had here and exit.")
@command_options()
def detect(source, model, classes, det_threshold, input_size, class_map, frames, depth, label_classes, out,
           list_models, home, as_json):
    """Detect objects in the RGB-D frames of SOURCE and write them as scene JSON (DESIGN §6)."""
    if list_models:
        from perception.runtime import model_classes

        return emit({"models": listing(home.models, model_classes)}, as_json, _human_list)
    if not source:
        raise UserError("homerisk detect needs a SOURCE (a frame folder, an NYU .mat file or scene JSON), or --list.")
    from estimator.sources import parse_frames, source_kind  # lazy: 'score --help', 'detect --help' load no numpy, cv2
    from perception.detect import detect_source, make_detector, new_detection_id

    source_kind(source)                     # checked before the model is loaded
    wanted = parse_frames(frames)
    detector = make_detector(model, home.models, classes=classes, threshold=det_threshold, input_size=input_size)
    target = Path(out) if out else home.detections / new_detection_id() / "scenes.json"
    options = {"depth": depth, "classes": str(Path(label_classes).resolve()) if label_classes else None}
    with progress(as_json, "detect", total=len(wanted) if wanted else None) as advance:
        result = detect_source(source, detector, target, frames=frames, class_map=class_map,
                               source_options=options, progress=advance)
    emit(result, as_json, _human)
