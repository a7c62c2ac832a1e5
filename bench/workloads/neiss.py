"""Accident reports for the priors workload: the real NEISS samples resampled with new ids,
or, when ``../shared/data`` is absent, the demo generator's export resampled the same way."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[2]
SHARED_NEISS = ROOT.parent / "shared" / "data" / "neiss"
REAL_SAMPLE = "neiss_2017_2021_sample_10000.csv"
CODES = "neiss_fmt_codes.csv"
ID_COLUMN = "CPSC_Case_Number"


@dataclass(frozen=True)
class Seed:
    """Where the reports to resample come from, and how the project ingests them."""

    path: Path
    profile: str
    codes: Path | None
    origin: str          # "real NEISS sample" or "synthetic (demo generator)"


def seed(scratch: Path) -> Seed:
    """The real 10,000-report NEISS sample if present (profile ``neiss-decoded`` with the
    official code table), else a generated export in the yearly layout (profile ``neiss``)."""
    real = SHARED_NEISS / REAL_SAMPLE
    if real.exists():
        codes = SHARED_NEISS / CODES
        return Seed(real, "neiss-decoded", codes if codes.exists() else None,
                    f"real NEISS sample ({REAL_SAMPLE}, 10,000 reports)")
    from demo_data.neiss import write_neiss_export

    path = scratch / "seed_synthetic_neiss.csv"
    write_neiss_export(path, n_reports=10_000, seed=20250101, style="yearly", malformed=False)
    return Seed(path, "neiss", None, "synthetic (the demo generator's NEISS yearly-style export, "
                "10,000 reports): ../shared/data is absent")


def resample(source: Seed, n_reports: int, out: Path, random_seed: int = 1) -> Path:
    """Write ``n_reports`` rows drawn with replacement from the seed, each with a new unique id.

    Only seed rows with a numeric id are drawn (a generated seed carries malformed rows on
    purpose; those belong to the ingest tests, not to a speed measurement).
    """
    rows = pd.read_csv(source.path, dtype=str, keep_default_na=False, on_bad_lines="skip")
    rows = rows[rows[ID_COLUMN].str.fullmatch(r"\d+")]
    picks = np.random.default_rng(random_seed).integers(0, len(rows), n_reports)
    sample = rows.iloc[picks].reset_index(drop=True)
    sample[ID_COLUMN] = [str(900_000_000 + i) for i in range(n_reports)]
    sample.to_csv(out, index=False)
    return out
