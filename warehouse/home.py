"""The data home: one folder holding all state (DESIGN §3)."""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

SCRATCH_SUFFIX = ".scratch-"    # an ingest's scratch folder: .<warehouse file name>.scratch-<random> (warehouse.db)


@dataclass(frozen=True)
class Home:
    """Paths inside a data home; nothing is created until a writer asks for it."""

    root: Path

    @classmethod
    def resolve(cls, home: str | os.PathLike | None = None) -> "Home":
        """``--home DIR``, else ``$HOMERISK_HOME``, else ``./var``."""
        chosen = home or os.environ.get("HOMERISK_HOME") or "var"
        return cls(Path(chosen).expanduser().resolve())

    @property
    def warehouse(self) -> Path:
        return self.root / "warehouse.duckdb"

    @property
    def priors(self) -> Path:
        return self.root / "priors"

    @property
    def scores(self) -> Path:
        return self.root / "scores"

    @property
    def reports(self) -> Path:
        return self.root / "reports"

    @property
    def inbox(self) -> Path:
        return self.root / "inbox"

    @property
    def annotations(self) -> Path:
        return self.root / "annotations"

    @property
    def models(self) -> Path:
        """Detector models converted here from installed packages (perception.models)."""
        return self.root / "models"

    @property
    def detections(self) -> Path:
        """Scene JSON written by ``score --detector`` (perception), one folder per detection run."""
        return self.root / "detections"

    @property
    def prefect(self) -> Path:
        return self.root / "prefect"
