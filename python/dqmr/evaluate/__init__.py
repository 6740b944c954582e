"""Scores a flight log from anywhere (a PX4 ULog, a CSV or Parquet table, dqmr's own logs)
against a scenario with the paper's metrics λ (34) and Δ (35): read, put in dqmr's frames
(ENU world, FLU body), aligned with the scenario's clock, measured by the core
(:func:`dqmr.metrics.flight_metrics`), written out like a run (docs/flight-logs.md).

```pycon
>>> import numpy as np, dqmr
>>> from dqmr import evaluate
>>> r = evaluate.from_px4([[1.0, 2.0, -3.0]], [[1.0, 0.0, 0.0, 0.0]])
>>> r["positions"].tolist()   # north 1, east 2, 3 m up: x east, y north, z up
[[2.0, 1.0, 3.0]]

```
"""

from .align import (
    SCAN_SAMPLES,
    SCAN_STEP,
    SUSPECT_COVER,
    SUSPECT_FIT_M,
    admissible_starts,
    alignment_rms,
    alignment_window,
    detect_start,
)
from .readers import FRAMES, ULOG_TOPICS, from_px4, read, read_table, read_ulog, resample_attitude
from .score import evaluate, table, write

__all__ = [
    "FRAMES",
    "SCAN_SAMPLES",
    "SCAN_STEP",
    "SUSPECT_COVER",
    "SUSPECT_FIT_M",
    "ULOG_TOPICS",
    "admissible_starts",
    "alignment_rms",
    "alignment_window",
    "detect_start",
    "evaluate",
    "from_px4",
    "read",
    "read_table",
    "read_ulog",
    "resample_attitude",
    "table",
    "write",
]
