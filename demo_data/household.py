"""The demo's household (generated, like all demo data): a toddler and an older adult."""
from __future__ import annotations

from pathlib import Path

DEMO_HOUSEHOLD = """\
# The demo's household: who lives in the scored home (homerisk score --household FILE).
[[resident]]
name = "Mia"
age = 2

[[resident]]
name = "Grandpa"
age = 81
"""


def write_demo_household(path: str | Path) -> Path:
    """Write the demo household's TOML file; returns its path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(DEMO_HOUSEHOLD, encoding="utf-8")
    return path
