"""Underactuated airframes (issue 36, first part): the Crazyflie and X500 presets and the
coplanar hexarotor fly every bundled scenario with SE(3) tracking."""

import copy

import numpy as np
import pytest

import dqmr

BUNDLED = ["paper", "circle-heading", "helix-heading", "lemniscate-heading", "spiral-heading", "yaw-ramp"]
#: Rotors that answer at once and drag nothing: what is left is the law, per unit of mass.
IDEAL = {"tau_up": 0.0, "tau_down": 0.0, "drag": 0.0}


def _fly(name: str, vehicle: dict, controller: str = "se3") -> dict:
    spec = copy.deepcopy(dqmr.Scenario.bundled(name).resolved)
    spec.update(vehicle=vehicle, controllers=[controller], observer={"controllers": []})
    f = dqmr.Scenario(spec).fly(controller)
    assert f["status"] == "ok" and f["metrics"]["completion_time_s"] is not None, (name, vehicle, controller, f["error"])
    return f["metrics"]


@pytest.mark.parametrize("name", BUNDLED)
def test_quadrotors_and_a_coplanar_hexarotor_fly_every_bundled_scenario(name):
    # Each flies it to the end without stopping, and keeps to the path within 0.7 m (the holds'
    # catch-ups cut across, as PD tracking does). The gains are per unit of mass and inertia: a
    # 30 g and a 2 kg quadrotor with ideal rotors fly a scenario without a hold alike to 10 µm;
    # with their own motors and rotor drag, the Crazyflie and the coplanar hexarotor (whose
    # rotor drag per unit of mass is the same, 0.24/s; the X500's is half) to 0.5 mm.
    flown = {preset: _fly(name, {"preset": preset}) for preset in ("crazyflie", "x500", "hex-coplanar")}
    assert all(m["lambda_max_m"] < 0.7 for m in flown.values()), flown
    if flown["hex-coplanar"]["saturated_fraction"] == 0:
        assert abs(flown["crazyflie"]["lambda_max_m"] - flown["hex-coplanar"]["lambda_max_m"]) < 5e-4
        ideal = [_fly(name, {"preset": preset, **IDEAL})["lambda_max_m"] for preset in ("crazyflie", "x500")]
        assert abs(ideal[0] - ideal[1]) < 1e-5, ideal


@pytest.mark.parametrize("name", BUNDLED)
def test_maneuver_regulation_on_se3_flies_every_bundled_scenario_on_the_path(name):
    # se3-regulation on the Crazyflie: to the end of each, and never further from the path than
    # se3 is (the reference waits for the vehicle: on the held scenarios a tenth of se3's λ).
    tracking, regulating = _fly(name, {"preset": "crazyflie"}), _fly(name, {"preset": "crazyflie"}, "se3-regulation")
    assert regulating["lambda_max_m"] <= tracking["lambda_max_m"] + 1e-4, (regulating["lambda_max_m"], tracking["lambda_max_m"])
    assert regulating["lambda_max_m"] < 0.05


def _rotorpy_start(scenario, flight: dict) -> dict:
    """RotorPy's state of the dqmr flight's start: its pose, at rest, the rotors at hover."""
    from rotorpy.vehicles.crazyflie_params import quad_params

    w, x, y, z = flight["attitude"][0]
    hover = np.sqrt(quad_params["mass"] * scenario.gravity / (4 * quad_params["k_eta"]))
    zero = np.zeros(3)
    return {
        "x": flight["position"][0].copy(),
        "v": zero,
        "q": np.array([x, y, z, w]),
        "w": zero,
        "wind": zero,
        "rotor_speeds": np.full(4, hover),
    }


def _rotorpy_flight(scenario, flight: dict) -> np.ndarray:
    """RotorPy's Crazyflie (aerodynamics off) under RotorPy's SE3Control at the scenario's
    gains, on the scenario's reference, from the dqmr flight's start: the positions at its
    control steps. RotorPy integrates each step with scipy's adaptive RK45, dqmr with RK4 at
    1 kHz."""
    from rotorpy.controllers.quadrotor_control import SE3Control
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    def yaw(q):
        w, x, y, z = q.T
        return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))

    def flat(t: float) -> dict:
        # The reference of dqmr's se3 at τ = t: α(σ), its rates, and the path attitude's heading.
        s, ds, dds = scenario.time_law.at(np.array([t]))[0]
        p = scenario.path.position_derivatives(np.array([s]))[0]
        h = 1e-6
        yaws = np.unwrap(yaw(scenario.path.attitude(scenario.time_law.at(np.array([t - h, t, t + h]))[:, 0])))
        zero = np.zeros(3)
        return {
            "x": p[0],
            "x_dot": p[1] * ds,
            "x_ddot": p[2] * ds**2 + p[1] * dds,
            "x_dddot": zero,
            "x_ddddot": zero,
            "yaw": yaws[1],
            "yaw_dot": (yaws[2] - yaws[0]) / (2 * h),
            "yaw_ddot": 0.0,
        }

    vehicle, control = Multirotor(quad_params, aero=False), SE3Control(quad_params)
    (k_x, k_v), (k_r, k_w) = scenario.spec["se3"]["position"], scenario.spec["se3"]["attitude"]
    control.kp_pos, control.kd_pos, control.kp_att, control.kd_att = np.full(3, k_x), np.full(3, k_v), k_r, k_w
    state = _rotorpy_start(scenario, flight)
    positions = np.zeros((len(flight["t"]), 3))
    for k, t in enumerate(flight["t"]):
        positions[k] = state["x"]
        state = vehicle.step(state, control.update(t, state, flat(t)), scenario.control_dt)
    return positions


