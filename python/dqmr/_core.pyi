"""The compiled core of dqmr (crates/dqmr-py): type stubs.

Every binding of the extension is here, with the argument names PyO3 gives it
(tests/test_typing.py checks both against the built module). Array arguments take any
array-like of numbers; arrays come back as float64. The TypedDicts are the dicts the core
returns, key for key; they exist only for type checkers (import them under TYPE_CHECKING).
"""

import os
from typing import Any, TypeAlias, TypedDict, final

import numpy as np
from numpy.typing import ArrayLike, NDArray

_Floats: TypeAlias = NDArray[np.float64]
_Margin: TypeAlias = tuple[float, float] | None

GRAVITY: float
"""Standard gravity, m/s², the scenarios' default."""
PRESETS: list[str]
"""The names of the bundled vehicle presets (``Vehicle.preset(name)``)."""
OBSERVED: int
STALL_S: float
"""Seconds a vehicle behind its schedule may stand still before its flight is ``stalled``."""
ON_SCHEDULE: float
PARTING_FIELDS: list[str]
MAX_COORDINATE: float
CONTROLLERS: list[str]
#: The built-in controllers with linearized outputs the disturbance observer can watch.
OBSERVING: list[str]

# The exceptions (crates/dqmr-py/src/errors.rs); every one is a ValueError.
class DqmrError(ValueError):
    """Base class of dqmr's errors (a ValueError): the message names what was wrong and what was expected."""

class ScenarioError(DqmrError):
    """A bad scenario, vehicle, path or argument value: the message names the field, the value and what was expected."""

class InfeasibleError(DqmrError):
    """A valid request the vehicle cannot serve: not fully actuated, cannot hover or produce the wrench, no TOPP profile, or the attitude at the linearization's singularity."""

class DivergedError(DqmrError):
    """A computation that left the finite numbers: a controller's step that diverged (a flight that diverges raises nothing: its `error` says why it stopped)."""

class Allocation(TypedDict):
    speeds: _Floats
    delivered: _Floats
    saturated: bool
    iterations: int

@final
class Vehicle:
    """A multirotor: mass, inertia and rotors, with its allocation analysis."""

    @staticmethod
    def preset(name: str, **overrides: Any) -> Vehicle: ...
    @staticmethod
    def from_toml(path: str | os.PathLike[str]) -> Vehicle: ...
    @staticmethod
    def from_toml_str(text: str) -> Vehicle: ...
    @staticmethod
    def from_dict(spec: dict[str, Any]) -> Vehicle: ...
    @property
    def name(self) -> str: ...
    @property
    def mass(self) -> float: ...
    @property
    def inertia(self) -> _Floats: ...
    @property
    def n_rotors(self) -> int: ...
    @property
    def rank(self) -> int: ...
    @property
    def is_fully_actuated(self) -> bool: ...
    @property
    def singular_values(self) -> _Floats: ...
    @property
    def rotor_positions(self) -> _Floats: ...
    @property
    def rotor_axes(self) -> _Floats: ...
    @property
    def spins(self) -> _Floats: ...
    @property
    def speed_limits(self) -> tuple[_Floats, _Floats]: ...
    @property
    def rotor_constants(self) -> tuple[_Floats, _Floats, _Floats]: ...
    @property
    def motor_time_constants(self) -> tuple[_Floats, _Floats]: ...
    @property
    def rotor_drag(self) -> _Floats: ...
    def allocation_matrix(self) -> _Floats: ...
    def hover_speeds(self, g: float = 9.81) -> _Floats: ...
    def max_lateral_force(self, directions: int = 72) -> float: ...
    def lateral_force(self, heading: float, g: float = 9.81) -> float: ...
    def max_hover_tilt(self, directions: int = 72) -> float: ...
    def wrench(self, speeds: ArrayLike) -> _Floats: ...
    def allocate(
        self, wrench: ArrayLike, force_weight: float | None = None, torque_weight: float | None = None
    ) -> Allocation: ...
    def is_attainable(self, wrench: ArrayLike) -> bool: ...
    def __repr__(self) -> str: ...

@final
class Path:
    """A path: geometry α(s) and attitude profile over s ∈ [0, duration]. Vectorized in s."""

    @staticmethod
    def from_dict(spec: dict[str, Any]) -> Path: ...
    @staticmethod
    def from_toml_str(text: str) -> Path: ...
    @property
    def duration(self) -> float: ...
    @property
    def length(self) -> float: ...
    def position(self, s: ArrayLike) -> _Floats: ...
    def position_derivatives(self, s: ArrayLike) -> _Floats: ...
    def attitude(self, s: ArrayLike) -> _Floats: ...
    def attitude_error_deg(self, s: ArrayLike, attitudes: ArrayLike) -> _Floats: ...
    def output_derivatives(self, s: ArrayLike) -> _Floats: ...
    def arc_length(self, s: ArrayLike) -> _Floats: ...
    def parameter_at_length(self, l: ArrayLike) -> _Floats: ...
    def closest(self, points: ArrayLike, window: float = 1.0) -> tuple[_Floats, _Floats]: ...
    def closest_global(self, points: ArrayLike) -> tuple[_Floats, _Floats]: ...

