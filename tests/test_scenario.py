"""Scenarios and the CLI end to end, from Python."""

import copy
import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import PIL.Image
import pytest

import dqmr
from dqmr import report


@pytest.fixture(scope="module")
def paper():
    return dqmr.Scenario.paper()


def variant(scenario, **changes):
    spec = copy.deepcopy(scenario.spec)
    for key, value in changes.items():
        table, _, field = key.partition("__")
        if field:
            spec.setdefault(table, {})[field] = value
        else:
            spec[table] = value
    return dqmr.Scenario(spec)


def test_ideal_plant_follows_the_linear_design(paper):
    # Hover only (the motion starts after the flight), from 0.3 m off, on an ideal plant: each
    # output error must be e0 (1 + 2t) exp(-2t) for k_p = k_d = 4 (critically damped).
    s = variant(
        paper,
        controllers=["tracking"],
        duration=4.0,
        start_offset=[0.3, -0.2, 0.1],
        disturbances=[],
        timing={"t0": 100.0, "ramp": 2.0},
        rates={"physics_hz": 10000.0, "control_hz": 10000.0},
        vehicle__drag=0.0,
        vehicle__tau_up=0.0,
        vehicle__tau_down=0.0,
    )
    f = s.fly("tracking")
    assert f["error"] is None and not f["saturated"].any()
    z = np.array([dqmr.z_coordinates(x) for x in f["x"]])
    y_d = s.path.output_derivatives(0.0)[0]
    e = z[:, :6] - y_d
    t = f["t"]
    expected = e[0] * ((1 + 2 * t) * np.exp(-2 * t))[:, None]
    assert np.abs(e - expected).max() < 1e-4 * np.abs(e[0]).max()


def test_flight_log_shapes_and_metrics(paper):
    f = paper.fly("regulation")
    n = len(f["t"])
    assert n == 30_000 and f["error"] is None
    for key, shape in [
        ("position", (n, 3)),
        ("attitude", (n, 4)),
        ("x", (n, 14)),
        ("mu", (n, 6)),
        ("rotor_speeds", (n, 6)),
        ("wrench_requested", (n, 6)),
    ]:
        assert f[key].shape == shape, key
    # λ (34) and Δ (35) rebuilt from their definitions: the distance to α(s⊥), and the arc
    # length between s⊥ and the schedule by the spiral's closed form (r = 1, κ = 0.05, ζ = 0.5).
    lam = np.linalg.norm(f["position"] - paper.path.position(f["s_closest"]), axis=1)
    assert np.allclose(lam, f["lambda"], atol=1e-12)
    r, k, z = 1.0, 0.05, 0.5

    def arc(s):
        u = z * (1 + k * s)
        q = np.sqrt(u * u + k * k)
        F = 0.5 * (u * q + k * k * np.log(u + q))
        q0 = np.sqrt(z * z + k * k)
        return r / (z * k) * (F - 0.5 * (z * q0 + k * k * np.log(z + q0)))

    assert np.allclose(arc(f["s_desired"]) - arc(f["s_closest"]), f["delta"], atol=1e-9)
    # The foot point is a stationary point of the distance: (α(s⊥) − p)·α'(s⊥) = 0.
    jets = paper.path.position_derivatives(f["s_closest"])
    inner = (f["s_closest"] > 0) & (f["s_closest"] < paper.path.duration)
    assert np.abs(np.sum((jets[:, 0] - f["position"]) * jets[:, 1], axis=1)[inner]).max() < 1e-9
    # Held: pose frozen, and the schedule runs on.
    held = f["held"]
    assert held.sum() == 3500 and np.ptp(f["position"][held], axis=0).max() == 0.0
    m = f["metrics"]
    assert m["completion_time_s"] > paper.nominal_end_time + 7.0
    assert m["lambda_max_after_release_m"] == pytest.approx(f["lambda"][f["t"] >= 16.0].max())


