"""The paper's metrics λ (34) and Δ (35), and report statistics, computed by the core."""

from __future__ import annotations

import numpy as np

from . import _core
from ._arrays import floats, number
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
    return _core.settling_time(floats("t", t), floats("x", x), number("threshold", threshold, 0.0), number("after", after))


def window_stats(t, x, start: float, end: float):
    """rms, max_abs, mean and samples of x over start <= t <= end; None if no sample is in it."""
    return _core.window_stats(floats("t", t), floats("x", x), number("start", start), number("end", end))


def flight_metrics(scenario, t, positions, velocities=None, rotor_speeds=None, saturated=None, plan=None, attitudes=None) -> dict:
    """Every metric of :meth:`Scenario.fly` (and of ``metrics.json``) for a log that came from
    anywhere (a flight of your own simulator, a real vehicle): times ``t`` (N, s), world
    ``positions`` (N, 3, m) and, where you have them, world ``velocities`` (N, 3, m/s; the
    catch-up bound needs them), ``rotor_speeds`` (N, n, rad/s; thrust and speed extremes),
    ``saturated`` (N booleans), ``plan`` (N codes of recovery-optimal's plan, a dqmr log's
    ``plan`` column: 0 within the margin, 1 beyond it, 2 below the pace) and ``attitudes`` (N, 4
    unit quaternions w x y z, body to world; the attitude errors, which are None without them). Returns ``metrics``, ``lambda``, ``delta``, ``s_closest`` and
    ``s_desired`` (the schedule σ(t) the delay is measured against). ``scenario``: a
    :class:`~dqmr.Scenario`, a bundled scenario's name or a scenario file."""
    from .scenario import Scenario

    scenario = scenario if isinstance(scenario, Scenario) else Scenario.load(scenario)
    arrays = lambda name, a: None if a is None else np.atleast_2d(floats(name, a))  # noqa: E731
    out = _core.flight_metrics(
        scenario._core,
        np.atleast_1d(floats("t", t)),
        arrays("positions", positions),
        arrays("velocities", velocities),
        arrays("rotor_speeds", rotor_speeds),
        None if saturated is None else [bool(s) for s in np.asarray(saturated).ravel()],
        None if plan is None else [int(p) for p in np.asarray(plan).ravel()],
        arrays("attitudes", attitudes),
    )
    if attitudes is None:  # what the log cannot tell is None, not the core's identity attitude
        out["metrics"].update(attitude_error_max_deg=None, attitude_error_rms_deg=None)
    return out
