"""Controllers of one's own on dqmr's plant (Scenario.fly with an object): the built-in
controllers replayed through each of the three outputs (rotor speeds, a body wrench, μ) must fly
the built-in's flight; errors in the user's code stop the flight with its message, the log kept."""

from __future__ import annotations

import numpy as np
import pytest

import dqmr
from dqmr import report

SPEC = {
    "vehicle": {"preset": "neo11-tilted"},
    "path": {
        "shape": "spiral",
        "r": 1.0,
        "kappa": 0.05,
        "zeta": 0.5,
        "duration": 10.0,
        "attitude": {"roll_amp_deg": 5, "roll_freq": 0.8},
    },
    "timing": {"t0": 1.0},
    "disturbances": [{"kind": "hold", "start": 3.0, "duration": 1.5}, {"kind": "wind", "velocity": [0.5, 0.0, 0.0]}],
    "sensor_noise": {"position": 1e-4},
}


class Replay:
    """The built-in ``name`` through the Python interface, handing on one of its outputs."""

    def __init__(self, scenario, name: str, output: str):
        self.inner, self.output, self.name = scenario.controller(name), output, f"{name}-as-{output}"

    def command(self, t, x):
        c = self.inner.command(t, x)
        if self.output == "array":
            return c["speeds"]
        return {self.output: {"speeds": c["speeds"], "wrench": c["delivered"], "mu": c["mu"]}[self.output]}


@pytest.fixture(scope="module")
def scenario():
    return dqmr.Scenario(SPEC)


def _without_saturation(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k != "saturated_fraction"}


@pytest.mark.parametrize("output", ["array", "speeds"])
def test_a_builtin_replayed_through_its_rotor_speeds_flies_the_builtins_flight(scenario, output):
    own, builtin = scenario.fly(Replay(scenario, "regulation", output)), scenario.fly("regulation")
    assert own["error"] is None and own["controller"] == f"regulation-as-{output}"
    for key in ("position", "attitude", "rotor_commands", "lambda", "delta"):
        np.testing.assert_array_equal(own[key], builtin[key], err_msg=key)
    # Speeds within the limits are not clamped: "saturated" is the built-in allocation's own.
    assert not own["saturated"].any() and builtin["saturated"].any()
    assert _without_saturation(own["metrics"]) == _without_saturation(builtin["metrics"])


def test_a_builtin_replayed_through_its_delivered_wrench_flies_the_builtins_flight(scenario):
    # A w² = f has one solution w² on the hexarotor (A is 6 × 6 and invertible): allocating the
    # wrench the built-in's speeds deliver gives those speeds back, to rounding. The rounding is
    # in w², relative to the largest (the allocation's unknowns): a rotor near rest amplifies it
    # in w = √w² (1e-7 rad/s at 0.08 rad/s).
    own, builtin = scenario.fly(Replay(scenario, "regulation", "wrench")), scenario.fly("regulation")
    squared = builtin["rotor_commands"] ** 2
    np.testing.assert_allclose(own["rotor_commands"] ** 2, squared, rtol=1e-9, atol=1e-12 * squared.max())
    np.testing.assert_allclose(own["position"], builtin["position"], rtol=0, atol=1e-7)
    assert own["metrics"]["delta_max_m"] == pytest.approx(builtin["metrics"]["delta_max_m"], abs=1e-6)


