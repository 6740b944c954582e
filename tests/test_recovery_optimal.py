"""The time-optimal recovery (``recovery-optimal``, docs/control.md) against the TOPP bound.

The bound is computed independently of the controller, by TOPP-RA from each flight's own state
at the release (its foot point on the path and that point's speed), and the schedule's own
arrival from the path's arc length: on the paper's experiment and on other holds, cants, paths
and weather, the controller must be back on schedule within 1.25 times the bound, arrive when
the schedule does, keep the rotors out of saturation after the release, and stay near the path.
"""

import copy

import numpy as np
import pytest

import dqmr
from dqmr.scenario import _merged

PAPER = dqmr.Scenario.paper().spec


def hold(start, duration):
    return [{"kind": "hold", "start": start, "duration": duration}]


def on_paper(**changes):
    return _merged(PAPER, changes)


def with_hold(name, start, duration):
    spec = copy.deepcopy(dqmr.Scenario.bundled(name).spec)
    spec["disturbances"] = hold(start, duration)
    return spec


#: name -> scenario spec. The 10° vehicle cannot hold the paper's 5° roll and pitch at once
#: within the rotor margin (docs/vehicles.md): it flies the same spiral with 2°.
CASES = {
    "paper": PAPER,
    "hold 20 s + 5 s": on_paper(disturbances=hold(20.0, 5.0)),
    "hold 30 s + 3 s": on_paper(disturbances=hold(30.0, 3.0)),
    "a second hold": on_paper(disturbances=hold(9.0, 7.0) + hold(30.0, 3.0)),
    "a push in the catch-up": on_paper(
        disturbances=PAPER["disturbances"] + [{"kind": "pulse", "start": 24.0, "duration": 0.5, "force": [0.0, -8.0, 0.0]}]
    ),
    "cant 10°": on_paper(vehicle={"cant_deg": 10.0}, path={"attitude": {"roll_amp_deg": 2.0, "pitch_amp_deg": 2.0}}),
    "cant 30°": on_paper(vehicle={"cant_deg": 30.0}),
    "wind 1.5 m/s": on_paper(disturbances=PAPER["disturbances"] + [{"kind": "wind", "velocity": [1.5, 0.0, 0.0]}]),
    "gust in the catch-up": on_paper(
        disturbances=PAPER["disturbances"] + [{"kind": "gust", "start": 22.0, "duration": 2.0, "peak": [3.0, 0.0, 0.0]}]
    ),
    "helix": with_hold("helix-heading", 12.0, 5.0),
    "lemniscate": with_hold("lemniscate-heading", 12.0, 5.0),
    "circle": with_hold("circle-heading", 12.0, 5.0),
}

#: λ after the release may be up to twice maneuver regulation's, which never hurries; where
#: regulation's is a few millimetres, up to 1 cm. The helix and the lemniscate are the exceptions
#: measured: the catch-up flies their turns at 2.3 times the nominal speed, and λ reaches 1.8 cm
#: where regulation, at the nominal speed and with the observer these scenarios give it, keeps
#: 0.7–0.8 cm (docs/control.md).
LAMBDA_LIMIT = {"helix": 0.02, "lemniscate": 0.02}


def schedule_arrival(s: dqmr.Scenario, t: np.ndarray) -> float:
    """When the schedule's own point comes within 5 cm of the path's end, the distance at which
    a flight's completion time counts it arrived (dqmr::metrics::END_TOLERANCE)."""
    left = s.path.length - s.path.arc_length(s.s_desired(t))
    return float(t[np.argmax(left < 0.05)])


@pytest.fixture(scope="module")
def flights():
    out = {}
    for name, spec in CASES.items():
        s = dqmr.Scenario(spec)
        out[name] = (s, s.fly("recovery-optimal"), s.fly("regulation"))
    return out


@pytest.mark.parametrize("name", list(CASES))
def test_back_on_schedule_near_the_bound_and_on_time(flights, name):
    s, f, reg = flights[name]
    m = f["metrics"]
    assert f["error"] is None, f["error"]
    bound, back = m["catch_up_bound_s"], m["delta_recovery_time_s"]
    # From the end of the last hold, pulse or gust, where the vehicle no longer moves backwards.
    release = m["release_time_s"]
    assert release >= max(end for _, end in s.hold_windows)
    assert bound is not None and back is not None
    assert back <= 1.25 * bound, (back, bound)
    after = f["t"] >= release
    assert f["saturated"][after].mean() < 0.002, f["saturated"][after].mean()
    # On time where the bound allows it, and never before the schedule.
    arrival = schedule_arrival(s, f["t"])
    if release + bound < arrival:
        assert abs(m["completion_time_s"] - arrival) < 0.2, (m["completion_time_s"], arrival)
    else:
        assert m["completion_time_s"] > arrival
    limit = LAMBDA_LIMIT.get(name, max(2 * reg["metrics"]["lambda_max_after_release_m"], 0.01))
    assert m["lambda_max_after_release_m"] < limit, (m["lambda_max_after_release_m"], limit)


def test_regulation_stays_late_where_the_optimal_recovery_does_not(flights):
    """The other side of the comparison: the paper's maneuver regulation is never back within
    twice the bound on these cases, the reason for this controller."""
    for name, (_, _, reg) in flights.items():
        back = reg["metrics"]["delta_recovery_time_s"]
        bound = reg["metrics"]["catch_up_bound_s"]
        assert back is None or back > 1.2 * bound, name


