"""The Rust controller on a plant of your own, written in Python.

dqmr's simulator is one plant; ``Scenario.controller(name)`` gives the same Rust controller for
any other. Here the plant is a few lines of numpy: the rigid body of ``dqmr.state_derivative``
integrated by a classical RK4 at 1 kHz, behind first-order motors, with rotor drag against the
air and the paper's forced stop (the pose frozen, the twist zero, the controller running). The
controller is asked for rotor speeds once per control step (500 Hz), in time order.

The scenario is the paper's experiment shortened: a 3 s hold from t = 9 s and 20 s of flight.

    python examples/own_plant.py [OUT]      # OUT is accepted and unused: this example writes nothing

Output: the final distance to the path, ``final lambda_m = <value>``, and the largest after the
release; the same flight on dqmr's own plant gives the same final λ to rounding, 1e-15 m
(tests/test_examples.py).
"""

import copy
import sys
import time

import numpy as np

import dqmr


def shortened_paper() -> dqmr.Scenario:
    """The paper's scenario, as a dict changed and validated again."""
    spec = copy.deepcopy(dqmr.Scenario.paper().spec)
    spec["duration"] = 20.0
    spec["controllers"] = ["regulation"]
    spec["disturbances"] = [{"kind": "hold", "start": 9.0, "duration": 3.0}]
    return dqmr.Scenario(spec)


class Plant:
    """A multirotor in numpy: motors lag the commanded speed, RK4 integrates the rigid body under
    the rotors' wrench and their drag against still air."""

    def __init__(self, vehicle, gravity: float, x0: np.ndarray):
        self.vehicle, self.g = vehicle, gravity
        self.A = vehicle.allocation_matrix()  # wrench [f; τ] = A @ speeds²
        self.w_min, self.w_max = vehicle.speed_limits
        self.tau_up, self.tau_down = vehicle.motor_time_constants
        # Rotor drag against still air, −c_i |w_i| P_i (v + ω × r_i), P_i the projection across
        # rotor i's axis, is linear in the body twist: per rotor a 6×6 map from [v; ω] to the
        # body wrench [f; τ] of its drag (the torque r_i × f_i), weighted by c_i |w_i| each step.
        r, axis = vehicle.rotor_positions, vehicle.rotor_axes  # (n, 3), body frame
        skew = np.array([[[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]] for p in r])  # r_i ×
        across = np.eye(3) - axis[:, :, None] * axis[:, None, :]  # P_i
        to_air = np.concatenate([np.broadcast_to(np.eye(3), skew.shape), -skew], axis=2)  # [v; ω] -> v + ω × r_i
        self.drag_maps = np.concatenate([across, skew @ across], axis=1) @ to_air  # (n, 6, 6)
        self.drag = vehicle.rotor_drag
        self.speeds = vehicle.hover_speeds(gravity)  # the motors start at hover, as dqmr's do
        self.x = np.array(x0, dtype=float)
        self.frozen = None

    def input(self, x: np.ndarray, thrust: np.ndarray, drag: np.ndarray) -> np.ndarray:
        """u = [τ; f] at state x, the order state_derivative takes (A and the drag give [f; τ])."""
        wrench = thrust + drag @ np.concatenate([x[11:14], x[8:11]])  # x = [q_r, q_d, ω, v]
        return np.concatenate([wrench[3:], wrench[:3]])

    def step(self, command: np.ndarray, held: bool, dt: float) -> None:
        target = np.clip(command, self.w_min, self.w_max)
        tau = np.where(target > self.speeds, self.tau_up, self.tau_down)  # s; 0: no lag
        gain = np.where(tau > 0, -np.expm1(-dt / np.where(tau > 0, tau, 1.0)), 1.0)  # the exact lag over dt
        self.speeds = self.speeds + gain * (target - self.speeds)
        if held:  # the paper's forced stop: the pose of the hold's first instant, at rest
            if self.frozen is None:
                self.frozen = self.x[:8].copy()
            self.x = np.concatenate([self.frozen, np.zeros(6)])
            return
        self.frozen = None
        # The speeds and the wrench, drag included, are held over the step, as dqmr's own plant
        # holds them (docs/model.md: what evaluating the drag at each RK4 stage would change).
        thrust = self.A @ self.speeds**2
        drag = -np.tensordot(self.drag * np.abs(self.speeds), self.drag_maps, axes=1)
        x = self.x
        u = self.input(x, thrust, drag)
        f = lambda x: dqmr.state_derivative(self.vehicle, x, u, self.g)  # noqa: E731
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        self.x = renormalized(x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4))


def renormalized(x: np.ndarray) -> np.ndarray:
    """q_r unit with q_r0 >= 0 and q_d orthogonal to it: a unit dual quaternion again."""
    x = x.copy()
    n = np.linalg.norm(x[:4])
    r, d = x[:4] / n, x[4:8] / n
    d = d - r * (r @ d)
    sign = -1.0 if r[0] < 0 else 1.0
    x[:4], x[4:8] = sign * r, sign * d
    return x


def fly(scenario: dqmr.Scenario, controller: str = "regulation") -> dict:
    """The closed loop: the controller at the control rate, the plant at the physics rate."""
    physics_dt = scenario.physics_dt
    per_control = round(scenario.resolved["rates"]["physics_hz"] / scenario.resolved["rates"]["control_hz"])
    control_dt = physics_dt * per_control
    path = scenario.path
    start = path.position(0.0) + scenario.resolved["start_offset"]
    x0 = dqmr.state_from_pose(start, path.attitude(0.0))  # hovering at the path's start
    plant = Plant(scenario.vehicle, scenario.gravity, x0)
    c = scenario.controller(controller)
    holds = scenario.hold_windows
    held = lambda t: any(a <= t < b for a, b in holds)  # noqa: E731
    ts, positions = [], []
    for k in range(round(scenario.duration / control_dt)):
        t = k * control_dt
        ts.append(t)
        positions.append(_position(plant.x))
        command = c.command(t, plant.x)["speeds"]
        for j in range(per_control):
            plant.step(command, held(t + j * physics_dt), physics_dt)
    t = np.array(ts)
    errors = dqmr.path_errors(path, t, np.array(positions), scenario.s_desired(t))
    return {"t": t, "position": np.array(positions), "lambda": errors["lambda"], "delta": errors["delta"]}


def _position(x: np.ndarray) -> np.ndarray:
    """p = 2 q_d ⊗ q_r* (vector part), world frame."""
    w, v = x[0], x[1:4]
    dw, dv = x[4], x[5:8]
    # (dw, dv) ⊗ (w, −v): vector part = −dw v + w dv − dv × v
    return 2 * (-dw * v + w * dv - np.cross(dv, v))


def main() -> None:
    s = shortened_paper()
    start = time.perf_counter()
    f = fly(s)
    seconds = time.perf_counter() - start
    release = s.hold_windows[0][1]
    after = f["t"] >= release
    print(f"flew {s.duration:.0f} s of the shortened paper scenario on a numpy plant in {seconds:.1f} s")
    print(f"lambda max after release = {f['lambda'][after].max():.6f} m, final delta = {f['delta'][-1]:.6f} m")
    print(f"final lambda_m = {f['lambda'][-1]:.12g}")


if __name__ == "__main__":
    main() if len(sys.argv) <= 2 else sys.exit("usage: own_plant.py [OUT]")
