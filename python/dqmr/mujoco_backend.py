"""MuJoCo as an independent plant for the same Rust controllers.

The model is generated from a :class:`dqmr.Vehicle`: one free body with the vehicle's mass and
inertia, one site per rotor on its (tilted) axis, and one actuator per rotor acting on that
site with gear ``[0, 0, 1, 0, 0, −σ k_m]``: its force is the thrust along the rotor axis and
its torque the rotor's drag torque. **Control = thrust in N**: a rotor-speed command ``w`` becomes
``ctrl = k_f w²``, within ``ctrlrange = [k_f w_min², k_f w_max²]``. The actuator's first-order
``filter`` dynamics, with the motor time constant, lag the *thrust*, where the native plant
lags the rotor *speed* (the two agree to first order around a speed; docs/mujoco.md); a rotor
that spins up and down at different rates (``tau_up`` ≠ ``tau_down``) gets the one of its
direction before each step, as the native motor does.

The flight runs the core's closed loop (``dqmr::sim::fly_on``) with MuJoCo as its plant: the
Rust controller, disturbances, sensor noise and log are the native flight's. The core applies
what the model does not carry, rotor drag against the air and the disturbances' forces and
torques, as ``xfrc_applied``, and switches the hold, a weld equality whose relpose keeps the
pose of the moment it begins.
"""

from __future__ import annotations

import numpy as np

from . import _core


