"""The warehouse database: connecting (schema applied), the writers' lock, transactions."""
from __future__ import annotations

import math
import os
import shutil
import tempfile
import time
import weakref
from contextlib import contextmanager
from pathlib import Path
from typing import Callable, Iterator

import duckdb
from filelock import FileLock, Timeout

from warehouse.errors import UserError
from warehouse.home import SCRATCH_SUFFIX
from warehouse.sqlfiles import read_sql

CONFIG = {"autoinstall_known_extensions": False}
# Rows per row group of the tables a read-write connection appends to (DuckDB's default is 122,880).
# A batch writes its full row groups to the file while it is inserted; with the default, a batch
# under 122,880 reports has none, so all of it waits for the commit's checkpoint. Each thread
# compresses the row groups it fills: at 32,768 the two threads of a 2-core machine each fill one
# from a batch of 100,000 reports (at 65,536, one thread compressed nearly all of it). Measured on
# 1,000,000 reports, the file is 1.6 % larger than at 65,536, and 47 % larger at 16,384. It is an
# option of the attachment, not of the file: warehouses made before (or by plain DuckDB) attach
# the same.
ROW_GROUP_SIZE = 32_768
# Rows per row group of a batch's scratch catalog (:func:`scratch`). DuckDB scans a table on one
# thread per row group; a temp table keeps 122,880-row groups, so a batch of 100,000 reports staged
# there is scanned by one thread, however many the machine has.
SCRATCH_ROW_GROUP_SIZE = 16_384
_OPEN: "weakref.WeakSet[duckdb.DuckDBPyConnection]" = weakref.WeakSet()


def lock_timeout_s() -> float:
    """``HOMERISK_LOCK_TIMEOUT`` (seconds a second writer waits; default 120), checked."""
    text = os.environ.get("HOMERISK_LOCK_TIMEOUT", "120")
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value < 0:
        raise UserError(f"HOMERISK_LOCK_TIMEOUT={text!r} is not a number of seconds (e.g. 120).")
    return value


def interrupt_all() -> None:
    """Interrupt the queries running on every open connection (from a signal watcher thread)."""
    for con in _open_now():
        try:
            con.interrupt()
        except Exception:  # closed meanwhile
            pass


def _open_now() -> list[duckdb.DuckDBPyConnection]:
    """The open connections; another thread may open (an ingest's cursor) or drop one meanwhile,
    which makes copying the set fail now and then: try again."""
    for _ in range(100):
        try:
            return list(_OPEN)
        except RuntimeError:   # the set changed size during the copy
            continue
    return []


def connect(path: str | os.PathLike, read_only: bool = False, *,
            memory_limit: str | None = None, wait: float = 0.0) -> duckdb.DuckDBPyConnection:
    """Open the warehouse; read-write connections create it and apply ``sql/schema.sql``.

    ``memory_limit`` (e.g. ``"1GB"``) caps DuckDB's buffer memory; it spills to disk beyond it.
    ``wait``: seconds to wait while another process has the file open (:func:`open_waiting`; 0: refuse at once).
    """
    path = Path(path)
    if read_only and not path.exists():
        raise UserError(f"There is no warehouse at {path}; load data with `homerisk ingest` first.")
    if not read_only:
        path.parent.mkdir(parents=True, exist_ok=True)
    config = dict(CONFIG, **({"memory_limit": memory_limit} if memory_limit else {}))
    con = open_waiting(lambda: duckdb.connect(str(path), read_only=True, config=config) if read_only
                       else _attach(path, config), path, wait)
    _OPEN.add(con)
    if not read_only:   # one transaction: one WAL sync for the whole schema, not one per statement
        try:
            con.execute("BEGIN TRANSACTION;\n" + read_sql("schema.sql") + "\n;\nCOMMIT;")
        except BaseException:
            con.close()
            raise
    return con


def cursor(con: duckdb.DuckDBPyConnection) -> duckdb.DuckDBPyConnection:
    """Another connection to ``con``'s instance (its attached catalogs, not its temp tables), for
    work beside a statement of ``con``; interrupted with the others (:func:`interrupt_all`)."""
    cur = con.cursor()
    _OPEN.add(cur)
    return cur


def _attach(path: Path, config: dict) -> duckdb.DuckDBPyConnection:
    """A read-write connection to the warehouse file, attached as the default catalog ``warehouse``
    with :data:`ROW_GROUP_SIZE` rows per row group. DuckDB spills beside the file
    (``<file>.tmp``, as when it opens the file itself), not into the working directory."""
    con = duckdb.connect(config=dict(config, temp_directory=str(path) + ".tmp"))
    try:
        con.execute(f"ATTACH $path AS warehouse (ROW_GROUP_SIZE {ROW_GROUP_SIZE:d})", {"path": str(path)})
        con.execute("USE warehouse")
    except BaseException:
        con.close()
        raise
    return con


def attached_path(con: duckdb.DuckDBPyConnection) -> Path:
    """The warehouse file of a read-write connection (:func:`connect`)."""
    return Path(con.execute("select path from duckdb_databases() where database_name = 'warehouse'").fetchall()[0][0])


