"""MuJoCo as an independent plant for the same Rust controllers.

The model is generated from a :class:`dqmr.Vehicle`: one free body with the vehicle's mass and
inertia, one site per rotor on its (tilted) axis, and one actuator per rotor acting on that
site with gear ``[0, 0, 1, 0, 0, −σ k_m]``: its force is the thrust along the rotor axis and
its torque the rotor's drag torque. **Control = thrust in N**: a rotor-speed command ``w`` becomes
``ctrl = k_f w²``, within ``ctrlrange = [k_f w_min², k_f w_max²]``. The actuator's first-order
``filter`` dynamics, with the motor time constant, lag the *thrust*, where the native plant
lags the rotor *speed* (the two agree to first order around a speed; docs/mujoco.md).

Not modelled in MuJoCo yet: rotor drag against the air, wind, gusts, turbulence and pulses.
Scenarios flown here must have ``drag = 0`` and only hold disturbances. The hold is a weld
equality, switched on with the pose it must keep.
"""

from __future__ import annotations

import numpy as np

from . import _core
from .metrics import path_errors


def mjcf(vehicle, gravity: float = 9.81, timestep: float = 1e-3) -> str:
    """The MJCF text of ``vehicle`` (open it in MuJoCo's viewer with ``python -m mujoco.viewer``)."""
    J = vehicle.inertia
    moments = np.linalg.eigvalsh(J)
    if moments[0] + moments[1] < moments[2] * (1 - 1e-9):
        raise ValueError(
            f"vehicle.inertia = {np.round(np.diag(J), 6).tolist()}: MuJoCo needs principal moments with A + B >= C, "
            f"which every rigid body satisfies; these have {moments[0] + moments[1]:.4g} < {moments[2]:.4g} "
            "(RotorS' Neo 11 values break it: give a physical inertia, e.g. inertia = [0.0609, 0.0688, 0.1297])")
    pos, axes, spins = vehicle.rotor_positions, vehicle.rotor_axes, vehicle.spins
    w_min, w_max = vehicle.speed_limits
    k_f, k_m, tau = vehicle.rotor_constants
    arms = _airframe(vehicle, ".3 .3 .3 1", sites=True)
    actuators = "\n".join(
        f'    <general name="thrust{i}" site="rotor{i}" gear="0 0 1 0 0 {-s * k_m[i]:.9g}" '
        + (f'dyntype="filter" dynprm="{tau[i]:.9g}" ' if tau[i] > 0 else "")
        + f'ctrlrange="{k_f[i] * w_min[i] ** 2:.9g} {k_f[i] * w_max[i] ** 2:.9g}" ctrllimited="true"/>'
        for i, s in enumerate(spins)
    )
    return f"""<mujoco model="{vehicle.name}">
  <option timestep="{timestep:.9g}" gravity="0 0 {-gravity:.9g}" integrator="RK4" density="0" viscosity="0">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <light pos="0 0 6" dir="0 0 -1"/>
    <geom type="plane" size="10 10 0.01" pos="0 0 -1.5" rgba=".9 .9 .9 1" contype="0" conaffinity="0"/>
    <body name="vehicle">
      <freejoint/>
      <inertial pos="0 0 0" mass="{vehicle.mass:.9g}" fullinertia="{J[0, 0]:.9g} {J[1, 1]:.9g} {J[2, 2]:.9g} {J[0, 1]:.9g} {J[0, 2]:.9g} {J[1, 2]:.9g}"/>
{arms}
    </body>
  </worldbody>
  <equality>
    <weld name="hold" body1="vehicle" active="false" solref="{max(2 * timestep, 0.002):.9g} 1"/>
  </equality>
  <actuator>
{actuators}
  </actuator>
</mujoco>
"""


def _airframe(vehicle, rgba: str, sites: bool) -> str:
    """Hub, arms and rotor discs (blue ccw, orange cw); with ``sites`` the discs are the
    actuators' sites, otherwise plain geoms (for replay)."""
    parts = [f'      <geom type="cylinder" size="0.08 0.03" rgba="{rgba}" mass="0" contype="0" conaffinity="0"/>']
    for i, (p, a, s) in enumerate(zip(vehicle.rotor_positions, vehicle.rotor_axes, vehicle.spins)):
        disc = ".2 .5 .9 .6" if s > 0 else ".9 .4 .2 .6"
        parts.append(f'      <geom type="capsule" fromto="0 0 0 {p[0]:.6g} {p[1]:.6g} {p[2]:.6g}" size="0.012" rgba="{rgba}" mass="0" contype="0" conaffinity="0"/>')
        where = f'pos="{p[0]:.6g} {p[1]:.6g} {p[2]:.6g}" zaxis="{a[0]:.9g} {a[1]:.9g} {a[2]:.9g}"'
        if sites:
            parts.append(f'      <site name="rotor{i}" {where} type="cylinder" size="0.1 0.005" rgba="{disc}"/>')
        else:
            parts.append(f'      <geom {where} type="cylinder" size="0.1 0.005" rgba="{disc}" mass="0" contype="0" conaffinity="0"/>')
    return "\n".join(parts)


