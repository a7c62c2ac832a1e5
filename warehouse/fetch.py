"""Download accident exports into the inbox: streamed, resumable, retried, checksummed (DESIGN §5).

``fetch_one("neiss:2023" or "https://…/x.csv", into)`` downloads a source to ``into``:

- the body is streamed to ``.<name>.part`` beside the target, hashed as it arrives, and moved into
  place (``os.replace``) only when it is complete (its length matches ``Content-Length``);
- an interrupted transfer resumes with ``Range: bytes=N-`` (and ``If-Range`` on the validator seen
  first), in the same call after a dropped connection and in a later call after a killed process;
  a server that ignores the range (``200``) restarts the file from zero;
- transient failures (connection errors, time-outs, 408/425/429/5xx) are retried with exponential
  back-off; anything else (404, 403, …) is a :class:`UserError` at once;
- a target that is already there is skipped when its record in ``.fetched.json`` matches the
  server's validators (``304`` to a conditional request), or when the downloaded bytes hash to the
  same sha256.

Plain Python (``requests``); no Prefect. The Prefect flow wraps :func:`fetch_one`.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable
from urllib.parse import unquote, urlparse

import requests
from filelock import FileLock

from warehouse.errors import UserError
from warehouse.files import sha256_file

#: The CPSC NEISS yearly export ("archived data", numeric codes), one file per year.
NEISS_URL_TEMPLATE = "https://www.cpsc.gov/cgibin/NEISSQuery/Data/Archived%20Data/{year}/neiss{year}.xlsx"
#: Environment variable overriding :data:`NEISS_URL_TEMPLATE` (``{year}`` is filled in).
NEISS_URL_ENV = "HOMERISK_NEISS_URL"
RECORD_NAME = ".fetched.json"
TRANSIENT_STATUS = frozenset({408, 425, 429, 500, 502, 503, 504})
CHUNK = 1 << 16  # small reads: a broken transfer keeps everything up to the last read


@dataclass(frozen=True)
class FetchPolicy:
    """How hard to try: attempts per file, back-off (doubling, capped), per-read time-out."""

    attempts: int = 5
    backoff_s: float = 1.0
    backoff_max_s: float = 30.0
    timeout_s: float = 30.0
    connect_timeout_s: float = 10.0


class TransientError(Exception):
    """A failure worth retrying (the transfer may resume where it stopped)."""


class TransferIncomplete(UserError):
    """Every attempt failed transiently; a later run resumes from the part file."""


def resolve_source(source: str, neiss_template: str | None = None) -> str:
    """``neiss:YEAR`` → the CPSC yearly file's URL; an ``http(s)://`` URL as it is."""
    source = source.strip()
    match = re.fullmatch(r"neiss:(\d{4})", source, flags=re.IGNORECASE)
    if match:
        template = neiss_template or os.environ.get(NEISS_URL_ENV) or NEISS_URL_TEMPLATE
        if "{year}" not in template:
            raise UserError(f"The NEISS address template {template!r} has no {{year}} placeholder.")
        return template.format(year=match.group(1))
    if source.lower().startswith("neiss:"):
        raise UserError(f"The source {source!r} is not neiss:YEAR with a four-digit year.")
    parsed = urlparse(source)
    if parsed.scheme not in ("http", "https") or not parsed.netloc:
        raise UserError(f"The source {source!r} is neither an http(s) URL nor neiss:YEAR.")
    return source


def target_name(url: str) -> str:
    """The file name a URL is saved under: the last path segment, decoded and made safe."""
    name = unquote(Path(urlparse(url).path).name)
    name = re.sub(r"[^\w.\-]+", "_", name).strip("._")
    return name or "download"