@pytest.mark.slow
@pytest.mark.parametrize("name", ["circle-heading", "lemniscate-heading"])
def test_the_crazyflie_under_se3_flies_as_rotorpys_under_its_se3control(name):
    # An independent plant and controller: RotorPy's Crazyflie (its numbers, its RotorPy
    # inertia, rotor drag and the other aerodynamics off) under RotorPy's SE3Control at the same
    # gains, on the same reference (the circle, and the figure eight with the heading along the
    # path: the yaw rate fed forward), 5 s through the start ramp. Differences left: RotorPy's
    # adaptive integration against dqmr's RK4, and the reference's yaw rate by differences.
    # Measured: 15 and 20 µm at most (of 1.7 and 1.9 m flown), around the ramp's end.
    pytest.importorskip("rotorpy")
    spec = copy.deepcopy(dqmr.Scenario.bundled(name).resolved)
    spec.update(
        vehicle={"preset": "crazyflie", "inertia": [1.43e-5, 1.43e-5, 2.89e-5], "drag": 0.0},
        controllers=["se3"],
        disturbances=[],
        observer={"controllers": []},
        duration=5.0,
    )
    spec["timing"]["t0"] = 1.0
    s = dqmr.Scenario(spec)
    f = s.fly("se3")
    gap = np.linalg.norm(_rotorpy_flight(s, f) - f["position"], axis=1)
    moved = np.linalg.norm(f["position"] - f["position"][0], axis=1).max()
    assert moved > 0.5 and gap.max() < 1e-4, (moved, gap.max(), f["t"][gap.argmax()])


