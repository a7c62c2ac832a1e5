"""Write the report of one prior version (and optionally one score run): ``<reports>/<V>/index.html``
(self-contained, pictures as data URIs) and its Markdown twin ``index.md`` with the pictures beside it."""
from __future__ import annotations

import base64
import math
import os
import re
import shutil
import tempfile
from datetime import datetime, timezone
from pathlib import Path

import jinja2

from priors.store import PriorStore
from reports import population_section, prior_section, quality_section
from reports.prior_section import Picture
from warehouse.atomic import replace_folder

TEMPLATES = Path(__file__).with_name("templates")


def write_report(priors_dir, version, reports_dir, *, run_dir=None, prior_quality: dict | None = None,
                 synthetic: bool | None = None, warehouse=None, quality_origin: str | None = None,
                 annotations=None, household_run=None) -> Path:
    """Render the report of ``version`` (an id or ``latest``) and return the path of ``index.html``.

    ``warehouse``: the DuckDB warehouse the version was built from; the prior quality is then computed
    by ``priors.evaluate.evaluate_priors`` (or reused from the report folder's ``quality.json``).
    ``prior_quality``: figures of ``homerisk priors evaluate V --json`` to show instead; they must be
    of this version (``quality_origin`` names where they came from in the error). ``synthetic``
    forces the synthetic-data notice on or off (default: shown when the version's inputs include a
    synthetic batch, the run's scenes are generated or its annotators simulated; :func:`synthetic_notice`).
    ``annotations``: the annotation file of the run's per-scene human maps (default: the one its
    ``evaluation.json`` used). ``household_run``: a household run of the same scenes whose maps go
    beside ``run_dir``'s (a household run as ``run_dir`` brings its own). The folder is replaced as
    a whole, so a reader never sees half a report.
    """
    return render_report(PriorStore(priors_dir), version, reports_dir, run_dir=run_dir,
                         prior_quality=prior_quality, synthetic=synthetic, warehouse=warehouse,
                         quality_origin=quality_origin, annotations=annotations, household_run=household_run)


def render_report(store, version, reports_dir, *, run_dir=None, prior_quality=None, synthetic=None,
                  warehouse=None, quality_origin=None, annotations=None, household_run=None) -> Path:
    """:func:`write_report` on any object with the ``PriorStore`` methods (``resolve``, ``load``, ``list``, ``diff``)."""
    version = store.resolve(version)
    prior = store.load(version)
    manifest = prior.manifest
    types = list(prior.types)
    target = Path(reports_dir) / version
    figures, note = _quality(store, version, manifest, target, prior_quality, warehouse,
                             quality_origin or "The prior quality figures given")
    objects = prior_section.top_objects(prior.object_risk, types)
    pairs = prior_section.top_pairs(prior.pair_risk, types)
    pictures = prior_section.prior_pictures(objects, pairs)
    quality, quality_pictures = quality_section.content(figures, manifest, note)
    pictures.extend(quality_pictures)
    previous = _previous_version(store, version)
    run = None
    if run_dir is not None:
        from reports.run_section import run_content  # lazy: a report without a run loads no numba or scipy (~1 s)

        run, run_pictures = run_content(Path(run_dir), annotations=annotations,
                                        household_run=Path(household_run) if household_run else None)
        pictures.extend(run_pictures)
    flagged = synthetic_notice(manifest, run, synthetic)
    context = {
        "version": version, "generated_at": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "synthetic": flagged, "types": types, "lineage": prior_section.lineage(manifest),
        "previous": previous, "diff": prior_section.diff_rows(store.diff(previous, version)) if previous else None,
        "objects": objects, "pairs": pairs, "excluded": prior_section.excluded(prior.object_risk),
        "quality": quality, "run": run, "populations": population_section.population_tables(prior, types),
        "counts": {"objects": int(prior.object_risk["object"].nunique()),
                   "kept": int(prior.object_risk.loc[~prior.object_risk["excluded"].astype(bool), "object"].nunique()),
                   "pairs": int(prior.pair_risk[["object_a", "object_b"]].drop_duplicates().shape[0])},
    }
    return _publish(target, context, pictures, figures)