def _read_records(into: Path) -> dict:
    try:
        return json.loads((into / RECORD_NAME).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return {}


def _write_records(into: Path, records: dict) -> None:
    tmp = into / (RECORD_NAME + ".tmp")
    tmp.write_text(json.dumps(records, indent=2, sort_keys=True))
    os.replace(tmp, into / RECORD_NAME)


def _validators(response: requests.Response) -> dict:
    return {k: response.headers[h] for k, h in (("etag", "ETag"), ("last_modified", "Last-Modified"))
            if h in response.headers}


def _total_length(response: requests.Response, offset: int) -> int | None:
    """The full size of the resource, from ``Content-Range`` (206) or ``Content-Length`` (200)."""
    if response.status_code == 206:
        match = re.search(r"/(\d+)\s*$", response.headers.get("Content-Range", ""))
        return int(match.group(1)) if match else None
    length = response.headers.get("Content-Length")
    return int(length) if length is not None and length.isdigit() else None


class _Download:
    """One file's transfer state: the part file, its meta (validator, url) and the running hash."""

    def __init__(self, url: str, target: Path):
        self.url, self.target = url, target
        self.part = target.with_name(f".{target.name}.part")
        self.meta_path = target.with_name(f".{target.name}.part.json")

    def meta(self) -> dict:
        try:
            meta = json.loads(self.meta_path.read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            return {}
        return meta if meta.get("url") == self.url else {}

    def offset(self) -> int:
        if self.part.exists() and self.meta():
            return self.part.stat().st_size
        self.part.unlink(missing_ok=True)
        return 0

    def discard(self) -> None:
        self.part.unlink(missing_ok=True)
        self.meta_path.unlink(missing_ok=True)

    def attempt(self, session: requests.Session, policy: FetchPolicy, record: dict | None,
                progress: Callable[[int], None] | None) -> tuple[str, dict] | None:
        """One request; returns ``(sha256, validators)`` when complete, ``None`` for 304 (unchanged)."""
        offset = self.offset()
        meta = self.meta()
        headers = {"Accept-Encoding": "identity"}
        if offset:
            headers["Range"] = f"bytes={offset}-"
            strong = meta.get("etag") if not str(meta.get("etag", "W/")).startswith("W/") else None
            if strong or meta.get("last_modified"):  # If-Range needs a strong validator
                headers["If-Range"] = strong or meta["last_modified"]
        elif record and self.target.exists():
            if record.get("etag"):
                headers["If-None-Match"] = record["etag"]
            if record.get("last_modified"):
                headers["If-Modified-Since"] = record["last_modified"]
        try:
            response = session.get(self.url, headers=headers, stream=True,
                                   timeout=(policy.connect_timeout_s, policy.timeout_s))
        except (requests.ConnectionError, requests.Timeout) as err:
            raise TransientError(f"could not reach {self.url}: {err.__class__.__name__}") from err
        with response:
            status = response.status_code
            if status == 304:
                return None
            if status == 416 and offset:  # the part is stale or already whole: start over
                self.discard()
                raise TransientError(f"{self.url} refused the range {offset}-")
            if status in TRANSIENT_STATUS:
                raise TransientError(f"{self.url} answered HTTP {status}")
            if status not in (200, 206):
                raise UserError(f"Downloading {self.url} failed: the server answered HTTP {status} "
                                f"{response.reason or ''}".rstrip() + ".")
            if status == 200 and offset:  # range ignored (or If-Range failed): restart from zero
                offset = 0
            validators = _validators(response)
            total = _total_length(response, offset)
            self.meta_path.write_text(json.dumps({"url": self.url, "total": total, **validators}))
            digest = hashlib.sha256()
            if offset:
                with open(self.part, "rb") as handle:
                    for block in iter(lambda: handle.read(CHUNK), b""):
                        digest.update(block)
            written = offset
            try:
                with open(self.part, "ab" if offset else "wb") as out:
                    for block in response.iter_content(CHUNK):
                        out.write(block)
                        digest.update(block)
                        written += len(block)
                        if progress:
                            progress(len(block))
            except (requests.ConnectionError, requests.Timeout,
                    requests.exceptions.ChunkedEncodingError) as err:
                raise TransientError(f"the transfer of {self.url} broke off after {written} bytes") from err
            if total is not None and written != total:
                raise TransientError(f"the transfer of {self.url} stopped at {written} of {total} bytes")
            return digest.hexdigest(), validators


def fetch_one(source: str, into: str | os.PathLike, *, policy: FetchPolicy = FetchPolicy(),
              neiss_template: str | None = None, session: requests.Session | None = None,
              progress: Callable[[int], None] | None = None,
              sleep: Callable[[float], None] = time.sleep) -> dict:
    """Download one source into ``into``; returns ``path, sha256, bytes, url, skipped, attempts``."""
    url = resolve_source(source, neiss_template)
    into = Path(into)
    into.mkdir(parents=True, exist_ok=True)
    target = into / target_name(url)
    download = _Download(url, target)
    with FileLock(str(target.with_name(f".{target.name}.lock"))):  # one transfer per target at a time
        return _fetch_locked(download, url, into, target, policy=policy, session=session, progress=progress,
                             sleep=sleep)


def _fetch_locked(download: "_Download", url: str, into: Path, target: Path, *, policy: FetchPolicy,
                  session: requests.Session | None, progress, sleep) -> dict:
    records = _read_records(into)
    record = records.get(target.name) if records.get(target.name, {}).get("url") == url else None
    own_session = session is None
    session = session or requests.Session()
    try:
        for attempt in range(1, policy.attempts + 1):
            try:
                outcome = download.attempt(session, policy, record, progress)
                break
            except TransientError as err:
                if attempt == policy.attempts:
                    raise TransferIncomplete(f"Downloading {url} failed after {attempt} attempts: {err}; "
                                             f"run the fetch again to resume.") from err
                sleep(min(policy.backoff_max_s, policy.backoff_s * 2 ** (attempt - 1)))
    finally:
        if own_session:
            session.close()
    if outcome is None:  # 304: the file we have is the server's current one
        return {"path": str(target), "sha256": record["sha256"], "bytes": target.stat().st_size,
                "url": url, "skipped": True, "attempts": attempt}
    sha, validators = outcome
    skipped = target.exists() and sha256_file(target) == sha
    if skipped:
        download.discard()
    else:
        os.replace(download.part, target)
        download.meta_path.unlink(missing_ok=True)
    with FileLock(str(into / (RECORD_NAME + ".lock"))):  # other files' fetches update the record too
        records = _read_records(into)
        records[target.name] = {"url": url, "sha256": sha, "bytes": target.stat().st_size, **validators}
        _write_records(into, records)
    return {"path": str(target), "sha256": sha, "bytes": target.stat().st_size, "url": url,
            "skipped": skipped, "attempts": attempt}

