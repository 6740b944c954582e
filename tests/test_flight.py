"""End-to-end flights through the Python API and the CLI."""

import csv
import subprocess
import sys

import numpy as np

import dqmr


def test_pose_hold_on_an_ideal_plant_follows_the_linear_design():
    # No motor lag, no rotor drag, limits out of reach (checked: never saturated; w_min = 0
    # still bounds thrust from below, so gains and offset are kept gentle): each channel obeys
    # ë + k_d ė + k_p e = 0; with k_d = 2√k_p from rest, e(t) = e0 (1 + √k_p t) exp(−√k_p t).
    v = dqmr.Vehicle.preset("neo11-tilted", tau_up=0.0, tau_down=0.0, drag=0.0, w_max=1e5)
    x0 = dqmr.state_from_pose([0.4, -0.2, 0.1], [1, 0, 0, 0])
    kp = 2.25
    log = dqmr.fly_pose_hold(v, x0, [0, 0, 0], [1, 0, 0, 0], kp=kp, kd=3.0, duration=3.0,
                             physics_dt=1e-4, physics_per_control=1)
    assert log["error"] is None and not log["saturated"].any()
    t = log["t"]
    y = np.concatenate([log["x"][:, 1:4], log["x"][:, 5:8]], axis=1)
    e0 = y[0]
    w = np.sqrt(kp)
    expected = e0[None, :] * ((1 + w * t) * np.exp(-w * t))[:, None]
    assert np.abs(y - expected).max() < 1e-4 * np.abs(e0).max()


def test_pose_hold_with_motors_and_limits_converges(tilted):
    x0 = dqmr.state_from_pose([0.5, -0.3, -0.2], [np.cos(0.26), 0, 0, np.sin(0.26)])
    log = dqmr.fly_pose_hold(tilted, x0, [0, 0, 0], [1, 0, 0, 0], duration=6.0)
    assert log["error"] is None
    assert np.linalg.norm(log["position"][-1]) < 2e-3
    _, w_max = tilted.speed_limits
    assert log["rotor_speeds"].max() <= w_max.max() + 1e-9
    # At the end it hovers: the rotors are back at the hover speeds.
    assert np.allclose(log["rotor_speeds"][-1], tilted.hover_speeds(), rtol=1e-3)


def test_demo_command_writes_its_log(tmp_path):
    out = tmp_path / "demo"
    subprocess.run([sys.executable, "-m", "dqmr.cli", "demo", "--out", str(out), "--duration", "2"], check=True,
                   capture_output=True)
    rows = list(csv.DictReader((out / "hover.csv").open()))
    assert len(rows) == 1000  # 2 s at the default 500 Hz control rate
    assert float(rows[0]["x_m"]) == 0.5
    assert (out / "hover.png").stat().st_size > 10_000