class Plant:
    """A vehicle in MuJoCo, stepped with rotor-speed commands, read as dqmr states."""

    def __init__(self, vehicle, gravity: float, timestep: float):
        import mujoco

        self.mujoco = mujoco
        self.vehicle = vehicle
        self.model = mujoco.MjModel.from_xml_string(mjcf(vehicle, gravity, timestep))
        self.data = mujoco.MjData(self.model)
        self.k_f = vehicle.rotor_constants[0]
        self._hold = self.model.equality("hold").id

    def set_pose(self, position, attitude_wxyz, speeds: np.ndarray) -> None:
        """At rest at a pose, actuator states at the thrusts of ``speeds``."""
        self.data.qpos[:3], self.data.qpos[3:7] = position, attitude_wxyz
        self.data.qvel[:] = 0
        if self.model.na:
            self.data.act[:] = self.k_f * speeds**2
        self.mujoco.mj_forward(self.model, self.data)

    def _inverse(self, q):
        qi = np.zeros(4)
        self.mujoco.mju_negQuat(qi, q / np.linalg.norm(q))
        return qi

    def _rotated(self, q, v):
        out = np.zeros(3)
        self.mujoco.mju_rotVecQuat(out, np.asarray(v, dtype=float), q)
        return out

    def state(self) -> np.ndarray:
        """x = [q_r, q_d, ω, v] (MuJoCo's free joint has the world velocity and the body rate)."""
        q = self.data.qpos[3:7] / np.linalg.norm(self.data.qpos[3:7])
        v_body = self._rotated(self._inverse(q), self.data.qvel[:3])
        return _core.state_from_pose(self.data.qpos[:3].copy(), q, self.data.qvel[3:6].copy(), v_body)

    def hold(self, on: bool) -> None:
        """Switches the weld on (keeping the current pose: its relpose is the world in the body
        frame, the inverse of the body pose) or off."""
        if on and not self.data.eq_active[self._hold]:
            qi = self._inverse(self.data.qpos[3:7])
            self.model.eq_data[self._hold][3:6] = self._rotated(qi, -self.data.qpos[:3])
            self.model.eq_data[self._hold][6:10] = qi
            self.data.qvel[:] = 0
        self.data.eq_active[self._hold] = 1 if on else 0

    def step(self, speeds: np.ndarray, n: int = 1) -> None:
        self.data.ctrl[:] = self.k_f * np.asarray(speeds) ** 2
        self.mujoco.mj_step(self.model, self.data, nstep=n)

    def thrusts(self) -> np.ndarray:
        return self.data.actuator_force.copy()


def fly(scenario, controller: str) -> dict:
    """Flies ``controller`` of ``scenario`` with MuJoCo as the plant; the same log keys and
    metrics as the native flight (rotor speeds are those of the actuators' thrusts)."""
    spec = scenario.spec
    kinds = {d["kind"] for d in spec.get("disturbances", [])}
    if kinds - {"hold"}:
        raise ValueError(f"disturbances = {sorted(kinds - {'hold'})}: the MuJoCo backend models only holds so far")
    if any(v != 0 for v in spec.get("sensor_noise", {}).values()):
        raise ValueError("sensor_noise: the MuJoCo backend has no sensor noise yet")
    vehicle = scenario.vehicle
    if np.any(vehicle.rotor_drag != 0):
        raise ValueError("vehicle.drag: the MuJoCo backend has no rotor drag yet; set drag = 0")
    gravity = spec.get("gravity", 9.81)
    physics_dt = 1.0 / spec["rates"]["physics_hz"]
    per_control = int(round(spec["rates"]["physics_hz"] / spec["rates"]["control_hz"]))
    plant = Plant(vehicle, gravity, physics_dt)
    ctl = _core.FlightController(scenario._core, controller)
    pose = scenario._core.initial_pose()
    plant.set_pose(pose[:3], pose[3:], vehicle.hover_speeds(gravity))
    holds = scenario.hold_windows
    dt = physics_dt * per_control
    keys = ("t", "x", "position", "velocity", "omega", "rotor_speeds", "rotor_commands", "held", "mu", "tau",
            "tau_star", "rho", "saturated", "wrench_requested", "wrench_delivered")
    log = {k: [] for k in keys}
    error = None
    for k in range(int(round(scenario.duration / dt))):
        t = k * dt
        x = plant.state()
        try:
            cmd = ctl.command(t, x)
        except ValueError as err:
            error = f"flight diverged at t = {t:.4f} s: {err}"
            break
        held = any(a <= t < b for a, b in holds)
        for key, value in [("t", t), ("x", x), ("position", plant.data.qpos[:3].copy()), ("velocity", plant.data.qvel[:3].copy()),
                           ("omega", plant.data.qvel[3:6].copy()), ("rotor_speeds", np.sqrt(np.maximum(plant.thrusts(), 0) / plant.k_f)),
                           ("rotor_commands", cmd["speeds"]), ("held", held), ("mu", cmd["mu"]), ("tau", cmd["tau"]),
                           ("tau_star", cmd["tau_star"]), ("rho", cmd["rho"]), ("saturated", cmd["saturated"]),
                           ("wrench_requested", cmd["requested"]), ("wrench_delivered", cmd["delivered"])]:
            log[key].append(value)
        plant.hold(held)
        plant.step(cmd["speeds"], per_control)
    out = {key: np.array(v) for key, v in log.items()}
    out["attitude"] = out["x"][:, 0:4]
    out["s_desired"] = scenario._core.time_law_at(out["t"])
    out.update(path_errors(scenario.path, out["position"], out["s_desired"]))
    out["controller"], out["error"], out["backend"] = controller, error, "mujoco"
    out["metrics"] = scenario._core.metrics(out["t"], out["rotor_speeds"], out["saturated"].tolist(), out["lambda"],
                                            out["delta"], out["s_closest"], error)
    return out
