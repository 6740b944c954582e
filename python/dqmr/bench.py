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

    env = Environment(
        vehicle=Multirotor(quad_params), controller=SE3Control(quad_params), trajectory=ThreeDCircularTraj(), sim_rate=rate_hz
    )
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


def _per_step(fly, flights: int) -> float:
    """µs per control step of whole flights, median of ``flights``."""
    times, steps = [], 1
    for _ in range(flights):
        start = time.perf_counter()
        steps = len(fly()["t"])
        times.append(time.perf_counter() - start)
    return 1e6 * sorted(times)[len(times) // 2] / steps


def python_controller_cost(scenario: Scenario, controller: str = "tracking", flights: int = 3) -> dict:
    """µs per closed-loop control step of whole flights: ``controller`` in Rust; the same Rust
    controller called from a Python controller of one's own (the difference is what the call
    into Python costs); and a Python controller that returns fixed rotor speeds."""
    hover = scenario.vehicle.hover_speeds()

    class Replay:
        def __init__(self):
            self.inner = scenario.controller(controller)

        def command(self, t, x):
            return self.inner.command(t, x)["speeds"]

    class Fixed:
        def command(self, t, x):
            return hover

    out = {
        "controller": controller,
        "rust_us": _per_step(lambda: scenario.fly(controller), flights),
        "python_replay_us": _per_step(lambda: scenario.fly(Replay()), flights),
        "python_fixed_us": _per_step(lambda: scenario.fly(Fixed()), flights),
    }
    out["python_call_us"] = out["python_replay_us"] - out["rust_us"]
    return out


def mujoco_steps(scenario: Scenario, controller: str, flights: int = 3) -> dict | None:
    """µs per closed-loop control step of whole flights of ``controller``, native and in MuJoCo
    with each integrator, timed in turn in this process (medians of ``flights``), and µs per bare
    ``mj_step`` of the model (MuJoCo's own loop); None when MuJoCo is not installed."""
    if importlib.util.find_spec("mujoco") is None:
        return None
    import mujoco

    from . import mujoco_backend

    def per_step(fly) -> float:
        times = []
        for _ in range(flights):
            start = time.perf_counter()
            log = fly()
            times.append(time.perf_counter() - start)
        return 1e6 * sorted(times)[len(times) // 2] / len(log["t"])

    out = {
        "controller": controller,
        "physics_per_control": round(scenario.control_dt / scenario.physics_dt),
        "native_us": per_step(lambda: scenario.fly(controller)),
    }
    for integrator in ("RK4", "Euler"):
        out[f"mujoco_{integrator}_us"] = per_step(lambda integrator=integrator: scenario.fly(controller, "mujoco", integrator))
        plant = mujoco_backend.Plant.of(scenario, integrator)
        thrusts = scenario.vehicle.rotor_constants[0] * scenario.vehicle.hover_speeds(scenario.gravity) ** 2
        plant.data.ctrl[:] = plant.data.act[:] = thrusts  # hovering, as in flight
        mujoco.mj_step(plant.model, plant.data, nstep=100)
        n = 20000
        start = time.perf_counter()
        mujoco.mj_step(plant.model, plant.data, nstep=n)
        out[f"mj_step_{integrator}_us"] = 1e6 * (time.perf_counter() - start) / n
    return out


def table(
    rows: list[dict],
    control_hz: float | None = None,
    mujoco: dict | str | None = None,
    own: dict | None = None,
    rotorpy: float | None = None,
) -> str:
    """The figures as text; ``mujoco``: :func:`mujoco_steps`' figures, or why there are none;
    ``own``: :func:`python_controller_cost`'s; ``rotorpy``: :func:`rotorpy_real_time_factor` at
    ``control_hz``, None where RotorPy is not installed."""
    lines = [
        f"{'controller':16} {'step median':>12} {'× RK4 step':>11} {'flight':>9} {'× real time':>12}",
        "-" * 64,
    ]
    for r in rows:
        lines.append(
            f"{r['controller']:16} {r['controller_step_ns'] / 1000:>9.3f} µs {r['step_ratio']:>11.2f} "
            f"{r['flight_s']:>7.3f} s {r['real_time_factor']:>11.0f}×"
        )
    base = sorted(r["baseline_rk4_ns"] for r in rows)[len(rows) // 2]
    lines.append(f"baseline: bare RK4 step of the rigid body, median {base / 1000:.3f} µs")
    lines.append("flights: the whole scenario at its own rates, λ and Δ included")
    if own is not None:
        lines.append(
            f"a controller of one's own in Python, per closed-loop control step: {own['controller']} in Rust "
            f"{own['rust_us']:.2f} µs, the same called from Python {own['python_replay_us']:.2f} µs (the call: "
            f"{own['python_call_us']:.2f} µs), fixed speeds from Python {own['python_fixed_us']:.2f} µs"
        )
    if mujoco is None:
        lines.append("MuJoCo: not installed, no backend comparison (the mujoco extra: pip install mujoco)")
    elif isinstance(mujoco, str):
        lines.append(f"MuJoCo: no backend comparison: {mujoco}")
    else:
        m, k = mujoco, mujoco["physics_per_control"]
        lines.append(f"closed-loop control step of {m['controller']} ({k:.0f} physics steps each), λ and Δ included:")
        lines.append(f"  native             {m['native_us']:>7.2f} µs   1.00×")
        for integrator in ("RK4", "Euler"):
            us = m[f"mujoco_{integrator}_us"]
            lines.append(
                f"  MuJoCo {integrator:<11} {us:>7.2f} µs {us / m['native_us']:>6.2f}×   "
                f"(bare mj_step {m[f'mj_step_{integrator}_us']:.2f} µs, ×{k:.0f} = {k * m[f'mj_step_{integrator}_us']:.2f} µs)"
            )
    if rotorpy is None:
        lines.append("RotorPy: not installed, no side-by-side run (pip install rotorpy to add it)")
    else:
        lines.append(f"RotorPy standard example at the same {control_hz:.0f} Hz control rate: {rotorpy:.2f}× real time")
    return "\n".join(lines)
