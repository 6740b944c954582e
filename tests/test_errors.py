"""Which exception each failure raises (python/dqmr/errors.py, crates/dqmr-py/src/errors.rs):
ScenarioError for a bad value, InfeasibleError for what the vehicle cannot do, DivergedError for
a step that left the floats, all DqmrError and ValueError; FileNotFoundError for a missing file."""

from __future__ import annotations

import copy
import os
import pickle
import re

import numpy as np
import pytest

import dqmr
from dqmr import _core, errors

# A scenario that builds in well under a millisecond.
SPEC = {
    "vehicle": {"preset": "neo11-tilted", "cant_deg": 20.0},
    "path": {"shape": "circle", "radius": 1.0, "zeta": 0.5, "duration": 4.0},
    "duration": 0.05,
    "controllers": ["tracking"],
}


def spec(**changes) -> dict:
    out = copy.deepcopy(SPEC)
    out.update(changes)
    return out


def test_the_hierarchy():
    assert issubclass(dqmr.DqmrError, ValueError)
    for cls in (dqmr.ScenarioError, dqmr.InfeasibleError, dqmr.DivergedError):
        assert issubclass(cls, dqmr.DqmrError) and cls is not dqmr.DqmrError
    assert not issubclass(dqmr.ScenarioError, dqmr.InfeasibleError) and not issubclass(dqmr.InfeasibleError, dqmr.ScenarioError)
    # One class each, whichever way it is imported; named where pickle finds it (sweep workers
    # send their errors back through it).
    for name in ("DqmrError", "ScenarioError", "InfeasibleError", "DivergedError"):
        cls = getattr(dqmr, name)
        assert cls is getattr(_core, name) is getattr(errors, name)
        assert f"{cls.__module__}.{cls.__qualname__}" == f"dqmr.{name}"
        back = pickle.loads(pickle.dumps(cls("x = 1: expected 2")))
        assert type(back) is cls and str(back) == "x = 1: expected 2"


def test_a_bad_field_is_a_scenario_error_naming_it():
    with pytest.raises(dqmr.ScenarioError, match=r"^path\.radius = -1: expected a finite number > 0$") as err:
        dqmr.Scenario(spec(path={**SPEC["path"], "radius": -1.0}))
    assert isinstance(err.value, ValueError) and isinstance(err.value, dqmr.DqmrError)
    with pytest.raises(dqmr.ScenarioError, match=r"^vehicle\.mass = 0: expected a finite number > 0$"):
        dqmr.Vehicle.preset("neo11-tilted", mass=0.0)
    with pytest.raises(dqmr.ScenarioError, match="unknown field `durration`"):
        dqmr.Scenario(spec(durration=1.0))
    with pytest.raises(dqmr.ScenarioError, match="TOML parse error"):
        _core.Scenario.from_toml_str("duration = ")
    with pytest.raises(dqmr.ScenarioError, match="controllers = trackin: expected one of tracking, "):
        dqmr.Scenario(SPEC).fly("trackin")
    with pytest.raises(dqmr.ScenarioError, match=r"wrench: expected 6 numbers, got 2"):
        dqmr.Vehicle.preset("neo11-tilted").allocate([1.0, 2.0])
    # Array arguments, checked in Python (dqmr._arrays) or in the core: the same class.
    with pytest.raises(dqmr.ScenarioError, match=r"^t = \['a', 'b'\]: expected numbers"):
        dqmr.settling_time(["a", "b"], [1.0, 2.0], 0.1)
    with pytest.raises(dqmr.ScenarioError, match="expected a 1-D array of numbers"):
        _core.settling_time(["a", "b"], [1.0, 2.0], 0.1)


