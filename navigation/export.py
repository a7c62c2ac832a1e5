"""``homerisk export costmap``: a score run's maps as costmap files, the depth re-read from the
run's source (``run.json`` ``source``, through ``estimator.sources.load_scenes``, as the report
re-reads the RGB). Everything is computed before anything is written."""
from __future__ import annotations

from pathlib import Path

from estimator.decisions import run_thresholds
from estimator.run_folders import run_source
from estimator.runs import read_run
from estimator.scene import Scene
from estimator.sources import load_scenes
from navigation.files import write_costmaps
from navigation.floor import floor_labels
from navigation.grid import DEFAULT_MAX_HEIGHT, DEFAULT_RESOLUTION, _check, scene_costmap
from priors.store import PriorStore
from warehouse.errors import UserError


def parse_types(spec, available) -> tuple[str, ...]:
    """``"cut,fire"`` or a sequence → the chosen types, each one the run scored."""
    if spec is None:
        return tuple(available)
    names = [t.strip() for t in (spec.split(",") if isinstance(spec, str) else spec) if t.strip()]
    if not names or len(set(names)) != len(names):
        raise UserError(f"--types {spec!r} must name each accident type once, e.g. cut,fire,fall.")
    unknown = [t for t in names if t not in available]
    if unknown:
        raise UserError(f"--types {', '.join(unknown)} was not scored in this run; it has {', '.join(available)}.")
    return tuple(names)


def reload_scenes(meta: dict, wanted: list[str]) -> dict[str, Scene]:
    """The run's scenes ``wanted``, re-read from its source with the depth option it was scored with."""
    source, frames = run_source(meta)
    if not source or not Path(source).exists():
        raise UserError(f"Run {meta.get('run')}'s source {source or '(none recorded)'} is not available, "
                        "so its depth cannot be re-read.")
    depth = (meta.get("params") or {}).get("depth")
    options = {"depth": depth} if depth else {}
    left, out = set(wanted), {}
    for scene in load_scenes(source, frames=frames, **options):
        if scene.scene_id in left:
            out[scene.scene_id] = scene
            left.discard(scene.scene_id)
            if not left:
                break
    if left:
        raise UserError(f"Scene {sorted(left)[0]} of run {meta.get('run')} is no longer in its source {source}.")
    return out


def run_floor_classes(priors_dir, version: str | None) -> frozenset[str] | None:
    """The floor classes of the vocabulary stored with a prior version; None when it is not there."""
    if not version:
        return None
    try:
        path = PriorStore(priors_dir).vocabulary_path(version)
    except UserError:
        return None
    return floor_labels(str(path)) if path.is_file() else None


def export_run(run_dir, out_dir=None, *, scenes=None, mode: str | None = None, types=None,
               resolution: float = DEFAULT_RESOLUTION, max_height: float = DEFAULT_MAX_HEIGHT,
               keepout_threshold: float | None = None, camera_height: float | None = None,
               camera_pitch: float | None = None, floor_classes=None, priors_dir=None) -> dict:
    """Costmap files of a run's scenes (all, or ``scenes``) in ``out_dir`` (default
    ``<run>/costmap/``); returns the ``export.json`` manifest (``files``, ``scenes``, …).

    Floor classes: ``floor_classes``, else those of the vocabulary the run's prior version was
    built with (when ``priors_dir`` still holds it), else the default vocabulary's."""
    if (camera_height is None) != (camera_pitch is None):
        raise UserError("--camera-height and --camera-pitch go together; give both or neither.")
    run = read_run(run_dir, mode)
    meta, params = run.meta, run.meta.get("params") or {}
    available = list(meta.get("types") or params.get("types") or dict.fromkeys(run.scenes["accident_type"]))
    chosen = parse_types(types, available)
    # default: the run's own decision thresholds, per type
    threshold = run_thresholds(params, chosen) if keepout_threshold is None else float(keepout_threshold)
    _check(resolution, max_height, threshold)
    ids = [str(s) for s in (meta.get("scene_ids") or dict.fromkeys(run.scenes["scene_id"]))]
    wanted = list(dict.fromkeys([scenes] if isinstance(scenes, str) else scenes)) if scenes else ids
    unknown = [s for s in wanted if s not in ids]
    if unknown:
        raise UserError(f"Scene {unknown[0]!r} is not in run {meta.get('run')}; it has {len(ids)} scenes "
                        f"({', '.join(ids[:5])}{', …' if len(ids) > 5 else ''}).")
    if floor_classes is None and priors_dir is not None:
        floor_classes = run_floor_classes(priors_dir, meta.get("prior_version"))
    maps = {sid: run.heatmaps(sid) for sid in wanted}
    loaded = reload_scenes(meta, wanted)
    costmaps = [scene_costmap(loaded[sid], maps[sid], types=chosen, mode=run.mode, resolution=resolution,
                              max_height=max_height, keepout_threshold=threshold, floor_classes=floor_classes,
                              camera_height=camera_height, camera_pitch=camera_pitch) for sid in wanted]
    out = Path(out_dir) if out_dir is not None else Path(run_dir) / "costmap"
    return write_costmaps(costmaps, out, meta={"run": meta.get("run"), "run_dir": str(run_dir), "mode": run.mode,
                                               "types": list(chosen), "source": run_source(meta)[0]})
