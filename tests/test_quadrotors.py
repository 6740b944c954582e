"""Underactuated airframes (issue 36, first part): the Crazyflie preset and the coplanar
hexarotor fly every bundled scenario with SE(3) tracking."""

import copy

import pytest

import dqmr

BUNDLED = ["paper", "circle-heading", "helix-heading", "lemniscate-heading", "spiral-heading", "yaw-ramp"]


@pytest.mark.parametrize("name", BUNDLED)
def test_a_quadrotor_and_a_coplanar_hexarotor_fly_every_bundled_scenario_alike(name):
    # Each flies it to the end without stopping. The gains are per unit of mass and inertia, so
    # where neither saturates (every scenario without a hold) the 30 g quadrotor and the 3.4 kg
    # hexarotor keep to the path alike: λ max within 0.5 mm.
    flights = {}
    for vehicle in ("crazyflie", "hex-coplanar"):
        spec = copy.deepcopy(dqmr.Scenario.bundled(name).resolved)
        spec.update(vehicle={"preset": vehicle}, controllers=["se3"], observer={"controllers": []})
        f = dqmr.Scenario(spec).fly("se3")
        assert f["status"] == "ok" and f["metrics"]["completion_time_s"] is not None, (name, vehicle, f["error"])
        flights[vehicle] = f["metrics"]
    quad, hexa = flights["crazyflie"], flights["hex-coplanar"]
    if hexa["saturated_fraction"] == 0:
        assert abs(quad["lambda_max_m"] - hexa["lambda_max_m"]) < 5e-4, (quad["lambda_max_m"], hexa["lambda_max_m"])
    assert quad["lambda_max_m"] < 0.6