@final
class TimeLaw:
    """The schedule s = σ(t): hover until t0, ramp, cruise at `speed`, ramp down, hold."""

    def __new__(cls, t0: float, ramp: float, speed: float, s_end: float) -> TimeLaw: ...
    @property
    def end_time(self) -> float: ...
    def at(self, t: ArrayLike) -> _Floats: ...

@final
class Episodes:
    """Episodes of a scenario stepped in batches (dqmr.gym)."""

    def __new__(cls, scenario: Scenario, seeds: list[int], action: str = "wrench", threads: int = 1) -> Episodes: ...
    def reset(self, index: int, seed: int, scenario: Scenario | None = None) -> None: ...
    def observe(self) -> _Floats: ...
    def step(self, actions: NDArray[np.float64]) -> tuple[_Floats, NDArray[np.bool_], NDArray[np.bool_], list[str | None]]: ...
    def __len__(self) -> int: ...
    @property
    def action_size(self) -> int: ...
    @property
    def lengths(self) -> _Floats: ...
    @property
    def steps(self) -> _Floats: ...
    @property
    def time(self) -> _Floats: ...
    def states(self) -> _Floats: ...

class ReferenceSamples(TypedDict):
    s: _Floats
    z: _Floats
    mu: _Floats
    jerk: _Floats

@final
class Reference:
    """A path flown on a time law: z_d(τ), μ_d(τ) and the jerk."""

    def __new__(cls, path: Path, time_law: TimeLaw) -> Reference: ...
    def at(self, tau: ArrayLike) -> ReferenceSamples: ...

class FlightMetrics(TypedDict):
    lambda_max_after_release_m: float
    lambda_rms_m: float
    lambda_max_m: float
    delta_final_m: float
    delta_max_m: float
    ahead_max_after_release_m: float
    release_time_s: float | None
    delta_recovery_time_s: float | None
    delta_first_on_schedule_s: float | None
    catch_up_bound_s: float | None
    catch_up_bound_lo: float | None
    catch_up_bound_hi: float | None
    completion_time_s: float | None
    stalled_s: float
    beyond_margin_s: float
    below_pace_s: float
    path_skipped_m: float
    attitude_error_max_deg: float
    attitude_error_rms_deg: float
    saturated_fraction: float
    mean_total_thrust_n: float
    rotor_speed_min_rad_s: float
    rotor_speed_max_rad_s: float
    error: str | None

# Functional form: "lambda" is a keyword.
Flight = TypedDict(
    "Flight",
    {
        "controller": str,
        "error": str | None,
        "status": str,
        "t": _Floats,
        "position": _Floats,
        "attitude": _Floats,
        "velocity": _Floats,
        "omega": _Floats,
        "x": _Floats,
        "tau": _Floats,
        "tau_star": _Floats,
        "rho": _Floats,
        "s_ref": _Floats,
        "s_ref_dot": _Floats,
        "s_ref_ddot": _Floats,
        "mu": _Floats,
        "chart_origin": _Floats,
        "chart_attitude": _Floats,
        "wrench_requested": _Floats,
        "wrench_delivered": _Floats,
        "rotor_speeds": _Floats,
        "rotor_commands": _Floats,
        "saturated": NDArray[np.bool_],
        "plan": NDArray[np.uint8],
        "held": NDArray[np.bool_],
        "s_desired": _Floats,
        "s_closest": _Floats,
        "lambda": _Floats,
        "delta": _Floats,
        "metrics": FlightMetrics,
        "seconds": float,
    },
)

@final
class Scenario:
    """A validated experiment: vehicle, path, schedule, controllers, disturbances."""

    @staticmethod
    def from_toml_str(text: str) -> Scenario: ...
    @staticmethod
    def from_dict(spec: dict[str, Any]) -> Scenario: ...
    def resolved_toml(self) -> str: ...
    @property
    def controllers(self) -> list[str]: ...
    @property
    def topp_margin(self) -> tuple[float, float]: ...
    @property
    def mu_max(self) -> float | None: ...
    @property
    def duration(self) -> float: ...
    @property
    def gravity(self) -> float: ...
    @property
    def physics_dt(self) -> float: ...
    @property
    def control_dt(self) -> float: ...
    @property
    def time_law(self) -> TimeLaw: ...
    @property
    def nominal_end_time(self) -> float: ...
    @property
    def t0(self) -> float: ...
    def s_desired(self, t: ArrayLike) -> _Floats: ...
    @property
    def hold_windows(self) -> list[tuple[float, float]]: ...
    @property
    def last_hold(self) -> tuple[float, float] | None: ...
    @property
    def after_release(self) -> float: ...
    def initial_pose(self) -> _Floats: ...
    @property
    def path(self) -> Path: ...
    @property
    def vehicle(self) -> Vehicle: ...
    def fly(self, controller: str | Any, plant: MujocoPlant | None = None) -> Flight: ...