@contextmanager
def scratch(con: duckdb.DuckDBPyConnection) -> Iterator[Path]:
    """A scratch catalog ``scratch`` for one batch's staging tables: a DuckDB file with
    :data:`SCRATCH_ROW_GROUP_SIZE` rows per row group, in a folder beside the warehouse
    (``.<name>.scratch-*``: the disk the warehouse and DuckDB's spill files are on, not ``$TMPDIR``;
    one left by a killed ingest is removed by ``flows.hygiene``) of a read-write connection
    (:func:`connect`), searched after the warehouse, so
    that SQL names its tables unqualified. Yields the folder. When the block ends, whatever
    happens in it, the search path is restored, the catalog detached and the folder removed; a
    failure of those steps does not hide the block's own error."""
    db_path = attached_path(con)
    folder = Path(tempfile.mkdtemp(prefix=f".{db_path.name}{SCRATCH_SUFFIX}", dir=db_path.parent))
    search_path = con.execute("select current_setting('search_path')").fetchall()[0][0]   # USE warehouse's
    steps = [("SET search_path = $path", {"path": search_path}), ("DETACH scratch", None)]
    try:
        con.execute(f"ATTACH $path AS scratch (ROW_GROUP_SIZE {SCRATCH_ROW_GROUP_SIZE:d})",
                    {"path": str(folder / "scratch.duckdb")})
        con.execute("SET search_path = $path", {"path": f"{search_path},scratch.main"})
        yield folder
    except BaseException:
        _finish_scratch(con, folder, steps, quiet=True)
        raise
    _finish_scratch(con, folder, steps, quiet=False)


def _finish_scratch(con: duckdb.DuckDBPyConnection, folder: Path, steps, quiet: bool) -> None:
    try:
        for statement, params in steps:
            try:
                con.execute(statement, params)
            except duckdb.Error:
                if not quiet:
                    raise
    finally:
        shutil.rmtree(folder, ignore_errors=True)


WAIT_POLL_S = 0.1


def open_waiting(opener: Callable[[], duckdb.DuckDBPyConnection], path: Path,
                 wait: float | None = None) -> duckdb.DuckDBPyConnection:
    """``opener()``, tried again every :data:`WAIT_POLL_S` while another process has the warehouse open
    (an ingest writing, or a build reading: DuckDB lets one writer or several readers in), for up to
    ``wait`` seconds (default :func:`lock_timeout_s`); then, or for any other failure, the :func:`open_error` sentence."""
    wait = lock_timeout_s() if wait is None else wait
    deadline = time.monotonic() + wait
    while True:
        try:
            return opener()
        except (duckdb.Error, ValueError) as err:
            if not _busy(err) or time.monotonic() >= deadline:
                raise open_error(path, err, waited=wait if _busy(err) else None) from None
        time.sleep(min(WAIT_POLL_S, max(deadline - time.monotonic(), 0.0)))


def _busy(err: Exception) -> bool:
    first = (str(err).splitlines() or [""])[0].lower()
    return "could not set lock" in first or "conflicting lock" in first


def open_error(path: Path, err: Exception, waited: float | None = None) -> UserError:
    """The one sentence for a warehouse file that cannot be opened: busy, or damaged and how to recover."""
    first = str(err).splitlines()[0] if str(err) else type(err).__name__
    if _busy(err):
        waiting = (f"; gave up after waiting {waited:g} s (--wait SECONDS or HOMERISK_LOCK_TIMEOUT to wait longer)"
                   if waited else "; try again when it has finished")
        return UserError(f"The warehouse {path} is in use by another process{waiting}.")
    if any(word in first.lower() for word in ("corrupt", "not a valid duckdb", "checksum", "invalid", "serializ")):
        return UserError(f"The warehouse {path} is damaged ({first}); it cannot be repaired in place: move it aside "
                         f"(mv {path} {path}.broken) and load the exports again with 'homerisk ingest' "
                         "(published priors are separate files and stay as they are).")
    return UserError(f"The warehouse {path} cannot be opened ({first}).")


def lock_path(db_path: str | os.PathLike) -> Path:
    """The writers' lock file, beside the database."""
    db_path = Path(db_path)
    return db_path.with_name(db_path.name + ".lock")


@contextmanager
def write_lock(db_path: str | os.PathLike, timeout: float | None = None) -> Iterator[None]:
    """Hold the warehouse's writer lock; a second writer waits up to ``timeout`` seconds, then refuses."""
    timeout = lock_timeout_s() if timeout is None else timeout
    path = lock_path(db_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = FileLock(str(path))
    try:
        lock.acquire(timeout=timeout)
    except Timeout:
        raise UserError(f"Another ingest is writing to {db_path}; gave up after waiting {timeout:g} s "
                        "(set HOMERISK_LOCK_TIMEOUT to wait longer).") from None
    try:
        yield
    finally:
        lock.release()


@contextmanager
def transaction(con: duckdb.DuckDBPyConnection) -> Iterator[duckdb.DuckDBPyConnection]:
    """One transaction: committed when the block ends, rolled back on any exception."""
    con.execute("BEGIN TRANSACTION")
    try:
        yield con
    except BaseException:
        con.execute("ROLLBACK")
        raise
    con.execute("COMMIT")


def upgrade(path: str | os.PathLike, lock_timeout: float | None = None) -> None:
    """Bring a warehouse of an older schema up to date in place (new columns and tables; nothing is
    dropped), under the writers' lock."""
    with write_lock(path, lock_timeout):
        connect(path).close()
