"""The TOPP bound against the toppra package (Pham & Pham's own implementation of TOPP-RA),
with the constraint built here from the path's positions and attitudes alone (finite
differences, rotation matrices) and the allocation matrix: nothing of dqmr's coefficients."""

import copy

import numpy as np
import pytest

import dqmr

ta = pytest.importorskip("toppra")
from toppra.interpolator import AbstractGeometricPath  # noqa: E402

MARGIN = (0.05, 0.9)
G = 9.81


class Identity(AbstractGeometricPath):
    """The 1-dof path q(s) = s: toppra's coordinate is dqmr's path parameter itself."""

    def __init__(self, s0, s1):
        self._interval = np.array([s0, s1])

    def __call__(self, ss, order=0):
        ss = np.atleast_1d(np.asarray(ss, dtype=float))
        out = ss if order == 0 else (np.ones_like(ss) if order == 1 else np.zeros_like(ss))
        return out.reshape(-1, 1)

    @property
    def dof(self):
        return 1

    @property
    def path_interval(self):
        return self._interval

    @property
    def waypoints(self):
        return None


def rotation(path, s):
    w, x, y, z = path.attitude(np.array([s]))[0]
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def body_rate(path, s, h=1e-5):
    """Ω per unit ṡ from [Ω]x = Rᵀ R' (R' by central differences)."""
    w = rotation(path, s).T @ (rotation(path, s + h) - rotation(path, s - h)) / (2 * h)
    return 0.5 * np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]])


def inverse_dynamics(scenario):
    """Body wrench [f; τ] of the pose profile flown at (s, ṡ, s̈): Newton–Euler with every
    derivative by central differences, cached per s (toppra asks three times per node)."""
    path, vehicle = scenario.path, scenario.vehicle
    m, J = vehicle.mass, vehicle.inertia
    cache = {}

    def terms(s):
        # Central differences everywhere: the spiral's and helix's formulas extend past [0, T].
        if s not in cache:
            p = lambda u: path.position(np.array([u]))[0]  # noqa: E731
            h1, h2 = 1e-4, 1e-3
            d1 = (p(s + h1) - p(s - h1)) / (2 * h1)
            d2 = (p(s + h2) - 2 * p(s) + p(s - h2)) / h2**2
            om_d = (body_rate(path, s + h2) - body_rate(path, s - h2)) / (2 * h2)
            cache[s] = (rotation(path, s), d1, d2, body_rate(path, s), om_d)
        return cache[s]

    def inv_dyn(q, qd, qdd):
        R, d1, d2, om, om_d = terms(float(q[0]))
        sd, sdd = float(qd[0]), float(qdd[0])
        force = m * R.T @ (d1 * sdd + d2 * sd * sd + np.array([0.0, 0.0, G]))
        w = om * sd
        torque = J @ (om * sdd + om_d * sd * sd) + np.cross(w, J @ w)
        return np.concatenate([force, torque])

    return inv_dyn


SCHEMES = {"collocation": 0, "interpolation": 1}  # toppra's DiscretizationType values


def toppra_instance(scenario, grid, discretization="interpolation"):
    """toppra on dqmr's grid and discretization, rotor limits `lo <= A⁻¹W / ω_max² <= hi`."""
    v = scenario.vehicle
    A = v.allocation_matrix()
    assert A.shape == (6, 6)
    w_max2 = v.speed_limits[1] ** 2
    F1 = np.linalg.inv(A) / w_max2[:, None]
    F = np.vstack([F1, -F1])
    g = np.concatenate([np.full(6, MARGIN[1]), np.full(6, -MARGIN[0])])
    c = ta.constraint.SecondOrderConstraint(
        inverse_dynamics(scenario),
        lambda q: F,
        lambda q: g,
        dof=1,
        discretization_scheme=ta.constraint.DiscretizationType(SCHEMES[discretization]),
    )
    return ta.algorithm.TOPPRA([c], Identity(grid[0], grid[-1]), gridpoints=grid, solver_wrapper="seidel")


def helix_scenario():
    """The paper's scenario on a climbing helix with tangent yaw and a roll sinusoid."""
    spec = copy.deepcopy(dqmr.Scenario.paper().spec)
    spec["path"] = {
        "shape": "helix",
        "radius": 1.5,
        "zeta": 0.6,
        "climb": 0.15,
        "duration": 20.0,
        "attitude": {"yaw": "tangent", "roll_amp_deg": 4.0, "roll_freq": 1.0},
    }
    return spec


CASES = {
    # (spec, s0, ṡ0, s1, ṡ1): the paper from the held pose σ(9 s) = 3 to the end at rest.
    "paper": (lambda: dqmr.Scenario.paper().spec, 3.0, 0.0, 40.0, 0.0),
    "helix": (helix_scenario, 0.0, 0.0, 20.0, 1.0),
}


