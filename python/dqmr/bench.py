"""``dqmr bench``: what this machine does, measured now, with ratios against a baseline timed
in the same process (one bare RK4 step of the dual-quaternion rigid body)."""

from __future__ import annotations

import importlib.util
import time

from . import _core
from .scenario import Scenario


def rotorpy_real_time_factor(rate_hz: float, seconds: float = 5.0) -> float | None:
    """RotorPy's standard example (a Crazyflie on its 3-D circle under SE(3) control, no mocap)
    at ``rate_hz``, in times real time; None when RotorPy is not installed."""
    if importlib.util.find_spec("rotorpy") is None:
        return None
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.environments import Environment
    from rotorpy.trajectories.circular_traj import ThreeDCircularTraj
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    env = Environment(vehicle=Multirotor(quad_params), controller=SE3Control(quad_params),
                      trajectory=ThreeDCircularTraj(), sim_rate=rate_hz)
    start = time.perf_counter()
    env.run(t_final=seconds, use_mocap=False, terminate=False, plot=False, animate_bool=False, verbose=False)
    return seconds / (time.perf_counter() - start)


def run(scenario: Scenario, controllers: list[str] | None = None, samples: int = 15) -> list[dict]:
    """One row per controller: its control step, and whole flights of ``scenario``."""
    rows = []
    for name in controllers or scenario.controllers:
        r = _core.bench_controller(scenario._core, name, samples=samples)
        r["controller"] = name
        r["step_ratio"] = r["controller_step_ns"] / r["baseline_rk4_ns"]
        r["real_time_factor"] = r["flown_s"] / r["flight_s"]
        rows.append(r)
    return rows


def table(rows: list[dict], control_hz: float | None = None) -> str:
    lines = [
        f"{'controller':16} {'step median':>12} {'× RK4 step':>11} {'flight':>9} {'× real time':>12}",
        "-" * 64,
    ]
    for r in rows:
        lines.append(f"{r['controller']:16} {r['controller_step_ns'] / 1000:>9.3f} µs {r['step_ratio']:>11.2f} "
                     f"{r['flight_s']:>7.3f} s {r['real_time_factor']:>11.0f}×")
    base = sorted(r["baseline_rk4_ns"] for r in rows)[len(rows) // 2]
    lines.append(f"baseline: bare RK4 step of the rigid body, median {base / 1000:.3f} µs")
    lines.append("flights: the whole scenario at its own rates, λ and Δ included")
    lines.append("MuJoCo backend: not available yet")
    rotorpy = rotorpy_real_time_factor(control_hz) if control_hz else None
    if rotorpy is None:
        lines.append("RotorPy: not installed, no side-by-side run (pip install rotorpy to add it)")
    else:
        lines.append(f"RotorPy standard example at the same {control_hz:.0f} Hz control rate: {rotorpy:.2f}× real time")
    return "\n".join(lines)
