"""Fault injection for the reliability tests: with ``HOMERISK_FAULT=<point>`` in the environment the
process kills itself (SIGKILL, as ``kill -9`` would) when it reaches that point. Unset, a point
costs one dictionary lookup. The points (tests/test_reliability_faults.py kills at each):

``ingest:commit`` (the batch's rows inserted, not committed), ``ingest:committed``,
``drop:commit``, ``publish:staged`` (tables and manifest staged), ``publish:generation``
(the new generation complete, ``.live`` not yet renamed), ``publish:swapped`` (published, ``latest``
not yet recorded), ``run:maps`` (a run's first heatmaps written), ``run:staged`` (the run complete
in its staging folder), ``report:swap`` (the report staged), ``report:renamed`` (the old report
moved aside, the new one not yet in place: only without an atomic swap), ``evaluate:renamed``
(``evaluation_scenes.parquet`` replaced, ``evaluation.json`` not yet).
"""
from __future__ import annotations

import os
import signal


def reached(point: str) -> None:
    """Die here (SIGKILL) when ``HOMERISK_FAULT`` names this point."""
    if os.environ.get("HOMERISK_FAULT") == point:
        os.kill(os.getpid(), signal.SIGKILL)