def synthetic_notice(manifest: dict, run: dict | None, forced: bool | None = None) -> dict | None:
    """What the "Synthetic data" notice names, or None for no notice: the version's synthetic input
    batches, the run's generated scenes, its simulated annotators. ``forced`` True shows it even when
    nothing is detected, False never."""
    if forced is False:
        return None
    parts = {"inputs": prior_section.synthetic_inputs(manifest),
             "scenes": bool(run and run["synthetic"]["scenes"]),
             "annotators": list(run["synthetic"]["annotators"]) if run else []}
    if any(parts.values()):
        return {**parts, "forced": False}
    return {"inputs": [], "scenes": False, "annotators": [], "forced": True} if forced else None


def _quality(store, version: str, manifest: dict, target: Path, given, warehouse, origin: str):
    """The prior quality figures to show and, when there are none, why: the given ones (checked to be
    of this version), else computed from the warehouse, else the manifest's own entry."""
    if given is not None:
        quality_section.check_version(given, version, origin)
        return given, None
    if warehouse is not None:
        figures, note = quality_section.compute(warehouse, getattr(store, "dir", None), version, manifest, target)
        if figures is not None:
            return figures, None
    else:
        note = None
    own = manifest.get("evaluation") or manifest.get("quality")
    if own and own.get("version") in (None, version):
        return own, None
    return None, note


def _previous_version(store, version: str) -> str | None:
    """The version published just before ``version`` (``store.list()`` is newest first)."""
    ids = [v["version"] for v in store.list() if not v.get("problem")]   # a damaged version is no baseline
    if version in ids and ids.index(version) + 1 < len(ids):
        return ids[ids.index(version) + 1]
    return None


_TAG_START = re.compile(r"<(?=[A-Za-z/!?])")


def _markdown_text(value):
    """A value from data in the Markdown report: a ``<`` that could open an HTML tag becomes ``&lt;`` (Markdown
    viewers render raw HTML); the HTML report is escaped by Jinja's autoescape."""
    return _TAG_START.sub("&lt;", value) if isinstance(value, str) else value


def _environment(markdown: bool = False) -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), autoescape=jinja2.select_autoescape(["html", "html.j2"]),
                             trim_blocks=True, lstrip_blocks=True, undefined=jinja2.StrictUndefined,
                             finalize=_markdown_text if markdown else None)
    env.filters["num"] = _num
    env.filters["exact"] = _exact
    env.filters["cell"] = lambda v: str(_num(v)).replace("|", "\\|").replace("\n", " ")
    return env


def _exact(value):
    """A parameter as it was given: floats in their shortest exact form (0.0005, not 0.001), others as :func:`_num`."""
    if isinstance(value, float) and math.isfinite(value):
        return repr(value)
    return _num(value)


def _num(value, digits: int = 3):
    """Floats to ``digits`` decimals, missing values as an en dash; everything else unchanged."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        text = f"{value:.{digits}f}"
        return text[1:] if text.startswith("-") and float(text) == 0 else text   # no "-0.000"
    return value


def _publish(target: Path, context: dict, pictures: list[Picture], quality: dict | None = None) -> Path:
    env = _environment()
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
    try:
        (staging / "pictures").mkdir()
        for p in pictures:
            (staging / "pictures" / p.file_name).write_bytes(p.data)
        uris = {p.name: f"data:image/{p.kind};base64," + base64.b64encode(p.data).decode("ascii") for p in pictures}
        captions = {p.name: p.caption for p in pictures}
        html = env.get_template("index.html.j2").render(**context, picture=uris, caption=captions)
        files = {p.name: f"pictures/{p.file_name}" for p in pictures}
        markdown = _environment(markdown=True).get_template("index.md.j2").render(**context, picture=files, caption=captions)
        (staging / "index.html").write_text(html, encoding="utf-8")
        (staging / "index.md").write_text(markdown, encoding="utf-8")
        quality_section.save(quality, staging)
        os.chmod(staging, 0o755)
        replace_folder(staging, target)          # one atomic swap: never only .<V>.old
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return target / "index.html"
