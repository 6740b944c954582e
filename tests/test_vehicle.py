"""Vehicles from Python: presets, files, allocation, and bad input."""

import json
import subprocess
import sys

import numpy as np
import pytest

import dqmr


def test_ranks_and_refusal():
    assert dqmr.Vehicle.preset("neo11").rank == 6
    assert dqmr.Vehicle.preset("neo11-tilted").is_fully_actuated
    flat = dqmr.Vehicle.preset("hex-coplanar")
    assert flat.rank == 4 and not flat.is_fully_actuated


@pytest.mark.parametrize("name", dqmr.PRESETS)
def test_hover_speeds_reproduce_the_weight(name):
    v = dqmr.Vehicle.preset(name)
    w = v.hover_speeds()
    wrench = v.allocation_matrix() @ w**2
    assert np.allclose(wrench, [0, 0, v.mass * dqmr.GRAVITY, 0, 0, 0], atol=1e-9)
    assert np.allclose(v.wrench(w), wrench)


def test_allocation_matrix_columns_from_geometry(tilted):
    A = tilted.allocation_matrix()
    k_f, k_m = 1.269e-5, 0.016754
    for i, (p, z, s) in enumerate(zip(tilted.rotor_positions, tilted.rotor_axes, tilted.spins)):
        assert np.allclose(A[:3, i], k_f * z)
        assert np.allclose(A[3:, i], k_f * (np.cross(p, z) - s * k_m * z))
    assert np.linalg.matrix_rank(A) == 6


def test_lateral_force_of_the_rotors_neo11_is_about_4_percent():
    v = dqmr.Vehicle.preset("neo11")
    assert v.max_lateral_force() / (v.mass * dqmr.GRAVITY) == pytest.approx(0.04, abs=0.01)
    # A larger cant gives more.
    f10 = dqmr.Vehicle.preset("neo11-tilted", cant_deg=10).max_lateral_force()
    f20 = dqmr.Vehicle.preset("neo11-tilted", cant_deg=20).max_lateral_force()
    assert f20 > 1.8 * f10


@pytest.mark.parametrize(
    "overrides", [{"preset": "neo11"}, *({"preset": "neo11-tilted", "cant_deg": c} for c in (10.0, 20.0, 35.0))]
)
def test_lateral_force_is_the_lp_optimum_by_a_second_solver(overrides):
    # Oracle: the same LP (max t with A w² = [t cos h, t sin h, m g, 0, 0, 0] inside the rotor
    # limits) solved by HiGHS through scipy, against the core's clarabel. Both solve to 1e-7 or
    # better; a wrong row order, a missing torque row or a wrong bound moves the optimum by
    # percent.
    from scipy.optimize import linprog

    v = dqmr.Vehicle.preset(overrides["preset"], **{k: x for k, x in overrides.items() if k != "preset"})
    A, (w_min, w_max) = v.allocation_matrix(), v.speed_limits
    for h in np.radians([0.0, 17.0, 30.0, 90.0, 200.0]):
        eq = np.hstack([A, -np.array([[np.cos(h)], [np.sin(h)], [0], [0], [0], [0]])])
        rhs = [0, 0, v.mass * dqmr.GRAVITY, 0, 0, 0]
        bounds = [(lo**2, hi**2) for lo, hi in zip(w_min, w_max)] + [(0, None)]
        best = linprog(np.r_[np.zeros(6), -1.0], A_eq=eq, b_eq=rhs, bounds=bounds, method="highs")
        assert best.status == 0
        assert v.lateral_force(h) == pytest.approx(best.x[-1], rel=1e-6, abs=1e-9), np.degrees(h)


def test_allocate_is_exact_inside_and_saturates_outside(tilted):
    hover = np.array([0, 0, tilted.mass * dqmr.GRAVITY, 0, 0, 0.0])
    out = tilted.allocate(hover + [1.0, -0.5, 2.0, 0.05, -0.02, 0.1])
    assert not out["saturated"]
    assert np.allclose(out["delivered"], hover + [1.0, -0.5, 2.0, 0.05, -0.02, 0.1], atol=1e-9)
    assert tilted.is_attainable(hover + [1.0, -0.5, 2.0, 0.05, -0.02, 0.1])
    assert not tilted.is_attainable(hover * 3)
    big = tilted.allocate(hover * 3)
    _, w_max = tilted.speed_limits
    assert big["saturated"] and np.allclose(big["speeds"], w_max)