def test_same_seed_same_flight(paper):
    windy = [
        {"kind": "hold", "start": 9.0, "duration": 7.0},
        {"kind": "turbulence", "sigma": 0.5, "length": 10.0, "airspeed": 2.0},
    ]
    a = variant(paper, disturbances=windy, controllers=["recovery"], duration=20.0).fly("recovery")
    b = variant(paper, disturbances=windy, controllers=["recovery"], duration=20.0).fly("recovery")
    c = variant(paper, disturbances=windy, controllers=["recovery"], duration=20.0, seed=2).fly("recovery")
    assert np.array_equal(a["position"], b["position"])
    assert not np.array_equal(a["position"], c["position"])


def test_diverging_flight_stops_with_its_reason_and_keeps_the_log(paper):
    # A push no plant survives: thrown hundreds of kilometres in the first step of the pulse,
    # the flight stops at the next control step, where the state is out of the limits; with
    # no limits the state leaves the floats a step later.
    kick = paper.spec["disturbances"] + [{"kind": "pulse", "start": 6.0, "duration": 0.3, "force": [1e15, 0, 0]}]
    f = variant(paper, disturbances=kick, controllers=["tracking"]).fly("tracking")
    assert "crashed at t = 6.0020 s" in f["error"] and f["status"] == "crashed", f["error"]
    assert len(f["t"]) == 3001 and f["t"][-1] == pytest.approx(6.0)
    assert f["metrics"]["error"] == f["error"]
    g = variant(
        paper, disturbances=kick, controllers=["tracking"], limits={"ground": False, "max_distance": 1e300, "max_tilt_deg": 180.0}
    ).fly("tracking")
    assert "diverged at t = 6.0040 s" in g["error"] and "not finite" in g["error"] and g["status"] == "diverged"
    assert len(g["t"]) == 3002 and g["t"][-1] == pytest.approx(6.002)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"controllers": ["tracking", "lqr"]}, "controllers = lqr"),
        ({"vehicle": {"preset": "hex-coplanar"}}, "not fully actuated"),
        ({"gains": {"kp": 4.0, "kd": -1.0}}, r"gains.kd\[0\] = -1"),
        ({"recovery": {"k_rc": 1.0, "mu_max": 0.0}}, "recovery.mu_max = 0"),
        ({"disturbances": [{"kind": "hold", "start": 55.0, "duration": 7.0}]}, r"disturbances\[0\].duration = 7"),
        ({"disturbances": [{"kind": "hold", "start": 70.0, "duration": 1.0}]}, r"disturbances\[0\].start = 70"),
        ({"rates": {"physics_hz": 1000.0, "control_hz": 300.0}}, "rates.control_hz = 300"),
        ({"timing": {"t0": 5.0, "ramp": 2.0, "speed": -1.0}}, "timing.speed = -1"),
        ({"vehicle__mass": -3.0}, "vehicle.mass = -3"),
        ({"duration": float("nan")}, "duration = NaN"),
        ({"pid": {"position": [4.0, 50.0, 4.0]}}, r"pid.position.ki = 50"),
        ({"colour": "red"}, "unknown field `colour`"),
        ({"recovery_optimal": {"brake": 2.0}}, r"recovery_optimal.brake = 2"),
        ({"recovery_optimal": {"rotor_range": [0.5, 0.2]}}, r"recovery_optimal.rotor_range = \[0.5, 0.2\]"),
        ({"allocation": {"rotor_range": [0.0, 1.5]}}, r"allocation.rotor_range = \[0, 1.5\]: expected fractions"),
        ({"observer": {"controllers": ["pid"]}}, "observer.controllers = pid"),
        ({"observer": {"bandwidth": 0.0}}, "observer.bandwidth = 0"),
        ({"rates": [1000.0, 500.0, 7]}, r"rates = \[1000.0, 500.0, 7\]: expected a table \[rates\]"),
        ({"gains": [1, 2, 3]}, r"gains = \[1, 2, 3\]: expected a table \[gains\]"),
        ({"path__attitude": [5.0, 0.8]}, r"path.attitude = \[5.0, 0.8\]: expected a table \[path.attitude\]"),
        ({"vehicle__cant_deg": 5.0}, r"recovery-optimal: at s = .* no speed lets the vehicle go on"),
        # What a flight may cost, refused before it flies (docs/scenarios.md).
        ({"duration": 1e9}, r"duration = 1000000000: expected at most 4000 s at physics_hz = 1000 and control_hz = 500"),
        (
            {"rates": {"physics_hz": 1e9, "control_hz": 500.0}},
            r"duration = 60: expected at most 0.2 s at physics_hz = 1000000000",
        ),
        (
            {"vehicle": {"preset": "neo11-tilted", "k_f": 1e200, "arm_length": 1e200}},
            r"vehicle.rotors\[0\].k_f = 1e200: expected a rotor whose largest wrench",
        ),
        ({"gains": {"kp": "4", "kd": 4.0}}, r"invalid type: string \"4\", expected a gain \(a number\) or 6 gains"),
        ({"gains": {"kp": [1.0, 2.0], "kd": 4.0}}, r"invalid length 2, expected 6 gains"),
        (
            {"disturbances": [{"kind": "hold", "start": 9.0, "duration": 7.0}, {"kind": "gust", "start": 1.0}]},
            r"disturbances\[1\]: missing field `duration`",
        ),
    ],
)
def test_bad_scenarios_name_the_field(paper, changes, message):
    with pytest.raises(ValueError, match=message):
        variant(paper, **changes)


