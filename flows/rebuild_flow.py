"""The ``rebuild`` flow: (fetch →) ingest what is new in ``$HOME/inbox`` → build priors → report.

Profile of an inbox file: a sidecar ``<file>.profile`` (its first line: a profile name, or a
``.toml`` path relative to the inbox), else the first naming rule that matches
(:data:`flows.settings.DEFAULT_PROFILE_RULES`, extended in ``homerisk.toml``). Files with no
profile are left alone and listed in the result as ``unassigned``. Files already ingested are
recognised by the warehouse (same sha256) and load nothing; the same inputs and parameters give the
same version id, so a rebuild with nothing new publishes nothing (no version, report or artifact).
"""
from __future__ import annotations

from dataclasses import asdict

from prefect import flow, get_run_logger, task

from flows.fetch_flow import fetch_task
from flows.hygiene import hold_home
from flows.ingest_flow import ingest_task
from flows.priors_flow import build_artifacts_task, build_task
from flows.report_flow import report_task
from flows.settings import inbox_exports, load_settings
from warehouse.home import Home


@task(name="plan-inbox")
def plan_task(home: str) -> dict:
    """Group the inbox's export files by profile; ``groups`` (profile → files) and ``unassigned``."""
    h = Home.resolve(home)
    settings = load_settings(h)
    groups: dict[str, list[str]] = {}
    unassigned = []
    for path in inbox_exports(h.inbox):
        profile = settings.profile_for(path)
        if profile is None:
            unassigned.append(str(path))
        else:
            groups.setdefault(profile, []).append(str(path))
    logger = get_run_logger()
    for path in unassigned:
        logger.warning("%s has no profile (no %s.profile sidecar, no naming rule): left alone", path, path)
    return {"groups": groups, "unassigned": unassigned}


@flow(name="rebuild")
def rebuild_flow(home: str, fetch: bool = True, params: dict | None = None) -> dict:
    """Fetch the configured sources, ingest the inbox, build, report; publishes only what is new."""
    logger = get_run_logger()
    h = Home.resolve(home)
    hold_home(h)  # a served run is a process of its own: it cleans stale staging and protects its own
    settings = load_settings(h)
    fetched = []
    if fetch and settings.sources:
        fetched = [fetch_task(s, str(h.inbox), settings.neiss_url, asdict(settings.fetch_policy))
                   for s in settings.sources]
    plan = plan_task(str(h.root))
    batches = []
    for profile, files in plan["groups"].items():
        batches += ingest_task(str(h.warehouse), files, profile, {})
    result = {"fetched": fetched, "batches": batches, "unassigned": plan["unassigned"],
              "version": None, "published": False, "report": None}
    if not h.warehouse.exists():
        logger.info("the warehouse is empty and the inbox holds no export: nothing to build")
        return result
    build = build_task(str(h.warehouse), str(h.priors), {**settings.build_params, **(params or {})})
    result.update(version=build["version"], published=build["published"])
    if not build["published"] and (h.reports / build["version"] / "index.html").exists():
        logger.info("nothing changed: version %s already exists, nothing published", build["version"])
        return result
    if not build["published"]:  # a version an earlier run (or `priors build`) left without its report
        logger.info("version %s exists without a report: writing it", build["version"])
    result["report"] = report_task(str(h.priors), build["version"], str(h.reports), None)
    build_artifacts_task(str(h.priors), build["version"], result["report"])
    return result