def test_vehicle_from_toml_and_dict(tmp_path):
    text = """
name = "quad"
mass = 1.2
inertia = [0.01, 0.012, 0.02]
k_f = 1e-5
k_m = 0.015
w_max = 900
[[rotors]]
position = [0.2, 0, 0]
axis = [0, 0, 1]
spin = "ccw"
[[rotors]]
position = [0, 0.2, 0]
axis = [0, 0, 1]
spin = "cw"
[[rotors]]
position = [-0.2, 0, 0]
axis = [0, 0, 1]
spin = "ccw"
[[rotors]]
position = [0, -0.2, 0]
axis = [0, 0, 1]
spin = "cw"
"""
    path = tmp_path / "quad.toml"
    path.write_text(text)
    v = dqmr.Vehicle.from_toml(path)
    assert (v.name, v.n_rotors, v.rank) == ("quad", 4, 4)
    assert np.allclose(v.inertia, np.diag([0.01, 0.012, 0.02]))
    d = dqmr.Vehicle.from_dict({"preset": "neo11-tilted", "cant_deg": 30, "inertia": np.array([0.07, 0.07, 0.15])})
    assert np.allclose(np.degrees(np.arccos(d.rotor_axes[:, 2])), 30)
    assert np.allclose(d.inertia, np.diag([0.07, 0.07, 0.15]))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"mass": -1.0}, r"vehicle.mass = -1: expected a finite number > 0"),
        ({"mass": float("nan")}, r"vehicle.mass = NaN"),
        ({"inertia": [0.1, -0.1, 0.2]}, r"vehicle.inertia .*positive-definite"),
        ({"inertia": [[0.1, 0.05, 0], [0.0, 0.1, 0], [0, 0, 0.2]]}, r"vehicle.inertia .*symmetric"),
        ({"cant_deg": 120}, r"vehicle.cant_deg = 120"),
        ({"w_max": 0}, r"vehicle.rotors\[0\].w_max = 0"),
        ({"k_f": "big"}, r"k_f"),
        ({"wmax": 10}, r"unknown field `wmax`"),
    ],
)
def test_bad_vehicle_fields_name_the_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        dqmr.Vehicle.preset("neo11-tilted", **kwargs)


def test_bad_rotor_axis_and_unknown_preset():
    rotor = {"position": [0.2, 0, 0], "axis": [0, 0, 0], "spin": "ccw"}
    with pytest.raises(ValueError, match=r"vehicle.rotors\[0\].axis"):
        dqmr.Vehicle.from_dict(
            {"mass": 1.0, "inertia": [0.01, 0.01, 0.02], "k_f": 1e-5, "k_m": 0.01, "w_max": 900.0, "rotors": [rotor]}
        )
    with pytest.raises(ValueError, match="vehicle.preset = octo"):
        dqmr.Vehicle.preset("octo")
    with pytest.raises(FileNotFoundError, match="/nonexistent/vehicle.toml"):
        dqmr.Vehicle.from_toml("/nonexistent/vehicle.toml")


def test_bad_states_and_inputs(tilted):
    x = dqmr.state_from_pose([0, 0, 1], [1, 0, 0, 0])
    with pytest.raises(ValueError, match=r"x\[0:4\] \(q_r\)"):
        dqmr.linearize(tilted, np.concatenate([[2.0, 0, 0, 0], x[4:]]))
    with pytest.raises(ValueError, match="x = .*finite"):
        dqmr.linearize(tilted, np.where(np.arange(14) == 9, np.nan, x))
    with pytest.raises(ValueError, match="expected 14 numbers"):
        dqmr.linearize(tilted, x[:10])
    with pytest.raises(ValueError, match="attitude_wxyz .*unit quaternion"):
        dqmr.state_from_pose([0, 0, 0], [1, 1, 0, 0])
    with pytest.raises(ValueError, match="mu = .*finite"):
        dqmr.linearizing_input(tilted, x, [0, 0, np.inf, 0, 0, 0])


def test_cli_vehicle_summary():
    out = subprocess.run([sys.executable, "-m", "dqmr.cli", "vehicle", "neo11"], capture_output=True, text=True, check=True)
    s = json.loads(out.stdout)
    assert s["rank"] == 6 and s["lateral_force_fraction_of_weight"] == pytest.approx(0.044, abs=0.005)
    bad = subprocess.run(
        [sys.executable, "-m", "dqmr.cli", "vehicle", "neo11", "--cant-deg", "10"], capture_output=True, text=True
    )
    assert bad.returncode == 2 and "vehicle.cant_deg" in bad.stderr
