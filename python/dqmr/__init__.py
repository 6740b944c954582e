"""dqmr: dual-quaternion maneuver regulation for fully actuated multirotors.

The physics and the control laws live in the Rust core (``dqmr._core``); this package gives them
numpy in and out, a command line (``dqmr``), and plots.

States are ``x = [q_r(4), q_d(4), omega(3), v(3)]``: the pose as a unit dual quaternion
(scalar first, body to world, ``q_d = 1/2 p ⊗ q_r``), the body rate and the body-frame velocity.
Wrenches are ``[f; tau]`` for the allocation matrix and ``u = [tau; f]`` for the paper's input (17).

Errors are ``ValueError``: ``DqmrError`` and its ``ScenarioError``, ``InfeasibleError`` and
``DivergedError`` (:mod:`dqmr.errors`); a missing file is ``FileNotFoundError``.
"""

from . import logs, provenance, schema
from ._core import (
    GRAVITY,
    STALL_S,
    Vehicle,
    linearize,
    linearizing_input,
    state_derivative,
    state_from_pose,
    z_coordinates,
)
from .errors import DivergedError, DqmrError, InfeasibleError, ScenarioError
from .metrics import flight_metrics, path_errors, settling_time, window_stats
from .scenario import Scenario, fly_many
from .trajectories import Circle, Helix, Lemniscate, Path, Reference, Segment, Spiral, Spline, TimeLaw
from .vehicles import PRESETS, summary

__all__ = [
    "logs",
    "provenance",
    "schema",
    "GRAVITY",
    "PRESETS",
    "STALL_S",
    "DivergedError",
    "DqmrError",
    "InfeasibleError",
    "ScenarioError",
    "Circle",
    "Helix",
    "Lemniscate",
    "Path",
    "Reference",
    "Scenario",
    "Segment",
    "Spiral",
    "Spline",
    "TimeLaw",
    "Vehicle",
    "flight_metrics",
    "fly_many",
    "path_errors",
    "settling_time",
    "window_stats",
    "linearize",
    "linearizing_input",
    "state_derivative",
    "state_from_pose",
    "summary",
    "z_coordinates",
]