class Command(TypedDict):
    speeds: _Floats
    mu: _Floats
    chart_origin: _Floats
    chart_attitude: _Floats
    tau: float
    tau_star: float
    rho: float
    s_ref: float
    s_ref_dot: float
    saturated: bool
    requested: _Floats
    delivered: _Floats

@final
class FlightController:
    """One of a scenario's controllers, stepped by an outside plant."""

    def __new__(cls, scenario: Scenario, controller: str) -> FlightController: ...
    def command(self, t: float, x: ArrayLike) -> Command: ...

@final
class MujocoPlant:
    """A vehicle in MuJoCo (build it through `mujoco_backend.Plant`)."""

    def __new__(cls, vehicle: Vehicle, gravity: float, model: Any, data: Any, mj_step: int) -> MujocoPlant: ...

class Bench(TypedDict):
    baseline_rk4_ns: float
    controller_step_ns: float
    flight_s: float
    flown_s: float

def bench_controller(scenario: Scenario, controller: str, samples: int = 15, batch: int = 2000, flights: int = 3) -> Bench: ...

LogMetrics = TypedDict(
    "LogMetrics",
    {"metrics": FlightMetrics, "lambda": _Floats, "delta": _Floats, "s_closest": _Floats, "s_desired": _Floats},
)
PathErrors = TypedDict(
    "PathErrors",
    {"lambda": _Floats, "delta": _Floats, "s_closest": _Floats, "jumps": NDArray[np.int64]},
)

def flight_metrics(
    scenario: Scenario,
    t: ArrayLike,
    positions: ArrayLike,
    velocities: ArrayLike | None = None,
    rotor_speeds: ArrayLike | None = None,
    saturated: list[bool] | None = None,
    plan: list[int] | None = None,
    attitudes: ArrayLike | None = None,
) -> LogMetrics: ...

class Px4Frames(TypedDict):
    positions: _Floats
    attitudes: _Floats
    velocities: _Floats | None

def from_px4(positions_ned: ArrayLike, attitudes_ned_frd: ArrayLike, velocities_ned: ArrayLike | None = None) -> Px4Frames: ...

class FlightSummary(TypedDict):
    controller: str
    error: str | None
    status: str
    metrics: FlightMetrics | None
    seconds: float

def fly_many(
    scenarios: list[Scenario], controllers: list[str], keep: str | int, threads: int = 0
) -> list[Flight | FlightSummary]: ...
def path_errors(path: Path, t: ArrayLike, positions: ArrayLike, s_desired: ArrayLike, window: float = 1.0) -> PathErrors: ...
def toml_key_positions(text: str) -> list[tuple[str, int, int]]: ...
def scenario_schema() -> str: ...

class Profile(TypedDict):
    s: _Floats
    s_dot: _Floats
    s_ddot: _Floats
    t: _Floats
    duration: float

class CatchUpBound(TypedDict):
    time: float
    after: float
    grid_after: float
    s: float
    s_dot: float
    schedule_feasible: bool
    profile: Profile

class MaxVelocityCurve(TypedDict):
    s: _Floats
    s_dot_max: _Floats

class ToppSets(TypedDict):
    s: _Floats
    controllable: _Floats
    reachable: _Floats

def catch_up_bound(scenario: Scenario, t: float, s: float, s_dot: float, margin: _Margin = None) -> CatchUpBound: ...
def max_velocity_curve(scenario: Scenario, s0: float, s1: float, margin: _Margin = None) -> MaxVelocityCurve: ...
def time_optimal_profile(
    scenario: Scenario, s0: float, s_dot0: float, s1: float, s_dot1: float, margin: _Margin = None
) -> Profile: ...
def topp_sets(scenario: Scenario, s0: float, s_dot0: float, s1: float, s_dot1: float, margin: _Margin = None) -> ToppSets: ...
def settling_time(t: ArrayLike, x: ArrayLike, threshold: float, after: float = 0.0) -> float | None: ...

class WindowStats(TypedDict):
    rms: float
    max_abs: float
    mean: float
    samples: int

# The binding's third argument is named `from`, a keyword: it can only be passed by position.
def window_stats(t: ArrayLike, x: ArrayLike, from_: float, /, to: float) -> WindowStats | None: ...
def linearize(vehicle: Vehicle, x: ArrayLike, g: float = 9.81) -> tuple[_Floats, _Floats]: ...
def linearizing_input(vehicle: Vehicle, x: ArrayLike, mu: ArrayLike, g: float = 9.81) -> _Floats: ...
def state_derivative(vehicle: Vehicle, x: ArrayLike, u: ArrayLike, g: float = 9.81) -> _Floats: ...
def z_coordinates(x: ArrayLike) -> _Floats: ...
def state_from_pose(
    position: ArrayLike, attitude_wxyz: ArrayLike, omega: ArrayLike | None = None, v: ArrayLike | None = None
) -> _Floats: ...
