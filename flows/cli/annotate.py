"""``homerisk annotate SOURCE [--frames SPEC] | --run RUN``: serve the annotation web app (issue 13);
``homerisk annotate --set NAME --status``: how far a set is."""
from __future__ import annotations

import json
from datetime import datetime, timezone

import click

from estimator.run_folders import resolve_run
from flows import interrupts
from flows.cli.common import command_options, emit, progress
from warehouse.errors import UserError


def _status_text(out: dict) -> str:
    agree = out["agreement"] or {}
    fmt = lambda v: "n/a" if v is None else f"{v:.3f}"   # noqa: E731
    total = f" of {out['scenes']}" if out["scenes"] else ""
    lines = [f"set {out['set']}: {out['lines']} annotations, {out['scenes_annotated']}{total} scenes annotated, "
             f"{len(out['annotators'])} annotators",
             f"Fleiss' kappa so far: risk {fmt(agree.get('fleiss_kappa_risk'))}, type {fmt(agree.get('fleiss_kappa_type'))}"]
    lines += [f"  {a['name']}: {a['scenes']}{total} scenes" for a in out["annotators"]]
    lines.append(f"annotations: {out['annotations']}")
    return "\n".join(lines)


@click.command()
@click.argument("source", required=False, type=click.Path())
@click.option("--frames", default=None, help="Frames of SOURCE, e.g. 1-20,25 (1-based NYU frame numbers).")
@click.option("--run", "run", default=None, help="Annotate a score run's scenes: id under $HOME/scores, `latest`, or a folder.")
@click.option("--set", "set_name", default=None, help="Annotation set (default: the source's or run's name).")
@click.option("--port", type=click.IntRange(0, 65535), default=0, show_default="a free port", help="Port to listen on.")
@click.option("--host", default="127.0.0.1", show_default=True, help="Address to listen on; other than loopback needs a token.")
@click.option("--token", default=None, help="Token every request must carry (generated when --host is not loopback).")
@click.option("--show-model", is_flag=True, help="Show the run's maps (review sessions; hidden by default).")
@click.option("--status", is_flag=True, help="Show annotators, scenes done and Fleiss' kappa of the set, and exit.")
@command_options()
def annotate(source, frames, run, set_name, port, host, token, show_model, status, home, as_json):
    """Serve the annotation web app for SOURCE or --run RUN, saving to $HOME/annotations/<set>/."""
    from annotation.store import AnnotationStore, default_set_name, set_dir  # lazy: 'annotate --help' loads no cv2 (~0.2 s)

    if source and run:
        raise UserError("Give either SOURCE or --run, not both.")
    run_dir = resolve_run(home.scores, run) if run else None
    name = set_name or (run_dir.name if run_dir else default_set_name(source) if source else None)
    if status:
        if not name:
            raise UserError("--status needs --set NAME (or the SOURCE or --run the set was named after).")
        folder = set_dir(home.annotations, name)
        if not folder.is_dir():
            raise UserError(f"There is no annotation set {name!r} under {home.annotations}.")
        from annotation.status import set_status
        from annotation.scenes import DEFAULT_TYPES

        meta = AnnotationStore(folder, DEFAULT_TYPES).read_meta() or {}
        emit(set_status(AnnotationStore(folder, meta.get("types") or DEFAULT_TYPES), name), as_json, _status_text)
        return
    if not source and not run_dir:
        raise UserError("Give the scenes to annotate: a SOURCE (NYU .mat, frame folder, scene JSON) or --run RUN.")
    if frames and run_dir:
        raise UserError("--frames applies to a SOURCE; a run's frames are the ones it scored.")
    if show_model and not run_dir:
        raise UserError("--show-model needs --run RUN: a source alone has no model maps.")
    _serve(home, source, frames, run_dir, name, port, host, token, show_model, as_json)


def _serve(home, source, frames, run_dir, name, port, host, token, show_model, as_json):
    from annotation import scenes as scene_sets  # lazy: FastAPI, pandas, cv2 (~1.3 s) only to serve
    from annotation.app import create_app
    from annotation.server import access, bind, serve, url_of
    from annotation.store import AnnotationStore, set_dir

    folder = set_dir(home.annotations, name)
    required, hosts = access(host, token)
    with progress(as_json, "loading scenes") as advance:
        scenes = (scene_sets.scenes_from_run(run_dir, progress=advance) if run_dir
                  else scene_sets.scenes_from_source(source, frames, progress=advance))
    store = AnnotationStore(folder, scenes.types)
    store.remove_leftovers()           # a killed save's temp file, under the set's lock
    before = store.check()             # a damaged file is refused now, not at the first save
    sock = bind(host, port)
    store.write_meta({"set": name, "source": scenes.source, "frames": frames, "run": str(run_dir) if run_dir else None,
                      "types": list(scenes.types), "scene_ids": [s.scene_id for s in scenes.scenes],
                      "updated_at": datetime.now(timezone.utc).isoformat(timespec="seconds")})
    app = create_app(scenes, store, set_name=name, token=required, show_model=show_model, allowed_hosts=hosts)
    url = url_of(sock, host, required)

    def started():
        if as_json:
            click.echo(json.dumps({"url": url, "set": name, "scenes": len(scenes), "annotations": str(store.path),
                                   "lines": before, "token": required, "show_model": show_model}), nl=True)
        else:
            click.echo(f"Annotating set {name}: {len(scenes)} scenes, {before} annotations so far"
                       + (" (model maps shown)" if show_model else ""))
            click.echo(f"Open {url}")
            if required and not token:
                click.echo(f"Token (generated; every request needs it): {required}")
            click.echo("Press Ctrl-C to stop.")

    with interrupts.serving():  # Ctrl-C / SIGTERM is how annotate stops: its own summary, exit 0
        serve(app, sock, on_started=started)
    rows = store.rows()
    out = {"annotations": str(store.path), "set": name, "lines": len(rows),
           "annotators": len({r["annotator"] for r in rows})}
    emit(out, as_json, lambda o: f"Stopped. Annotations: {o['annotations']} ({o['lines']} lines from {o['annotators']} annotators)")
