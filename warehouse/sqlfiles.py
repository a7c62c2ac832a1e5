"""SQL lives in ``warehouse/sql/*.sql``; values are always bound parameters.

A few statements take the profile's *column names* (identifiers, never values): those files
hold ``{name}`` placeholders that :func:`render` fills with identifiers quoted by :func:`ident`.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

SQL_DIR = Path(__file__).resolve().parent / "sql"


@lru_cache(maxsize=None)
def read_sql(name: str) -> str:
    """The text of ``warehouse/sql/<name>``."""
    return (SQL_DIR / name).read_text(encoding="utf-8")


def ident(name: str) -> str:
    """A DuckDB identifier, double-quoted with embedded quotes doubled."""
    return '"' + name.replace('"', '""') + '"'


def render(name: str, **fragments: str) -> str:
    """A templated SQL file with identifier fragments (already quoted) filled in."""
    return read_sql(name).format(**fragments)
