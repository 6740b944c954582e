"""The paper's metrics λ (34) and Δ (35), and report statistics, computed by the core."""

from __future__ import annotations

import numpy as np

from . import _core
from ._arrays import floats
from .trajectories import Path


def path_errors(path: Path, t, positions, s_desired, window: float = 1.0) -> dict:
    """λ, Δ (positive when behind) and foot points of positions (N, 3) at times t (N) against
    the scheduled path parameters s_desired (N). The foot points follow the path's progress
    over the whole log (docs/paths.md, "Foot points")."""
    pts = np.atleast_2d(floats("positions", positions))
    s = np.atleast_1d(floats("s_desired", s_desired))
    times = np.atleast_1d(floats("t", t))
    return _core.path_errors(path._core, times, pts, s, window)


def settling_time(t, x, threshold: float, after: float = 0.0):
    """First time at or after ``after`` from which |x| stays below ``threshold``; None if never."""
    return _core.settling_time(floats("t", t), floats("x", x), threshold, after)


def window_stats(t, x, start: float, end: float):
    """rms, max_abs, mean and samples of x over start <= t <= end; None if no sample is in it."""
    return _core.window_stats(floats("t", t), floats("x", x), start, end)
