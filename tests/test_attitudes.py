"""Every attitude flies: paths whose heading turns round, which the paper's world-frame outputs
cannot fly (det E = 0 half a turn from the world frame), on both plants.

Each number is checked against an independent source: the heading error against the path's own
attitude at the reference time the controller used, λ against the paper's spiral flown by the
same controller, the re-anchoring's rotor commands against the same flight's step changes away
from it, and the MuJoCo flight against the native one.
"""

import importlib.util

import numpy as np
import pytest

import dqmr

ROUND = ["circle-heading", "helix-heading", "lemniscate-heading", "yaw-ramp"]
CONTROLLERS = ["tracking", "pid", "regulation", "recovery", "recovery-paper", "recovery-optimal"]


def heading_error_deg(s: dqmr.Scenario, f: dict) -> np.ndarray:
    """Angle between the vehicle's attitude and the path's at σ(τ), τ the reference time used."""
    timing = s.spec["timing"]
    law = dqmr.TimeLaw(timing["t0"], timing["ramp"], timing.get("speed", 1.0), s.path.duration)
    wanted = s.path.attitude(law.at(f["tau"])[:, 0])
    return np.degrees(2 * np.arccos(np.clip(np.abs(np.sum(f["attitude"] * wanted, axis=1)), 0, 1)))


def switches(f: dict) -> np.ndarray:
    """Rows at which the chart changed."""
    changed = np.any(np.diff(f["chart_attitude"], axis=0) != 0, axis=1) | np.any(np.diff(f["chart_origin"], axis=0) != 0, axis=1)
    return np.nonzero(changed)[0] + 1


@pytest.fixture(scope="module")
def spiral_lambda():
    """λ max of each controller on the paper's spiral (constant heading, no hold)."""
    spec = dict(dqmr.Scenario.paper().spec, disturbances=[])
    s = dqmr.Scenario(spec)
    return {c: s.fly(c)["lambda"].max() for c in CONTROLLERS}


@pytest.mark.parametrize("name", ROUND)
def test_round_headings_fly_with_every_controller(name, spiral_lambda):
    s = dqmr.Scenario.bundled(name)
    turned = 0.0
    for c in CONTROLLERS:
        f = s.fly(c)
        assert f["error"] is None, (c, f["error"])
        assert f["metrics"]["delta_final_m"] < 0.01, c  # every controller reaches the end of the path
        moving = f["t"] > s.t0 + 2.0
        # λ no worse than twice the spiral's (or 2 cm) and the heading within 2°: these scenarios give the
        # linearizing controllers the disturbance observer, which removes the rotor drag's yaw
        # torque against the turn (without it: a steady lag up to 14°, and through the lever arm
        # of vec q_d up to 8 cm of λ, docs/control.md).
        limit = max(2 * spiral_lambda[c], 0.02)  # the yaw ramp's 16 mm for every one: the motors' lag
        assert f["lambda"].max() < limit, (c, f["lambda"].max(), limit)
        assert heading_error_deg(s, f)[moving].max() < 2.0, c
        if c == "pid":
            assert len(switches(f)) == 0  # no outputs, no charts
            continue
        sw = switches(f)
        sw = sw[f["t"][sw] > s.t0 + 0.01]  # the first step of motion is a step of σ'' for every controller
        assert len(sw) >= 4, (c, len(sw))  # the heading turned past the world frame's singular point
        q = f["chart_attitude"][sw]
        turned = max(turned, np.degrees(2 * np.arccos(np.clip(np.abs(q @ q[0]), 0, 1))).max())
        if c == "recovery-paper":
            continue  # its ρ = k_rc |‖μ‖ − μ_max| reads ‖μ‖, which depends on the chart: τ_ref steps
        # No transient at a re-anchoring: the rotor commands change no more there than elsewhere.
        step = np.abs(np.diff(f["rotor_commands"], axis=0)).max(axis=1)
        near = np.zeros(len(step), bool)
        for k in sw:
            near[k - 1 : k + 2] = True
        assert step[near].max() <= 2.0 * np.percentile(step[~near], 99.9), (c, step[near].max(), np.percentile(step[~near], 99.9))
        assert np.all(np.isfinite(f["omega"])) and np.abs(np.diff(f["omega"], axis=0)).max() < 0.05
    assert turned > 80.0  # the charts met attitudes far apart


def test_the_spiral_with_the_heading_along_it_and_the_hold():
    """The paper's experiment with tangent heading: the held vehicle's heading falls 200° behind
    the schedule. Regulation and the recoveries wait for it; tracking asks for far more than the
    rotors give at the release, and with μ scaled to their reach (not the least squares that gave
    the thrust away and dropped the vehicle) it flies on as it does with constant heading."""
    s = dqmr.Scenario.bundled("spiral-heading")
    paper = dqmr.Scenario.paper()
    for c in CONTROLLERS:
        f, g = s.fly(c), paper.fly(c)
        assert f["error"] is None, c
        after = f["t"] > 16.0
        assert f["lambda"][after].max() < 2.5 * max(g["lambda"][after].max(), 0.02), c
        assert f["metrics"]["delta_final_m"] < 0.01, c


def test_constant_heading_paths_keep_the_world_chart():
    """The paper's spiral never comes near the singular point: its flights never re-anchor, so
    they are the paper's outputs exactly."""
    f = dqmr.Scenario.paper().fly("recovery")
    assert len(switches(f)) == 0
    assert np.all(f["chart_attitude"] == [1, 0, 0, 0]) and np.all(f["chart_origin"] == 0)


# Not imported here: MuJoCo picks its GL backend at import, which test_mujoco.py sets first.
@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("mujoco") is None, reason="MuJoCo (the mujoco extra) is not installed")
@pytest.mark.parametrize("name", ROUND + ["spiral-heading"])
def test_round_headings_agree_on_mujoco(name):
    s = dqmr.Scenario.bundled(name)
    for c in ["tracking", "regulation", "recovery-optimal"]:
        native, mj = s.fly(c), s.fly(c, backend="mujoco")
        assert mj["error"] is None, (c, mj["error"])
        n = min(len(native["t"]), len(mj["t"]))
        assert np.abs(native["position"][:n] - mj["position"][:n]).max() < 0.01, c
        if not s.hold_windows:  # held, the spiral's heading falls 200° behind its schedule
            assert heading_error_deg(s, mj)[mj["t"] > s.t0 + 2].max() < (15.0 if c.startswith("recovery") else 7.0), c
        assert len(switches(mj)) >= 4, c