def test_a_bad_field_in_a_file_keeps_its_class_and_gets_its_line(tmp_path):
    f = tmp_path / "bad.toml"
    path = '[path]\nshape = "circle"\nradius = 1.0\nzeta = 0.5\nduration = 4.0\n'
    f.write_text(f'duration = 0.05\ncontrollers = ["tracking"]\n{path}[vehicle]\npreset = "neo11-tilted"\nmass = -2.0\n')
    with pytest.raises(
        dqmr.ScenarioError, match=rf"^{re.escape(str(f))}:10:1: vehicle\.mass = -2: expected a finite number > 0$"
    ):
        dqmr.Scenario.from_toml(f)
    f.write_text(f'duration = 0.05\ncontrollers = ["tracking"]\n{path}[vehicle]\npreset = "hex-coplanar"\n')
    with pytest.raises(dqmr.InfeasibleError, match=rf"^{re.escape(str(f))}: vehicle 'hex-coplanar' is not fully actuated"):
        dqmr.Scenario.from_toml(f)
    f.write_text("duration = \n")
    with pytest.raises(dqmr.ScenarioError, match=rf"^{re.escape(str(f))}: Invalid value \(at line 1, column 12\)$"):
        dqmr.Scenario.from_toml(f)


def test_python_side_scenario_errors(tmp_path):
    with pytest.raises(dqmr.ScenarioError, match="scenario = 'nosuch': expected one of paper, "):
        dqmr.Scenario.bundled("nosuch")
    (tmp_path / "a.toml").write_text('base = "b.toml"\n')
    (tmp_path / "b.toml").write_text('base = "a.toml"\n')
    with pytest.raises(dqmr.ScenarioError, match="base files form a cycle: a.toml -> b.toml -> a.toml"):
        dqmr.Scenario.from_toml(tmp_path / "a.toml")
    with pytest.raises(dqmr.ScenarioError, match="backend = 'gazebo'"):
        dqmr.Scenario(SPEC).fly("tracking", backend="gazebo")
    with pytest.raises(dqmr.ScenarioError, match="threads = 0"):
        dqmr.fly_many([dqmr.Scenario(SPEC)], "tracking", threads=0)


def test_a_vehicle_that_cannot_do_it_is_infeasible():
    coplanar = dqmr.Vehicle.preset("hex-coplanar")
    assert not coplanar.is_fully_actuated
    with pytest.raises(
        dqmr.InfeasibleError, match="vehicle 'hex-coplanar' is not fully actuated: allocation matrix rank 4 < 6"
    ) as err:
        dqmr.Scenario(spec(vehicle={"preset": "hex-coplanar"}))
    assert isinstance(err.value, ValueError) and not isinstance(err.value, dqmr.ScenarioError)
    weak = dqmr.Vehicle.preset("neo11-tilted", w_max=100.0)
    with pytest.raises(dqmr.InfeasibleError, match="vehicle 'neo11-tilted' cannot hover"):
        weak.hover_speeds()
    # What a flight would need of it, refused when the scenario is built.
    with pytest.raises(dqmr.InfeasibleError, match="the rotors cannot deliver any μ"):
        dqmr.Scenario(spec(vehicle={**SPEC["vehicle"], "w_max": 100.0}, controllers=["recovery"]))


def test_a_request_the_core_cannot_serve_is_infeasible(tilted):
    s = dqmr.Scenario(SPEC)
    with pytest.raises(dqmr.InfeasibleError, match="TOPP: no admissible profile"):
        s.time_optimal_profile(0.0, 0.0, 1.0, 50.0)
    half_turn = dqmr.state_from_pose([0.0, 0.0, 1.0], [0.0, 1.0, 0.0, 0.0])
    with pytest.raises(dqmr.InfeasibleError, match="singularity"):
        dqmr.linearize(tilted, half_turn)


def test_a_diverging_flight_reports_it_and_a_diverged_step_raises():
    # A push no vehicle survives: the flight stops with the reason, and raises nothing.
    kick = [{"kind": "pulse", "start": 0.02, "duration": 0.01, "force": [1e15, 0.0, 0.0]}]
    f = dqmr.Scenario(spec(disturbances=kick)).fly("tracking")
    assert f["error"] is not None and f["error"].startswith("flight crashed at t = 0.0220 s: flew out of the region"), f["error"]
    assert f["status"] == "crashed"
    # A plant of one's own whose state left the floats: the controller's step diverges.
    s = dqmr.Scenario(SPEC)
    c = s.controller("tracking")
    assert np.isfinite(c.command(0.0, dqmr.state_from_pose([1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]))["speeds"]).all()
    flung = dqmr.state_from_pose([1e308] * 3, [1.0, 0.0, 0.0, 0.0], None, [1e308] * 3)
    with pytest.raises(dqmr.DivergedError, match=r"not finite \(μ = ") as err:
        c.command(0.002, flung)
    assert isinstance(err.value, ValueError) and isinstance(err.value, dqmr.DqmrError)