def test_turbulence_of_a_long_time_scale_starts_at_once(paper):
    # length / airspeed = 10⁵ s: the stationary state by a Lyapunov solve (the series it replaced
    # needed 10⁸ terms and never returned); its statistics are tested in the core.
    s = variant(paper, duration=1.0, disturbances=[{"kind": "turbulence", "sigma": 1.0, "length": 1000.0, "airspeed": 0.01}])
    f = s.fly("tracking")
    assert f["error"] is None and np.isfinite(f["metrics"]["lambda_max_m"])


@pytest.mark.slow
def test_cli_paper_writes_metrics_logs_and_figures(tmp_path):
    out = tmp_path / "paper"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "dqmr.cli",
            "paper",
            "--out",
            str(out),
            "--controllers",
            "tracking",
            "regulation",
            "--figure-size",
            "column",
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    assert "λ max after release" in run.stdout and "[2/2] flying regulation" in run.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    for name in ["tracking", "regulation"]:
        m = metrics[name]
        for key in [
            "lambda_max_after_release_m",
            "lambda_rms_m",
            "delta_final_m",
            "delta_max_m",
            "completion_time_s",
            "saturated_fraction",
        ]:
            assert key in m
    logs = dqmr.logs.read(out / "flights.parquet")
    assert list(logs) == ["tracking", "regulation"]
    rows = np.r_[0:30_000:5, 29_999]  # 100 Hz of the 500 Hz control steps, and the last
    for name, log in logs.items():
        assert len(log["t_s"]) == 6001 and log["t_s"][-1] == pytest.approx(59.998)
        flown = dqmr.Scenario.paper().fly(name)  # the log is the flight's, column by column
        np.testing.assert_array_equal(log["p_world_y_m"], flown["position"][rows, 1])
        np.testing.assert_array_equal(log["lambda_m"], flown["lambda"][rows])
    manifest = json.loads((out / "manifest.json").read_text())
    assert sorted(manifest["files"]) == sorted(p.name for p in out.iterdir() if p.name != "manifest.json")
    assert metrics["tracking"]["lambda_max_after_release_m"] > 10 * metrics["regulation"]["lambda_max_after_release_m"]
    # Provenance: the code and the scenario that made the numbers. Flying the recorded scenario
    # again gives the same numbers (it is the whole scenario, not a name).
    origin = metrics["_provenance"]
    assert origin["dqmr"] == dqmr.provenance.version() and origin["build"] == dqmr.provenance.build()
    assert origin["seed"] == 1 and origin["plant"] == {"tracking": {"backend": "native"}, "regulation": {"backend": "native"}}
    assert dqmr.Scenario(origin["scenario"]).fly("regulation")["metrics"] == pytest.approx(metrics["regulation"], nan_ok=True)
    for fig in ["fig2_paths", "fig3_metrics", "rotor_speeds"]:
        assert (out / f"{fig}.png").stat().st_size > 20_000 and (out / f"{fig}.pdf").exists()
        # A column wide: 3.5 in at 160 dpi, and 252 pt in the PDF.
        with PIL.Image.open(out / f"{fig}.png") as png:
            assert png.width == 560
        box = re.search(rb"/MediaBox \[\s*0 0 ([\d.]+) ([\d.]+)", (out / f"{fig}.pdf").read_bytes())
        assert float(box.group(1)) == pytest.approx(252.0)