@pytest.mark.parametrize("name, controller", [("paper-quadrotor", "se3-regulation"), ("paper", "recovery-optimal")])
def test_the_attitude_error_is_the_angle_to_the_paths_attitude_at_the_foot_point(name, controller):
    # attitude_error_*_deg against the angle between the flown attitude and the path's at each
    # foot point, from t0 on, computed here from the flight's arrays: the quadrotor off the
    # ±5° roll and pitch profile by degrees, the tilted hexarotor by a tenth of one.
    s = dqmr.Scenario.bundled(name)
    f = s.fly(controller)
    q, q_path = f["attitude"], s.path.attitude(f["s_closest"])
    angle = np.degrees(2 * np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", q, q_path)), 0.0, 1.0)))[f["t"] >= s.t0]
    m = f["metrics"]
    assert m["attitude_error_max_deg"] == pytest.approx(angle.max(), abs=1e-6)
    assert m["attitude_error_rms_deg"] == pytest.approx(np.sqrt(np.mean(angle**2)), rel=1e-6)  # arccos near 1
    assert (m["attitude_error_rms_deg"] > 3.0) == (name == "paper-quadrotor")


def _rotation(q: np.ndarray) -> np.ndarray:
    """The rotation matrix of a unit quaternion [w, x, y, z] (body to world), by scipy."""
    from scipy.spatial.transform import Rotation

    w, x, y, z = q
    return Rotation.from_quat([x, y, z, w]).as_matrix()


class _HoverByRates:
    """A thrust-and-rates policy written from its definition (not dqmr's): a PD on position to
    a force, its part along body z as the thrust, body z turned toward it (the heading kept
    along ``heading``) by a rate proportional to the attitude error on SO(3)."""

    name = "hover-by-rates"
    K_X, K_V, K_R = 6.0, 4.0, 8.0

    def __init__(self, mass: float, gravity: float, target: np.ndarray, heading: np.ndarray):
        self.m, self.g, self.target, self.heading = mass, gravity, target, heading

    def __call__(self, p: np.ndarray, v: np.ndarray, r: np.ndarray) -> np.ndarray:
        f = self.m * (np.array([0.0, 0.0, self.g]) - self.K_X * (p - self.target) - self.K_V * v)
        b3 = f / np.linalg.norm(f)
        b2 = np.cross(b3, self.heading)
        b2 /= np.linalg.norm(b2)
        r_c = np.column_stack([np.cross(b2, b3), b2, b3])
        e = 0.5 * (r_c.T @ r - r.T @ r_c)
        return np.array([f @ r[:, 2], *(-self.K_R * np.array([e[2, 1], e[0, 2], e[1, 0]]))])

    def command(self, t: float, x: np.ndarray) -> dict:
        r = _rotation(x[:4])
        w, u, dw, du = x[0], x[1:4], x[4], x[5:8]
        p = 2 * (-dw * u + w * du - np.cross(du, u))
        return {"thrust_rates": self(p, r @ x[11:14], r)}


@pytest.mark.slow
def test_thrust_and_rates_fly_the_crazyflie_as_rotorpys_rate_loop():
    # One policy on two plants: dqmr's Crazyflie through its [rate_loop] and RotorPy's
    # Multirotor (its numbers, aerodynamics off), 1.5 s of a 0.4 m move to a point. On RotorPy's
    # plant the rates go (a) through the documented law τ = J K (ω_d − ω) + ω × J ω written here
    # (`cmd_ctbm`: the same law on another plant and integrator; measured 13 µm apart) and (b)
    # through RotorPy's own `cmd_ctbr`, which leaves out ω × J ω (0.54 mm: the term is 1% of the
    # torque here). dqmr's physics at 20 kHz: its motors take the exact lag once per physics
    # step, RotorPy's integrate it with the body; at 1 kHz that alone is 0.26 mm on this move.
    pytest.importorskip("rotorpy")
    from rotorpy.vehicles.crazyflie_params import quad_params
    from rotorpy.vehicles.multirotor import Multirotor

    gain, j = 16.0, np.diag([1.43e-5, 1.43e-5, 2.89e-5])
    spec = copy.deepcopy(dqmr.Scenario.bundled("circle-heading").resolved)
    spec.update(
        vehicle={"preset": "crazyflie", "inertia": np.diag(j).tolist(), "drag": 0.0},
        controllers=["se3"],
        disturbances=[],
        observer={"controllers": []},
        duration=1.5,
        rate_loop={"gains": [gain] * 3},
        rates={"physics_hz": 20000.0, "control_hz": 500.0},
    )
    s = dqmr.Scenario(spec)
    start, attitude = s.path.position(np.array([0.0]))[0], s.path.attitude(np.array([0.0]))[0]
    policy = _HoverByRates(s.vehicle.mass, s.gravity, start + [0.3, -0.2, 0.2], _rotation(attitude)[:, 0])
    f = s.fly(policy)
    assert f["status"] == "ok" and np.linalg.norm(f["position"][-1] - policy.target) < 0.05, f["error"]

    def rotorpy(abstraction: str, control) -> np.ndarray:
        params = {**quad_params, "k_w": gain}
        vehicle = Multirotor(params, control_abstraction=abstraction, aero=False)
        state = _rotorpy_start(s, f)
        positions = np.zeros_like(f["position"])
        for k in range(len(f["t"])):
            positions[k] = state["x"]
            qx, qy, qz, qw = state["q"]
            c = policy(state["x"], state["v"], _rotation(np.array([qw, qx, qy, qz])))
            state = vehicle.step(state, control(c, state["w"]), s.control_dt)
        return np.linalg.norm(positions - f["position"], axis=1).max()

    law = rotorpy("cmd_ctbm", lambda c, w: {"cmd_thrust": c[0], "cmd_moment": j @ (gain * (c[1:] - w)) + np.cross(w, j @ w)})
    theirs = rotorpy("cmd_ctbr", lambda c, w: {"cmd_thrust": c[0], "cmd_w": c[1:]})
    assert law < 3e-5 and theirs < 1e-3, (law, theirs)


def test_a_quadrotors_run_draws_each_flights_attitude_error_as_its_metric_sums_it(tmp_path):
    # The attitude_errors figure of a quadrotor's run: each drawn line is the angle computed here
    # from the flight's arrays, its largest value from t0 the flight's attitude_error_max_deg;
    # written by report.write for the quadrotor, not for the fully actuated paper vehicle.
    from dqmr import plots, report

    spec = copy.deepcopy(dqmr.Scenario.bundled("paper-quadrotor").resolved)
    spec["duration"] = 20.0
    s = dqmr.Scenario(spec)
    flights = s.run(["se3", "se3-regulation"])
    fig = plots.attitude_errors(flights, s)
    lines = {line.get_label(): line for line in fig.axes[0].get_lines()}
    for name, f in flights.items():
        q, q_path = f["attitude"], s.path.attitude(f["s_closest"])
        angle = np.degrees(2 * np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", q, q_path)), 0.0, 1.0)))
        drawn = lines[plots.LABELS[name]].get_ydata()
        np.testing.assert_allclose(drawn, angle, atol=1e-5)
        assert drawn[f["t"] >= s.t0].max() == pytest.approx(f["metrics"]["attitude_error_max_deg"], abs=1e-9)
    written = {p.name for p in report.write(flights, s, report.prepare(tmp_path / "quad"))}
    assert {"attitude_errors.png", "attitude_errors.pdf"} <= written
    hexarotor = dqmr.Scenario({**spec, "vehicle": {"preset": "neo11-tilted"}, "controllers": ["tracking"]})
    assert not any(
        "attitude_errors" in p.name
        for p in report.write(hexarotor.run(["tracking"]), hexarotor, report.prepare(tmp_path / "hex"))
    )
