"""The ``ingest`` flow: load export files into the warehouse, one task per profile group."""
from __future__ import annotations

from prefect import flow, get_run_logger, task

from flows import runtime
from warehouse.home import Home


@task(name="ingest-files")
def ingest_task(db_path: str, files: list[str], profile: str, options: dict) -> list[dict]:
    """``warehouse.ingest.ingest_files`` on one profile's files; the batch summaries."""
    from warehouse.ingest import ingest_files  # lazy: 'serve' starts without the core (~1 s); tests' fakes stand in

    batches = ingest_files(db_path, files, profile, progress=runtime.progress_hook, **options)
    logger = get_run_logger()
    for b in batches:
        logger.info("%s: read %s, loaded %s, rejected %s, duplicate %s%s", b["file"], b["rows_read"],
                    b["rows_loaded"], b["rows_rejected"], b["rows_duplicate"], " (already ingested)" if b.get("skipped") else "")
    return batches


@flow(name="ingest", log_prints=False)
def ingest_flow(home: str, files: list[str], profile: str, options: dict | None = None) -> list[dict]:
    """Load ``files`` (one profile) into ``$HOME/warehouse.duckdb``."""
    return ingest_task(str(Home.resolve(home).warehouse), [str(f) for f in files], profile, options or {})

