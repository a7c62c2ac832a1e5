"""Reading the national figures of a prior table (DESIGN §1b): 95 % confidence intervals."""
from __future__ import annotations

import numpy as np
import pandas as pd

Z95 = 1.959963984540054   # the normal quantile, as R survey's confint() with df = Inf


def with_intervals(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` plus ``national_estimate_low`` / ``_high``: estimate ± 1.96 · cv · estimate (normal
    approximation, the lower bound clipped at 0); null where the source has no design or the
    estimate is 0 (its CV is undefined)."""
    est = frame["national_estimate"].astype(float)
    se = est * frame["national_estimate_cv"].astype(float)
    out = frame.copy()
    out["national_estimate_low"] = np.maximum(est - Z95 * se, 0.0)
    out["national_estimate_high"] = est + Z95 * se
    return out