def test_a_builtin_replayed_through_mu_flies_the_builtins_flight(scenario):
    # Tracking reads μ in the world frame's outputs here (its chart does not move on this path).
    # It reports the μ it applied, scaled down where the rotors could not deliver its law's: the
    # same μ through dqmr's linearization and allocation gives the same speeds, to rounding.
    own, builtin = scenario.fly(Replay(scenario, "tracking", "mu")), scenario.fly("tracking")
    assert np.abs(builtin["chart_origin"]).max() == 0.0 and builtin["saturated"].any()
    np.testing.assert_allclose(own["rotor_commands"], builtin["rotor_commands"], rtol=1e-9, atol=1e-7)
    np.testing.assert_allclose(own["position"], builtin["position"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(own["mu"], builtin["mu"], rtol=1e-9, atol=1e-9)
    assert own["metrics"]["lambda_max_m"] == pytest.approx(builtin["metrics"]["lambda_max_m"], abs=1e-7)


def test_speeds_are_clamped_to_the_rotor_limits_and_reported_saturated(scenario):
    w_min, w_max = scenario.vehicle.speed_limits

    class Full:
        def command(self, t, x):
            return np.full(scenario.vehicle.n_rotors, 2 * w_max.max())

    f = scenario.fly(Full())
    np.testing.assert_array_equal(f["rotor_commands"], np.broadcast_to(w_max, f["rotor_commands"].shape))
    assert f["saturated"].all() and f["error"].startswith("flight crashed") and f["status"] == "crashed"
    # The wrench asked for is that of the speeds given; the one delivered, of the clamped ones.
    np.testing.assert_allclose(f["wrench_requested"][0], scenario.vehicle.wrench(np.full(6, 2 * w_max.max())), rtol=1e-12)
    np.testing.assert_allclose(f["wrench_delivered"][0], scenario.vehicle.wrench(w_max), rtol=1e-12)


def test_an_exception_or_a_wrong_output_stops_the_flight_with_why_and_keeps_the_log(scenario):
    hover = scenario.vehicle.hover_speeds()

    class Bug:
        def command(self, t, x):
            if t >= 1.0:
                raise RuntimeError("my bug")
            return hover

    f = scenario.fly(Bug())
    assert "RuntimeError: my bug" in f["error"] and f["t"][-1] == pytest.approx(1.0 - scenario.control_dt)
    assert len(f["t"]) == round(1.0 / scenario.control_dt)
    for output, expected in [
        ({"wrench": [0.0, 0.0]}, "command\\(t, x\\)\\['wrench'\\]: expected 6 numbers, got 2"),
        ({"speed": hover}, "expected one key, 'speeds', 'wrench', 'thrust_rates', 'mu'"),
        ({1: hover}, r"dict with keys \[1\]: expected one key, 'speeds', 'wrench', 'thrust_rates', 'mu'"),
        ("fast", "command\\(t, x\\)\\['speeds'\\]: expected a 1-D array of numbers"),
        ({"speeds": [np.nan] * 6}, "speeds\\[0\\] = NaN: expected a finite rotor speed"),
    ]:

        class Wrong:
            def command(self, t, x, out=output):
                return out

        f = scenario.fly(Wrong())
        assert f["error"] is not None and len(f["t"]) == 0
        assert __import__("re").search(expected, f["error"]), f["error"]


def test_an_array_of_any_layout_is_read_and_a_name_must_be_a_str(scenario):
    # A column of a 2-D array (a strided view) is the same command as the contiguous copy.
    hover = scenario.vehicle.hover_speeds()
    block = np.zeros((hover.size, 3))
    block[:, 1] = hover

    class Column:
        def command(self, t, x):
            return block[:, 1]

    class Copy:
        def command(self, t, x):
            return np.ascontiguousarray(block[:, 1])

    strided, contiguous = scenario.fly(Column()), scenario.fly(Copy())
    assert strided["error"] is None and not block[:, 1].flags["C_CONTIGUOUS"]
    np.testing.assert_array_equal(strided["position"], contiguous["position"])

    class Named:
        name = 5

        def command(self, t, x):
            return hover

    with pytest.raises(dqmr.ScenarioError, match=r"name = 5: expected a str"):
        scenario.run([Named()])
    with pytest.raises(dqmr.ScenarioError, match=r"name = 5: expected a str"):
        scenario.fly(Named())


def test_own_controllers_fly_beside_the_builtins_in_one_table(scenario):
    hover = scenario.vehicle.hover_speeds()

    class Still:
        name = "still"

        def command(self, t, x):
            return hover

    flights = scenario.run(["tracking", Still()])
    assert list(flights) == ["tracking", "still"]
    assert [line.split()[0] for line in report.table(flights).splitlines() if line.startswith(("tracking", "still"))] == [
        "tracking",
        "still",
    ]
    with pytest.raises(ValueError, match="'still' twice"):
        scenario.run([Still(), Still()])
    with pytest.raises(ValueError, match="expected a controller name or an object with command"):
        scenario.run([42])
    with pytest.raises(ValueError, match="expected a controller name"):
        scenario.fly(object())


def test_metrics_from_arrays_are_the_flights_own(scenario):
    # The log of a flight, handed back as plain arrays, gives every metric the flight reported.
    for name in ("regulation", "tracking"):
        f = scenario.fly(name)
        m = dqmr.flight_metrics(
            scenario, f["t"], f["position"], f["velocity"], f["rotor_speeds"], f["saturated"], attitudes=f["attitude"]
        )
        # Positions and velocities go through the attitude into the dual-quaternion state and
        # back: to the last bits.
        for key, value in f["metrics"].items():
            assert m["metrics"][key] == (value if value is None else pytest.approx(value, rel=1e-12, abs=1e-15)), (name, key)
        np.testing.assert_allclose(m["lambda"], f["lambda"], rtol=1e-12, atol=1e-15)
        np.testing.assert_array_equal(m["s_desired"], f["s_desired"])
    # Positions alone: the path metrics stand, what needs the rest is absent or zero.
    alone = dqmr.flight_metrics(scenario, f["t"], f["position"])["metrics"]
    assert alone["delta_max_m"] == f["metrics"]["delta_max_m"] and alone["completion_time_s"] == f["metrics"]["completion_time_s"]
    assert alone["catch_up_bound_s"] is None and alone["mean_total_thrust_n"] == 0.0 and alone["saturated_fraction"] == 0.0
    assert alone["attitude_error_max_deg"] is None and alone["attitude_error_rms_deg"] is None
    with pytest.raises(ValueError, match="positions: expected 3 rows, one per time, got 2"):
        dqmr.flight_metrics(scenario, [0.0, 0.1, 0.2], [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match=r"t\[1\] = 0: expected times in order"):
        dqmr.flight_metrics(scenario, [0.1, 0.0], [[1.0, 0.0, 0.0]] * 2)
    with pytest.raises(ValueError, match="rotor_speeds: expected 6 columns"):
        dqmr.flight_metrics(scenario, [0.0], [[1.0, 0.0, 0.0]], rotor_speeds=[[1.0, 2.0]])


class Interrupted:
    """Hovers, then is stopped by Ctrl-C at t = 0.5 s."""

    name = "interrupted"

    def __init__(self, scenario):
        self.hover = scenario.vehicle.hover_speeds()

    def command(self, t, x):
        if t >= 0.5:
            raise KeyboardInterrupt
        return self.hover


def test_ctrl_c_in_a_controller_of_ones_own_stops_the_flight_and_the_run():
    s = dqmr.Scenario({**dqmr.Scenario.paper().spec, "duration": 2.0, "disturbances": []})
    with pytest.raises(KeyboardInterrupt):
        s.fly(Interrupted(s))
    flown = []
    with pytest.raises(KeyboardInterrupt):
        s.run([Interrupted(s), "tracking"], progress=lambda name, i, n, seconds: flown.append((name, seconds)))
    # The run stops at the interrupted flight: tracking never starts.
    assert [name for name, _ in flown] == ["interrupted"]


def test_a_flight_that_stands_still_behind_its_schedule_is_stalled(scenario):
    # μ = 0 keeps the vehicle at rest where it starts (no wind here, no noise): from the release
    # of the hold to the end it stands behind a schedule that moves on, and never arrives. No
    # error says so; its status does.
    spec = {k: v for k, v in SPEC.items() if k != "sensor_noise"}
    s = dqmr.Scenario({**spec, "disturbances": SPEC["disturbances"][:1]})

    class Still:
        def command(self, t, x):
            return {"mu": np.zeros(6)}

    f = s.fly(Still())
    m = f["metrics"]
    assert f["error"] is None and m["completion_time_s"] is None
    np.testing.assert_allclose(f["position"], np.broadcast_to(f["position"][0], f["position"].shape), atol=1e-9)
    assert m["stalled_s"] == pytest.approx(s.duration - m["release_time_s"], abs=2 * s.control_dt)
    assert m["stalled_s"] > dqmr.STALL_S and f["status"] == "stalled"
    tracking = s.fly("tracking")
    assert tracking["metrics"]["completion_time_s"] is not None and tracking["status"] == "ok"