@pytest.mark.parametrize("discretization", SCHEMES)
@pytest.mark.parametrize("case", CASES)
def test_mvc_and_duration_match_toppra(case, discretization):
    make, s0, sd0, s1, sd1 = CASES[case]
    spec = make()
    spec["topp"] = {"margin": list(MARGIN), "intervals": 400, "discretization": discretization}
    scenario = dqmr.Scenario(spec)
    mvc = scenario.max_velocity_curve(s0, s1)
    grid = mvc["s"]
    # The MVC is a property of each node: toppra's feasible sets under collocation (under
    # interpolation they are the stage's, node i+1's rows included).
    X = toppra_instance(scenario, grid, "collocation").compute_feasible_sets()
    mvc_toppra = np.sqrt(X[:, 1])
    assert np.all(np.isfinite(mvc_toppra))
    # The issue asks for 1%; measured 2e-8 (the finite differences here).
    np.testing.assert_allclose(mvc["s_dot_max"], mvc_toppra, rtol=1e-5)

    profile = scenario.time_optimal_profile(s0, sd0, s1, sd1)
    inst = toppra_instance(scenario, grid, discretization)
    np.testing.assert_allclose(profile["s"], grid)
    sdd, sd, _ = inst.compute_parameterization(sd0, sd1)
    assert np.all(np.isfinite(sd)), "toppra found no parameterization"
    duration = np.sum(2 * np.diff(grid) / (sd[:-1] + sd[1:]))
    assert profile["duration"] == pytest.approx(duration, rel=1e-5)
    np.testing.assert_allclose(profile["s_dot"], sd, rtol=1e-4, atol=1e-6)


def test_catch_up_bound_is_on_the_schedule():
    s = dqmr.Scenario.paper()
    c = s.catch_up_bound(16.0, 3.0, 0.0)
    prof = c["profile"]
    assert c["after"] == pytest.approx(c["time"] - 16.0)
    assert c["schedule_feasible"]
    # The profile is the [topp] grid's, whose time is above the continuous optimum that "after"
    # extrapolates to.
    assert c["after"] < c["grid_after"] < 1.01 * c["after"]
    # The meeting is on the schedule with its speed (cruise: σ' = 1), and the profile gets there
    # no later than the bound.
    assert c["s_dot"] == pytest.approx(1.0)
    assert prof["s"][0] == 3.0 and prof["s"][-1] >= c["s"]
    assert 16.0 + prof["duration"] <= 16.0 + c["grid_after"] + 0.05
    assert prof["s_dot"][-1] == pytest.approx(1.0)
    # More rotor range, earlier return.
    assert s.catch_up_bound(16.0, 3.0, 0.0, margin=(0.0, 1.0))["time"] < c["time"]


@pytest.mark.parametrize("s, s_dot", [(3.0, 0.0), (3.0, 0.8), (8.0, 0.3)])
def test_the_bound_is_within_half_a_percent_of_its_limit_in_the_grid(s, s_dot):
    # The default grid's bound against the grid's own time on 16 times the intervals (its
    # first-order error there 0.02-0.05%, docs/topp.md): within 0.5%, as docs/topp.md states;
    # the default grid's own time is up to 1.6% above.
    default = dqmr.Scenario.paper().catch_up_bound(16.0, s, s_dot)
    spec = dqmr.Scenario.paper().spec
    spec["topp"] = {"intervals": 16000}
    fine = dqmr.Scenario(spec).catch_up_bound(16.0, s, s_dot)["grid_after"]
    assert default["after"] == pytest.approx(fine, rel=5e-3)
    assert abs(default["after"] / fine - 1) < abs(default["grid_after"] / fine - 1)


def test_bad_arguments_raise_value_error():
    s = dqmr.Scenario.paper()
    with pytest.raises(ValueError, match=r"margin = \[0.5, 0.2\]"):
        s.catch_up_bound(16.0, 3.0, 0.0, margin=(0.5, 0.2))
    with pytest.raises(ValueError, match="behind the schedule"):
        s.catch_up_bound(6.0, 3.0, 0.0)
    with pytest.raises(ValueError, match="topp.margin"):
        spec = copy.deepcopy(s.spec)
        spec["topp"] = {"margin": [0.1, 1.5]}
        dqmr.Scenario(spec)


def test_profile_lies_in_the_topp_ra_sets():
    s = dqmr.Scenario.paper()
    sets = s.topp_sets(3.0, 0.5, 12.0, 0.8)
    p = s.time_optimal_profile(3.0, 0.5, 12.0, 0.8)
    x = p["s_dot"] ** 2
    np.testing.assert_allclose(sets["s"], p["s"])
    for name in ("controllable", "reachable"):
        lo, hi = sets[name][:, 0], sets[name][:, 1]
        assert np.all(np.isfinite(lo)) and np.all(x >= lo - 1e-6) and np.all(x <= hi + 1e-6), name
    mvc = s.max_velocity_curve(3.0, 12.0)["s_dot_max"]
    assert np.all(p["s_dot"] <= mvc + 1e-9)