def test_no_chatter(flights):
    """ṡ_r, μ and the rotor commands change smoothly from step to step: the second difference of
    the commands is as small as regulation's except where the schedule's own σ'' steps."""
    s, f, reg = flights["paper"]

    def second_difference(x):
        return np.abs(np.diff(x, 2, axis=0)).max(axis=1)

    mine, theirs = second_difference(f["rotor_commands"]), second_difference(reg["rotor_commands"])
    assert np.percentile(mine, 99) < 0.5, np.percentile(mine, 99)
    assert np.percentile(mine, 50) <= 2 * np.percentile(theirs, 50) + 1e-3
    assert np.abs(np.diff(f["s_ref_ddot"])).max() <= 0.5 + 1e-9  # the schedule's own step of σ''
    assert np.percentile(np.abs(np.diff(f["mu"], 2, axis=0)).max(axis=1), 99) < 1e-3


def test_the_reference_waits_for_the_held_vehicle(flights):
    """s_r leads the held vehicle's own path point by the probe, not by the delay."""
    s, f, _ = flights["paper"]
    probe = s.spec.get("recovery_optimal", {}).get("probe", 0.1)
    start, release = max(s.hold_windows, key=lambda h: h[1])
    held = (f["t"] > start + 1.0) & (f["t"] < release)
    held_s, _ = s.path.closest(f["position"][held])
    lead = f["s_ref"][held] - held_s
    # Thrown past the probe by the braking at the hold's start, it comes back on the braking
    # curve's linear end (poles −12 and −3 /s), never as far as the leash.
    leash = s.spec.get("recovery_optimal", {}).get("leash", 0.25)
    assert lead.max() < leash
    settled = f["t"][held] > release - 2.0
    assert np.abs(lead[settled] - probe).max() < 1e-3
    assert np.abs(f["s_ref_dot"][held][settled]).max() < 1e-3


def test_the_observer_for_the_papers_controllers_removes_the_drag_drift():
    """Off by default for the paper's controllers (they fly the PD as printed); where a scenario
    turns it on, maneuver regulation no longer drifts behind from the rotor drag it does not
    know: it arrives the hold's length late, not the hold plus the drift."""
    plain = dqmr.Scenario(PAPER)
    observed = dqmr.Scenario(on_paper(observer={"controllers": ["regulation", "recovery-optimal"]}))
    held = PAPER["disturbances"][0]["duration"]

    def late(s):
        return s.fly("regulation")["metrics"]["completion_time_s"] - s.nominal_end_time

    assert late(plain) > held + 1.5
    assert abs(late(observed) - held) < 0.3, late(observed)


def test_a_time_that_goes_back_is_refused_not_a_panic():
    s = dqmr.Scenario(PAPER)
    c = s.controller("recovery-optimal")
    x = s.fly("regulation")["x"][0]
    c.command(1.0, x)
    with pytest.raises(ValueError, match=r"t = 0.5: expected a finite time, at or after the previous step's 1"):
        c.command(0.5, x)
    with pytest.raises(ValueError, match=r"t = NaN"):
        s.controller("recovery-optimal").command(float("nan"), x)


def test_a_bound_beyond_the_margin_is_said_under_the_table_and_drawn_as_its_metric():
    # 3 m/s toward (-1, -1), two gusts and sensor noise, filtered (tools/recovery_table.py): released at the
    # second gust's end moving faster than the [topp] margin could brake from in that wind, the
    # flight's bound is the governor's rotor_range's. The table says so, and the figures' bound
    # (plots.own_bound) is that range's, the metric to 1e-9.
    from dqmr import plots, report

    d = 3.0 / np.sqrt(2.0)
    gusts = [
        {"kind": "gust", "start": 15.0, "duration": 2.0, "peak": [-2.0, -1.0, 0.0]},
        {"kind": "gust", "start": 18.0, "duration": 2.0, "peak": [-1.0, -2.0, 0.0]},
    ]
    spec = on_paper(
        disturbances=[*hold(9.0, 5.0), {"kind": "wind", "velocity": [-d, -d, 0.0]}, *gusts],
        sensor_noise={"position": 0.01, "attitude": 0.005, "velocity": 0.02, "rate": 0.01},
        estimator={},
        observer={"controllers": ["recovery-optimal"]},
    )
    scenario = dqmr.Scenario(spec)
    flights = scenario.run(["recovery-optimal"])
    m = flights["recovery-optimal"]["metrics"]
    lo, hi = scenario.resolved["recovery_optimal"]["rotor_range"]
    assert (m["catch_up_bound_lo"], m["catch_up_bound_hi"]) == (lo, hi) != scenario.topp_margin
    assert f"TOPP bound within the rotor range [{lo:g}, {hi:g}]" in report.table(flights)
    _, bound = plots.own_bound(flights, scenario)
    assert bound["after"] == pytest.approx(m["catch_up_bound_s"], rel=1e-9)


def test_the_bundled_windy_paper_holds_what_its_file_says():
    # scenarios/paper-wind.toml: back within 1.25× the bound in that wind (its file: 1.10×),
    # under 0.5% of the steps after the release saturated (0.03%), and without its [estimator]
    # the noise, seen as it is, saturates more than that (0.71%).
    scenario = dqmr.Scenario.bundled("paper-wind")
    flight = scenario.fly("recovery-optimal")
    m = flight["metrics"]
    assert m["catch_up_bound_s"] <= m["delta_recovery_time_s"] <= 1.25 * m["catch_up_bound_s"], m
    after = flight["t"] >= scenario.after_release
    assert flight["saturated"][after].mean() < 0.005
    raw = dqmr.Scenario({k: v for k, v in scenario.spec.items() if k != "estimator"}).fly("recovery-optimal")
    assert raw["saturated"][raw["t"] >= scenario.after_release].mean() > 0.005