def test_cli_run_reports_bad_files(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("duration = 10\n")
    run = subprocess.run(
        [sys.executable, "-m", "dqmr.cli", "run", str(bad), "--out", str(tmp_path / "o")], capture_output=True, text=True
    )
    assert run.returncode == 2 and "missing field" in run.stderr


@pytest.mark.slow
def test_cli_bench_prints_a_row_per_controller(tmp_path):
    # Structure only, one sample each of a 20 s cut of the paper (its hold and release): timing belongs to `make bench`,
    # not to the test suite.
    (tmp_path / "short.toml").write_text('base = "paper"\nduration = 20.0\n')
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "dqmr.cli",
            "bench",
            "--scenario",
            str(tmp_path / "short.toml"),
            "--controllers",
            "tracking",
            "recovery",
            "--samples",
            "1",
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    rows = [line.split() for line in run.stdout.splitlines() if line.split()[:1] in (["tracking"], ["recovery"])]
    assert [r[0] for r in rows] == ["tracking", "recovery"]
    for r in rows:
        step_us, ratio, factor = float(r[1]), float(r[3]), float(r[6].rstrip("×"))
        assert step_us > 0 and ratio > 0 and factor > 0
    assert "baseline: bare RK4 step" in run.stdout
    if importlib.util.find_spec("rotorpy") is not None:
        assert re.search(r"RotorPy standard example at the same 500 Hz control rate: [0-9.]+× real time", run.stdout), run.stdout
    # With MuJoCo installed, the closed-loop step on both plants, timed in the same run.
    if importlib.util.find_spec("mujoco") is not None:
        words = [line.split() for line in run.stdout.splitlines()]
        native = next(float(w[1]) for w in words if w[:1] == ["native"])
        for integrator in ("RK4", "Euler"):
            w = next(w for w in words if w[:2] == ["MuJoCo", integrator])
            us, ratio = float(w[2]), float(w[4].rstrip("×"))
            # Printed to 0.01 µs and 0.01×: the ratio of the printed times within their rounding.
            slack = us / native * (0.005 / native + 0.005 / us) + 0.005
            assert us > 0 and ratio == pytest.approx(us / native, abs=slack)


def test_a_scenario_file_can_extend_another(tmp_path):
    # base = NAME: tables merge key by key, lists replace; a file next to it works as a base too.
    (tmp_path / "mine.toml").write_text(
        'base = "paper"\nduration = 20.0\n[vehicle]\ncant_deg = 25.0\n'
        '[[disturbances]]\nkind = "hold"\nstart = 10.0\nduration = 2.0\n'
    )
    (tmp_path / "child.toml").write_text('base = "mine.toml"\nname = "child"\n')
    paper = dqmr.Scenario.paper().spec
    s = dqmr.Scenario.from_toml(tmp_path / "child.toml")
    assert s.name == "child" and s.duration == 20.0 and s.hold_windows == [(10.0, 12.0)]
    assert s.spec["vehicle"] == {**paper["vehicle"], "cant_deg": 25.0}
    assert s.spec["path"] == paper["path"] and "base" not in s.spec
    rotors = dqmr.Scenario.bundled("paper-rotors").spec
    assert rotors["vehicle"]["inertia"] == "rotors" and rotors["gains"] == paper["gains"]
    # A table of another kind replaces the base's instead of merging into it: a circle keeps none
    # of the spiral's keys, while a [path] of the same shape merges.
    (tmp_path / "circle.toml").write_text('base = "paper"\n[path]\nshape = "circle"\nradius = 2.0\nzeta = 0.3\nduration = 20.0\n')
    assert dqmr.Scenario.from_toml(tmp_path / "circle.toml").spec["path"] == {
        "shape": "circle",
        "radius": 2.0,
        "zeta": 0.3,
        "duration": 20.0,
    }
    (tmp_path / "spiral.toml").write_text('base = "paper"\n[path]\nshape = "spiral"\nr = 1.5\n')
    assert dqmr.Scenario.from_toml(tmp_path / "spiral.toml").spec["path"] == {**paper["path"], "r": 1.5}
    (tmp_path / "bad.toml").write_text('base = "nope.toml"\n')
    with pytest.raises(FileNotFoundError, match="base = 'nope.toml': no such file, nor a bundled scenario") as err:
        dqmr.Scenario.from_toml(tmp_path / "bad.toml")
    assert err.value.filename == str(tmp_path / "nope.toml")


def test_the_controller_stepped_from_python_is_the_one_the_simulator_flies():
    # Replaying a native flight's logged states through Scenario.controller in time order gives
    # the commands, τ* and ρ the simulator logged (the controller keeps its warm start and lag).
    s = dqmr.Scenario.paper()
    f = s.fly("recovery")
    c = s.controller("recovery")
    rows = range(0, 9000)  # through the hold (from 9 s) and into the release
    for i in rows:
        cmd = c.command(f["t"][i], f["x"][i])
        assert np.array_equal(cmd["speeds"], f["rotor_commands"][i]), i
        assert np.array_equal([cmd["tau_star"], cmd["rho"]], [f["tau_star"][i], f["rho"][i]], equal_nan=True), i
    with pytest.raises(ValueError, match="x"):
        c.command(20.0, np.zeros(13))


def test_crashes_stop_the_flight_with_their_reason(paper):
    """A vehicle that falls, flips or flies away stops there, its log kept, the reason in
    ``error``: ten times the gravity it was built for, and a torque kick that flips it."""
    heavy = variant(paper, gravity=98.1, controllers=["tracking"], duration=20.0, disturbances=[]).fly("tracking")
    assert heavy["error"] is not None and "hit the ground" in heavy["error"], heavy["error"]
    assert heavy["position"][:, 2].min() > -3.0 and len(heavy["t"]) > 0
    kick = [{"kind": "pulse", "start": 6.0, "duration": 0.3, "torque": [30.0, 0.0, 0.0]}]
    flipped = variant(paper, disturbances=kick, controllers=["tracking"], duration=20.0).fly("tracking")
    assert flipped["error"] is not None and "crashed" in flipped["error"], flipped["error"]
    assert flipped["metrics"]["error"] == flipped["error"]
    # Off: no ground, a wide region; the same heavy flight then falls through.
    free = variant(
        paper,
        gravity=98.1,
        controllers=["tracking"],
        duration=5.0,
        disturbances=[],
        limits={"ground": False, "max_distance": 1e4},
    ).fly("tracking")
    assert free["error"] is None and free["position"][:, 2].min() < -50.0
    with pytest.raises(ValueError, match=r"start_offset = \[1e\+?200, 0(\.0)?, 0(\.0)?\].*within the \[limits\]"):
        variant(paper, start_offset=[1e200, 0.0, 0.0])


def test_inputs_that_used_to_panic_give_errors_or_fly(paper):
    # A recovery controller the file does not list flies with the default μ_max.
    spec = copy.deepcopy(paper.spec)
    spec["controllers"] = ["tracking"]
    f = dqmr.Scenario(spec).fly("recovery")
    assert f["error"] is None and f["metrics"]["delta_final_m"] < 0.01
    # Without a [recovery] table it flies the defaults: the same flight as with them written out.
    spec.pop("recovery")
    defaults = dict(spec, recovery={"k_rc": 10.0, "rho_time_constant": 0.2})
    assert dqmr.Scenario(spec).fly("recovery")["metrics"] == dqmr.Scenario(defaults).fly("recovery")["metrics"]
    # Moments tiny but positive definite: the inverse no longer goes through the determinant.
    tiny = variant(paper, vehicle__inertia=[1e-160, 1e-160, 1e-160], controllers=["tracking"], duration=1.0, disturbances=[]).fly(
        "tracking"
    )
    assert tiny["error"] is None or "crashed" in tiny["error"] or "not finite" in tiny["error"]
    # An absurd speed leaves regulation one point to search, not a clamp with min > max.
    fast = variant(
        paper, timing={"t0": 5.0, "ramp": 2.0, "speed": 1e20}, controllers=["regulation"], duration=8.0, disturbances=[]
    ).fly("regulation")
    assert fast["error"] is None or isinstance(fast["error"], str)
    with pytest.raises(ValueError, match=r"duration = 0.0009: expected at least one control period"):
        variant(paper, duration=0.0009)
    x = paper.fly("tracking")["x"][0]
    for name in ["tracking", "pid", "regulation"]:
        with pytest.raises(ValueError, match=r"NaN"):
            paper.controller(name).command(float("nan"), x)


def test_metrics_json_has_no_nan_or_infinity():
    from dqmr.report import _finite

    cleaned = _finite({"a": float("inf"), "b": [1.0, float("nan")], "c": {"d": -float("inf"), "e": 2}})
    assert cleaned == {"a": None, "b": [1.0, None], "c": {"d": None, "e": 2}}
    json.dumps(cleaned, allow_nan=False)


def test_dicts_too_deep_or_with_huge_integers_are_refused_clearly(paper):
    with pytest.raises(ValueError, match=r"seed = 18446744073709551616: expected an integer of at most 64 bits"):
        variant(paper, seed=2**64)
    deep = {}
    node = deep
    for _ in range(20000):
        node["a"] = {}
        node = node["a"]
    with pytest.raises(ValueError, match=r"expected tables and arrays nested at most 64 deep"):
        variant(paper, pid=deep)


def test_python_m_dqmr_is_the_command_and_says_its_version():
    run = subprocess.run([sys.executable, "-m", "dqmr", "--version"], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == f"dqmr {dqmr.provenance.version()} (build {dqmr.provenance.build()})"


def test_observer_all_is_every_controller_but_the_pid_and_the_table_says_which():
    from dqmr import report
    from dqmr.scenario import _merged

    spec = _merged(dqmr.Scenario.paper().spec, {"duration": 8.0, "disturbances": []}, frozenset({"disturbances"}))
    every = dqmr.Scenario(_merged(spec, {"observer": {"controllers": "all"}}))
    names = ["tracking", "regulation", "regulation-30", "recovery", "recovery-paper", "recovery-optimal"]
    listed = dqmr.Scenario(_merged(spec, {"observer": {"controllers": names}}))
    plain = dqmr.Scenario(spec)
    flights = every.run(["pid", "tracking", "regulation"])
    for name in ("tracking", "regulation"):
        np.testing.assert_array_equal(flights[name]["position"], listed.fly(name)["position"])
        assert not np.array_equal(flights[name]["position"], plain.fly(name)["position"])
    observer = {line.split()[0]: line.split()[-1] for line in report.table(flights).splitlines()[2:]}
    assert observer == {"pid": "no", "tracking": "yes", "regulation": "yes"}
    with pytest.raises(
        dqmr.ScenarioError, match=r'invalid value: string "tracking", expected a list of controller names, or "all"'
    ):
        dqmr.Scenario(_merged(spec, {"observer": {"controllers": "tracking"}}))


def test_every_metric_and_every_column_of_the_table_is_defined_in_the_metrics_page():
    # docs/metrics.md defines each number the core reports (the names of a flight's metrics,
    # FlightMetrics' fields) and each column the table prints.
    page = (Path(__file__).resolve().parents[1] / "docs" / "metrics.md").read_text(encoding="utf-8")
    f = dqmr.Scenario.paper().fly("recovery-optimal")
    missing = [k for k in f["metrics"] if k != "error" and f"| `{k}` |" not in page]
    assert not missing, missing
    head = report.table({"recovery-optimal": f}).splitlines()[0]
    section = page.split("## The table", 1)[1].split("\n## ", 1)[0]
    columns = [
        row.split("|")[1].strip()
        for row in section.splitlines()
        if row.startswith("| ") and row.split("|")[1].strip() not in ("column", "---")
    ]
    rest = head
    for column in columns:
        assert column in rest, (column, head)
        rest = rest.replace(column, "", 1)
    assert rest.split() == ["controller"], rest  # every column printed is on the page


def test_a_flight_that_runs_ahead_after_the_release_is_marked_so():
    # Recovery as printed overtakes its schedule after the hold (Δ down to −27 m), so its time back
    # on schedule is a fall back, not a catch-up: the table marks its ratio ^ and says how far
    # ahead it ran; the metric is the flight's own largest −Δ after the release. Time-optimal
    # recovery never runs ahead and is not marked.
    s = dqmr.Scenario.paper()
    flights = s.run(["recovery-paper", "recovery-optimal"])
    for f in flights.values():
        m = f["metrics"]
        after = f["t"] >= m["release_time_s"]
        assert m["ahead_max_after_release_m"] == pytest.approx(max(0.0, float(-f["delta"][after].min())), abs=1e-12)
    assert flights["recovery-paper"]["metrics"]["ahead_max_after_release_m"] > 20.0
    assert flights["recovery-optimal"]["metrics"]["ahead_max_after_release_m"] < report.ON_SCHEDULE
    lines = report.table(flights).splitlines()
    rows = {line.split()[0]: line for line in lines[2:] if not line.startswith(" ")}
    assert rows["recovery-paper"].split()[7].endswith("^") and not rows["recovery-optimal"].split()[7].endswith("^")
    ahead = flights["recovery-paper"]["metrics"]["ahead_max_after_release_m"]
    assert any(line.startswith(f"  ^ ran up to {ahead:.2f} m ahead of its schedule after the release") for line in lines)


def test_a_quadrotor_flies_se3_through_the_command_line(tmp_path):
    # The Crazyflie preset on the paper's spiral and hold, flown by SE(3) tracking from a scenario
    # file: metrics, a log with its four rotors, the figures; the observer, asked for every
    # controller, is not SE(3) tracking's (it has no linearized outputs), and the table says so.
    spec = copy.deepcopy(dqmr.Scenario.paper().spec)
    spec.update(vehicle={"preset": "crazyflie"}, controllers=["se3"], duration=25.0, observer={"controllers": "all"})
    file = tmp_path / "quad.toml"
    file.write_text(dqmr.Scenario(spec).resolved_toml())
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "dqmr.cli", "run", str(file), "--out", str(out)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    row = next(line for line in run.stdout.splitlines() if line.startswith("se3 "))
    assert row.split()[-1] == "no"
    log = dqmr.logs.read(out / "flights.parquet")["se3"]
    assert [c for c in log if c.startswith("w") and c.endswith("_cmd_rad_s")] == [f"w{i}_cmd_rad_s" for i in range(4)]
    m = json.loads((out / "metrics.json").read_text())["se3"]
    assert m["lambda_max_after_release_m"] < 0.6 and (out / "rotor_speeds.pdf").exists()
    with pytest.raises(dqmr.InfeasibleError, match=r"'crazyflie' is not fully actuated: allocation matrix rank 4"):
        dqmr.Scenario({**spec, "controllers": ["tracking"]})
