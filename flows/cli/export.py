"""``homerisk export costmap --run RUN``: a run's risk as nav2 costmap filter masks (docs/navigation.md)."""
from __future__ import annotations

import click

from estimator.run_folders import resolve_run
from flows.cli import SuggestingGroup
from flows.cli.common import command_options, emit


def _human(out: dict) -> str:
    lines = [f"run {out['run']} ({out['mode']}): {len(out['scenes'])} scenes, {len(out['files'])} files in {out['out']}"]
    for s in out["scenes"]:
        p = s["plane"]
        residual = "n/a" if p["residual_m"] is None else f"{100 * p['residual_m']:.1f} cm"
        lines.append(f"  {s['scene_id']}: floor from {p['source']} (median residual {residual}, camera "
                     f"{p['camera_height_m']:.2f} m up, pitched {p['pitch_deg']:.1f}°), {s['width']}×{s['height']} cells "
                     f"of {s['resolution']} m, {s['area_seen_m2']:.1f} m² seen")
    return "\n".join(lines)


@click.group(cls=SuggestingGroup)
def export():
    """Export a score run's risk for other tools."""


@export.command()
@click.option("--run", "run", required=True, help="Run id under $HOME/scores, `latest`, or a run folder.")
@click.option("--scene", "scenes", multiple=True, help="Scene id (repeatable; default: every scene of the run).")
@click.option("--mode", default=None, help="Propagation mode whose maps to use (default: the run's primary).")
@click.option("--types", default=None, help="Accident types, e.g. cut,fire,fall (default: all the run scored).")
@click.option("--resolution", type=float, default=0.05, show_default=True, help="Metres per cell.")
@click.option("--max-height", type=float, default=2.0, show_default=True,
              help="Only points up to this height above the floor (metres) count.")
@click.option("--keepout-threshold", type=float, default=None,
              help="Keep out of cells whose risk reaches this (default: the run's decision threshold).")
@click.option("--camera-height", type=float, default=None, help="Metres above the floor, when no floor is seen.")
@click.option("--camera-pitch", type=float, default=None, help="Degrees the camera looks down, with --camera-height.")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default=None,
              help="Folder to write into (default: <run>/costmap/).")
@command_options()
def costmap(run, scenes, mode, types, resolution, max_height, keepout_threshold, camera_height, camera_pitch,
            out_dir, home, as_json):
    """Top-down risk grids of a run's scenes as nav2 speed and keepout masks (map_server YAML + image)."""
    from navigation.export import export_run  # lazy: keeps 'export --help' from loading the core (~0.8 s)

    out = export_run(resolve_run(home.scores, run), out_dir, scenes=list(scenes) or None, mode=mode, types=types,
                     resolution=resolution, max_height=max_height, keepout_threshold=keepout_threshold,
                     camera_height=camera_height, camera_pitch=camera_pitch, priors_dir=home.priors)
    emit(out, as_json, _human)
