"""Underactuated airframes (issue 36, first part): the Crazyflie and X500 presets and the
coplanar hexarotor fly every bundled scenario with SE(3) tracking."""

import copy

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