def mjcf(vehicle, gravity: float = 9.81, timestep: float = 1e-3, integrator: str = "RK4", path=None) -> str:
    """The MJCF text of ``vehicle`` (open it in MuJoCo's viewer with ``python -m mujoco.viewer``);
    with a ``path``, the path is drawn and the vehicle starts at its first pose."""
    J = vehicle.inertia
    moments = np.linalg.eigvalsh(J)
    if moments[0] + moments[1] < moments[2] * (1 - 1e-9):
        raise ValueError(
            f"vehicle.inertia = {np.round(np.diag(J), 6).tolist()}: MuJoCo needs principal moments with A + B >= C, "
            f"which every rigid body satisfies; these have {moments[0] + moments[1]:.4g} < {moments[2]:.4g} "
            "(published moments often break it, RotorS' Neo 11 (inertia = \"rotors\") and RotorPy's Crazyflie among "
            "them: leave inertia out for a preset's rigid-body moments, or give a physical inertia)"
        )
    spins = vehicle.spins
    w_min, w_max = vehicle.speed_limits
    k_f, k_m, tau = vehicle.rotor_constants
    up, down = vehicle.motor_time_constants
    for i in np.flatnonzero((up > 0) != (down > 0)):
        raise ValueError(
            f"vehicle.rotors[{i}].tau_up, tau_down = {up[i]:g}, {down[i]:g}: expected both positive or both 0 on MuJoCo, "
            "whose filter actuator lags or does not (the native plant flies one lag and no other)"
        )
    arms = _airframe(vehicle, ".3 .3 .3 1")
    actuators = "\n".join(
        f'    <general name="thrust{i}" site="rotor{i}" gear="0 0 1 0 0 {-s * k_m[i]:.9g}" '
        + (f'dyntype="filter" dynprm="{tau[i]:.9g}" ' if tau[i] > 0 else "")
        + f'ctrlrange="{k_f[i] * w_min[i] ** 2:.9g} {k_f[i] * w_max[i] ** 2:.9g}" ctrllimited="true"/>'
        for i, s in enumerate(spins)
    )
    start, trace, ground = "", "", -1.5
    if path is not None:
        p0, q0 = path.position(0.0), path.attitude(0.0)
        start = f' pos="{p0[0]:.9g} {p0[1]:.9g} {p0[2]:.9g}" quat="{q0[0]:.9g} {q0[1]:.9g} {q0[2]:.9g} {q0[3]:.9g}"'
        trace, ground = path_trace(path)
    return f"""<mujoco model="{vehicle.name}">
  <option timestep="{timestep:.9g}" gravity="0 0 {-gravity:.9g}" integrator="{integrator}" density="0" viscosity="0">
    <flag contact="disable"/>
  </option>
  <worldbody>
    <light pos="0 0 6" dir="0 0 -1"/>
    <geom name="ground" type="plane" size="20 20 0.01" pos="0 0 {ground:.4f}" rgba=".93 .93 .93 1" contype="0" conaffinity="0"/>
{trace}
    <body name="vehicle"{start}>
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


def path_trace(path, samples: int = 400) -> tuple[str, float]:
    """The path as a chain of thin capsules (MJCF geoms), and a ground height 1 m below it."""
    p = path.position(np.linspace(0, path.duration, samples))
    geoms = "\n".join(
        f'    <geom type="capsule" fromto="{a[0]:.4f} {a[1]:.4f} {a[2]:.4f} {b[0]:.4f} {b[1]:.4f} {b[2]:.4f}" '
        f'size="0.006" rgba="0 0 0 .5" contype="0" conaffinity="0"/>'
        for a, b in zip(p[:-1], p[1:])
        if np.linalg.norm(b - a) > 1e-9
    )
    return geoms, p[:, 2].min() - 1.0


def _airframe(vehicle, rgba: str) -> str:
    """Hub, arms, and the rotor discs (blue ccw, orange cw) as the actuators' sites. (The
    replay's airframe, in a controller's colour and scaled, is :func:`dqmr.render.airframe`.)"""
    parts = [f'      <geom type="cylinder" size="0.08 0.03" rgba="{rgba}" mass="0" contype="0" conaffinity="0"/>']
    for i, (p, a, s) in enumerate(zip(vehicle.rotor_positions, vehicle.rotor_axes, vehicle.spins)):
        disc = ".2 .5 .9 .6" if s > 0 else ".9 .4 .2 .6"
        parts.append(
            f'      <geom type="capsule" fromto="0 0 0 {p[0]:.6g} {p[1]:.6g} {p[2]:.6g}" size="0.012" rgba="{rgba}" mass="0" contype="0" conaffinity="0"/>'
        )
        where = f'pos="{p[0]:.6g} {p[1]:.6g} {p[2]:.6g}" zaxis="{a[0]:.9g} {a[1]:.9g} {a[2]:.9g}"'
        parts.append(f'      <site name="rotor{i}" {where} type="cylinder" size="0.1 0.005" rgba="{disc}"/>')
    return "\n".join(parts)


#: MuJoCo integrators the backend offers (RK4 matches the native integrator; docs/mujoco.md).
INTEGRATORS = ("RK4", "Euler", "implicit", "implicitfast")


def _mj_step_address() -> int:
    """Address of ``mj_step`` in the MuJoCo library the ``mujoco`` package has loaded (opening
    it again returns the same loaded copy)."""
    import ctypes
    from pathlib import Path

    import mujoco

    folder = Path(mujoco.__file__).parent
    libs = [lib for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll") for lib in sorted(folder.glob(pattern))]
    if not libs:
        raise ValueError(f"MuJoCo: no shared library next to {mujoco.__file__}")
    return ctypes.cast(ctypes.CDLL(str(libs[0])).mj_step, ctypes.c_void_p).value


class Plant:
    """A vehicle in MuJoCo: the generated model and its data, and the core's plant over them
    (``core``), which the Rust closed loop steps without a Python call per step."""

    def __init__(self, vehicle, gravity: float, timestep: float, integrator: str = "RK4"):
        import mujoco

        if integrator not in INTEGRATORS:
            raise ValueError(f"integrator = {integrator!r}: expected one of {', '.join(INTEGRATORS)}")
        self.vehicle = vehicle
        self.model = mujoco.MjModel.from_xml_string(mjcf(vehicle, gravity, timestep, integrator))
        self.data = mujoco.MjData(self.model)
        self.core = _core.MujocoPlant(vehicle, gravity, self.model, self.data, _mj_step_address())

    @classmethod
    def of(cls, scenario, integrator: str = "RK4") -> Plant:
        """The plant of ``scenario``: its vehicle, gravity and physics step."""
        return cls(scenario.vehicle, scenario.gravity, scenario.physics_dt, integrator)


def fly(scenario, controller: str, integrator: str = "RK4") -> dict:
    """Flies ``controller`` of ``scenario`` with MuJoCo as the plant: the core's closed loop,
    disturbances, noise and hold, so the same log keys and metrics as the native flight
    (rotor speeds are those of the actuators' thrusts)."""
    out = scenario._core.fly(controller, Plant.of(scenario, integrator).core)
    out["backend"] = "mujoco"
    return out