def test_a_missing_file_is_file_not_found_naming_it(tmp_path):
    missing = tmp_path / "nosuch.toml"
    with pytest.raises(FileNotFoundError) as err:
        dqmr.Vehicle.from_toml(missing)
    assert err.value.filename == str(missing) and str(missing) in str(err.value)
    with pytest.raises(FileNotFoundError) as err:
        dqmr.Scenario.from_toml(missing)
    assert str(missing) in str(err.value)
    with pytest.raises(FileNotFoundError, match="no such file, nor a bundled scenario") as err:
        dqmr.Scenario.load(missing)
    assert err.value.filename == str(missing)
    # The vehicle, path, waypoints and base a scenario file names.
    f = tmp_path / "s.toml"
    for table in ('vehicle = "v.toml"', 'path = "p.toml"', 'base = "b.toml"'):
        f.write_text(f"{table}\nduration = 0.05\n")
        name = table.split('"')[1]
        with pytest.raises(FileNotFoundError, match="no such file") as err:
            dqmr.Scenario.from_toml(f)
        assert err.value.filename == str(tmp_path / name), table
    f.write_text('duration = 0.05\n[path]\nshape = "spline"\nwaypoints = "wp.csv"\n')
    with pytest.raises(FileNotFoundError) as err:
        dqmr.Scenario.from_toml(f)
    assert err.value.filename == str(tmp_path / "wp.csv")


def test_a_file_that_cannot_be_read_is_an_os_error(tmp_path):
    with pytest.raises(IsADirectoryError) as err:
        dqmr.Vehicle.from_toml(tmp_path)
    assert err.value.filename == str(tmp_path)
    binary = tmp_path / "v.toml"
    binary.write_bytes(b"mass = \xff\n")
    with pytest.raises(dqmr.ScenarioError, match=rf"^{re.escape(str(binary))}: not UTF-8 text"):
        dqmr.Vehicle.from_toml(binary)


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0, reason="root reads any file")
def test_an_unreadable_file_is_a_permission_error(tmp_path):
    f = tmp_path / "v.toml"
    f.write_text('preset = "neo11"\n')
    f.chmod(0)
    with pytest.raises(PermissionError) as err:
        dqmr.Vehicle.from_toml(f)
    assert err.value.filename == str(f)


def test_huge_finite_inputs_give_an_error_or_a_right_answer_not_inf():
    # Finite inputs whose squares leave the floats: refused naming them, never inf or NaN out.
    v = dqmr.Vehicle.preset("neo11-tilted")
    with pytest.raises(dqmr.DivergedError, match=r"wrench is not finite for speeds = \[1e200"):
        v.wrench(np.full(6, 1e200))
    spinning = dqmr.state_from_pose([0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1e300])
    with pytest.raises(dqmr.DivergedError, match=r"linearize: \(E, D\) is not finite for ω = \[0.0, 0.0, 1e300\]"):
        dqmr.linearize(v, spinning)
    tumbling = dqmr.state_from_pose([0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [1e300, 1e300, 0.0])
    with pytest.raises(dqmr.DivergedError, match=r"state_derivative: ẋ is not finite"):
        dqmr.state_derivative(v, tumbling, np.zeros(6))
    assert np.isfinite(dqmr.state_derivative(v, spinning, np.zeros(6))).all()  # about a principal axis: finite
    # A wrench far beyond the rotors is not attainable, however large (its miss was lost in
    # the rounding of its own size, and overflowed at 1e200 N), and its allocation saturates.
    hover = v.allocation_matrix() @ v.hover_speeds() ** 2
    for scale in (3.0, 1e10, 1e200, 1e300):
        assert not v.is_attainable(hover * scale), scale
        assert v.allocate(hover * scale)["saturated"], scale
    assert v.is_attainable(hover) and not v.allocate(hover)["saturated"]
