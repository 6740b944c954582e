"""MuJoCo as an independent plant: the generated model, and agreement with the native flights."""

import copy
import ctypes.util
import os
import subprocess
import sys

import numpy as np
import pytest

import dqmr

HAVE_EGL = ctypes.util.find_library("EGL") is not None
if HAVE_EGL:  # MuJoCo picks its GL backend when imported, so before the import
    os.environ.setdefault("MUJOCO_GL", "egl")
mujoco = pytest.importorskip("mujoco", reason="MuJoCo (the mujoco extra) is not installed")
from dqmr import mujoco_backend as mb  # noqa: E402

PHYSICAL = [0.0609, 0.0688, 0.1297]  # the Neo 11's moments with Izz lowered to A + B (MuJoCo's rule)


def vehicle():
    return dqmr.Vehicle.preset("neo11-tilted", inertia=PHYSICAL)


def model(v, gravity=9.81):
    m = mujoco.MjModel.from_xml_string(mb.mjcf(v, gravity, 1e-3))
    return m, mujoco.MjData(m)


def test_model_has_the_vehicles_mass_inertia_and_hover():
    v = vehicle()
    m, d = model(v)
    assert m.body_mass[1] == pytest.approx(v.mass)
    assert np.allclose(np.sort(m.body_inertia[1]), np.sort(PHYSICAL))
    # At the native hover speeds (ctrl = k_f w², the actuator filters already there) it stays put for 5 s.
    d.qpos[:7] = [0.1, 0.2, 0.3, 1, 0, 0, 0]
    d.ctrl[:] = d.act[:] = v.rotor_constants[0] * v.hover_speeds() ** 2
    mujoco.mj_step(m, d, nstep=5000)
    assert np.linalg.norm(d.qpos[:3] - [0.1, 0.2, 0.3]) < 1e-6


def test_single_rotor_gives_its_allocation_column():
    v = dqmr.Vehicle.preset("neo11-tilted", inertia=PHYSICAL, tau_up=0.0, tau_down=0.0)
    m, d = model(v, 0.0)
    A = v.allocation_matrix()
    d.qpos[3] = 1.0
    for i in range(v.n_rotors):
        w = np.zeros(v.n_rotors)
        w[i] = 600.0
        d.ctrl[:] = v.rotor_constants[0] * w**2
        mujoco.mj_forward(m, d)
        # The wrench on the body: actuator forces through the site Jacobian, at the CoM (world = body here).
        assert np.allclose(d.qfrc_actuator[:6], A[:, i] * 600.0**2, atol=1e-9), i


def test_unphysical_inertia_is_refused_clearly():
    with pytest.raises(ValueError, match="A \\+ B >= C"):
        mb.mjcf(dqmr.Vehicle.preset("neo11-tilted", inertia="rotors"))


def test_motors_that_spin_down_slower_than_up_fly_as_the_native_ones_on_mujoco():
    # PX4's X500 spins up with 12.5 ms and down with 25 ms. MuJoCo's filter actuator has one time
    # constant, set before each step to the one of the rotor's direction: SE(3) tracking on the
    # calm spiral is 54 µm from the native flight (measured), where the model with tau_up alone
    # is 1.46 mm off. A lag on one way and none on the other is refused, naming the rotor.
    spec = copy.deepcopy(dqmr.Scenario.bundled("paper-quadrotor").resolved)
    spec.update(controllers=["se3"], disturbances=[])
    native = dqmr.Scenario(spec).fly("se3")

    def gap(vehicle: dict) -> float:
        m = mb.fly(dqmr.Scenario({**spec, "vehicle": vehicle}), "se3")
        assert m["error"] is None and len(m["t"]) == len(native["t"])
        return np.linalg.norm(m["position"] - native["position"], axis=1).max()

    assert "dyntype" in mb.mjcf(dqmr.Vehicle.preset("x500"))
    assert gap({"preset": "x500"}) < 1e-4 < 1e-3 < gap({"preset": "x500", "tau_down": 0.0125})
    with pytest.raises(ValueError, match=r"rotors\[0\].tau_up, tau_down = 0.0125, 0: expected both positive or both 0 on MuJoCo"):
        mb.mjcf(dqmr.Vehicle.preset("x500", tau_down=0.0))


@pytest.mark.slow
def test_flights_agree_with_the_native_backend():
    # The paper's experiment (hold and release included, rotor drag on).
    # Differences come from the motor model (MuJoCo lags the thrust, dqmr the rotor speed),
    # xfrc_applied held over each step, and the soft weld; tolerances 1 cm in position, 5 mm in λ
    # and 2 cm in Δ over the 60 s (measured: 2.8 mm, 0.3 mm, 2.9 mm at most; recovery-optimal
    # 1.7 mm, 0.1 mm, 1.6 mm, and the same recovery time and arrival to the control step).
    s = dqmr.Scenario.paper()
    assert s.vehicle.rotor_drag.min() > 0
    for name in ["regulation", "recovery", "recovery-optimal"]:
        m, n = mb.fly(s, name), s.fly(name)
        assert m["error"] is None and len(m["t"]) == len(n["t"])
        assert np.linalg.norm(m["position"] - n["position"], axis=1).max() < 0.01, name
        assert np.abs(m["lambda"] - n["lambda"]).max() < 0.005, name
        assert np.abs(m["delta"] - n["delta"]).max() < 0.02, name
        # Held in MuJoCo too: the weld keeps the pose to well under a millimetre.
        held = m["held"]
        assert np.ptp(m["position"][held], axis=0).max() < 1e-3


def test_disturbances_and_noise_agree_with_the_native_backend():
    # Rotor drag against wind, a gust, turbulence, a force-and-torque pulse and sensor noise, all
    # from the same seeded sources: MuJoCo gets them as xfrc_applied (held over each 1 ms step,
    # where the native RK4 re-evaluates them per stage). The pulse moves both flights by
    # decimetres; they agree to millimetres in position. It saturates the rotors, where μ is
    # scaled to their reach: how far, the plants' millimetres and the noise decide step by step,
    # and λ parts by up to 9 mm (measured; 3.3 mm with the least-squares allocation before the
    # scaling). A stronger pulse (8 N) keeps the rotors saturated for most of a second: 14 mm
    # (docs/mujoco.md).
    spec = copy.deepcopy(dqmr.Scenario.paper().spec)
    spec["vehicle"]["inertia"] = PHYSICAL
    spec.update(duration=30.0, controllers=["regulation"])
    quiet = dqmr.Scenario(copy.deepcopy(spec))
    spec["disturbances"] += [
        {"kind": "wind", "velocity": [1.5, -0.5, 0.0]},
        {"kind": "gust", "start": 20.0, "duration": 1.0, "peak": [0.0, 2.0, 0.0]},
        {"kind": "turbulence", "sigma": 0.3, "length": 10.0, "airspeed": 2.0},
        {"kind": "pulse", "start": 25.0, "duration": 0.3, "force": [6.0, 0.0, 0.0], "torque": [0.0, 0.0, 0.2]},
    ]
    spec["sensor_noise"] = {"position": 0.002, "attitude": 0.002}
    s = dqmr.Scenario(spec)
    m, n, q = mb.fly(s, "regulation"), s.fly("regulation"), mb.fly(quiet, "regulation")
    assert m["error"] is None and n["error"] is None
    assert np.linalg.norm(m["position"] - q["position"], axis=1).max() > 0.1
    assert np.linalg.norm(m["position"] - n["position"], axis=1).max() < 0.01
    assert np.abs(m["lambda"] - n["lambda"]).max() < 0.012


def test_a_mujoco_reset_stops_the_flight_and_keeps_the_log(tmp_path, monkeypatch):
    # 10^12 N for 10 ms: MuJoCo finds a huge acceleration and resets its simulation (the vehicle
    # would reappear at the origin); the flight stops there instead, with the log up to it.
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT in the working folder
    spec = copy.deepcopy(dqmr.Scenario.paper().spec)
    spec.update(duration=3.0, controllers=["regulation"])
    spec["disturbances"] = [{"kind": "pulse", "start": 1.0, "duration": 0.01, "force": [1e12, 0.0, 0.0]}]
    m = mb.fly(dqmr.Scenario(spec), "regulation")
    assert "flight diverged at t = 1.0000 s: MuJoCo found NaN" in m["error"]
    assert m["t"][-1] == pytest.approx(1.0) and m["metrics"]["error"] == m["error"]


def test_bad_plant_input_is_refused_clearly():
    s = dqmr.Scenario.paper()
    with pytest.raises(ValueError, match="integrator = 'rk4'"):
        mb.Plant(s.vehicle, 9.81, 1e-3, "rk4")
    spec = copy.deepcopy(s.spec)
    spec["vehicle"]["inertia"] = PHYSICAL
    s = dqmr.Scenario(spec)
    plant = mb.Plant(s.vehicle, 9.81, 2e-3)
    with pytest.raises(ValueError, match="plant timestep = 0.002 s: expected the scenario's physics step, 0.001 s"):
        s._core.fly("regulation", plant.core)
    with pytest.raises(ValueError, match="plant: built for another vehicle or gravity than the scenario's"):
        s._core.fly("regulation", mb.Plant(s.vehicle, 9.7, 1e-3).core)
    # A model that is not the vehicle's: no actuators.
    bare = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body name="vehicle"><freejoint/><geom size=".1"/></body></worldbody>'
        '<equality><weld name="hold" body1="vehicle"/></equality></mujoco>'
    )
    with pytest.raises(ValueError, match="0 actuators and 0 actuator states, expected 6"):
        dqmr._core.MujocoPlant(s.vehicle, 9.81, bare, mujoco.MjData(bare), 1)
    with pytest.raises(ValueError, match="mj_step: a null address"):
        dqmr._core.MujocoPlant(s.vehicle, 9.81, plant.model, plant.data, 0)


def test_export_mjcf_command(tmp_path):
    out = tmp_path / "neo.xml"
    run = subprocess.run(
        [sys.executable, "-m", "dqmr.cli", "export-mjcf", "neo11-tilted", "--inertia", *map(str, PHYSICAL), "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.nu == 6 and model.nsite == 6
    bad = subprocess.run(
        [sys.executable, "-m", "dqmr.cli", "export-mjcf", "neo11", "--inertia", "0.0609", "0.0688", "0.1489", "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "A + B >= C" in bad.stderr
    # A scenario's model: its path drawn, the vehicle starting at the path's first pose.
    s = dqmr.Scenario.paper()
    run = subprocess.run(
        [sys.executable, "-m", "dqmr.cli", "export-mjcf", "--scenario", "paper", "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    model = mujoco.MjModel.from_xml_path(str(out))
    assert np.allclose(model.qpos0[:7], s._core.initial_pose()) and model.ngeom > 300 and model.opt.timestep == 1e-3
    both = subprocess.run(
        [sys.executable, "-m", "dqmr.cli", "export-mjcf", "neo11", "--scenario", "paper", "--out", str(out)],
        capture_output=True,
        text=True,
    )
    assert both.returncode == 2 and "not both" in both.stderr


@pytest.mark.slow
def test_cli_paper_flies_on_mujoco(tmp_path):
    # dqmr paper --backend mujoco flies the paper's scenario (its preset has a rigid body's
    # inertia); the same scenario flown natively, by name, gives metrics close to it.
    commands = {"mujoco": ["paper", "--backend", "mujoco"], "native": ["run", "paper"]}
    outs = {}
    for backend, command in commands.items():
        out = tmp_path / backend
        run = subprocess.run(
            [sys.executable, "-m", "dqmr.cli", *command, "--out", str(out), "--controllers", "regulation"],
            capture_output=True,
            text=True,
        )
        assert run.returncode == 0, run.stderr
        outs[backend] = __import__("json").loads((out / "metrics.json").read_text())["regulation"]
        assert (out / "flights.parquet").exists() and (out / "fig3_metrics.png").exists()
    # The plants agree to 0.1 mm of λ (0.018 m), 0.5 mm of Δ max (12.3 m) and one control step of
    # arrival (measured). The tolerances are a few times that, far below what a wrong frame, a
    # factor 2 or a missing rotor drag on one plant would change (λ doubles, arrival moves by
    # seconds).
    for key, tol in [("lambda_max_after_release_m", 1e-3), ("delta_max_m", 5e-3), ("completion_time_s", 0.01)]:
        assert outs["mujoco"][key] == pytest.approx(outs["native"][key], abs=tol), key


def test_rotors_inertia_on_mujoco_is_refused_before_any_flight(tmp_path):
    # RotorS' published moments are not a rigid body's: the command says so and flies nothing.
    run = subprocess.run(
        [sys.executable, "-m", "dqmr.cli", "run", "paper-rotors", "--backend", "mujoco", "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 2 and "A + B >= C" in run.stderr and 'inertia = "rotors"' in run.stderr
    assert "flying" not in run.stderr and not (tmp_path / "o").exists()


@pytest.mark.slow
def test_compare_command_reports_the_backends_apart(tmp_path):
    # dqmr compare flies both plants; its numbers are those of the flights it flew, rebuilt here
    # from the same scenario flown through the Python API.
    run = subprocess.run(
        [sys.executable, "-m", "dqmr.cli", "compare", "--out", str(tmp_path), "--controllers", "regulation"],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    d = __import__("json").loads((tmp_path / "compare.json").read_text())["regulation"]
    s = dqmr.Scenario.paper()
    n, m = s.fly("regulation"), s.fly("regulation", "mujoco")
    assert d["position_m"] == pytest.approx(np.linalg.norm(n["position"] - m["position"], axis=1).max(), rel=1e-9)
    assert 1e-5 < d["position_m"] < 0.01 and d["errors"] == [None, None]
    assert d["completion_time_s"] == pytest.approx(
        m["metrics"]["completion_time_s"] - n["metrics"]["completion_time_s"], abs=1e-9
    )
    assert (tmp_path / "backends.png").exists() and "regulation" in run.stdout


@pytest.mark.slow
def test_render_writes_the_expected_frames(tmp_path):
    pytest.importorskip("imageio_ffmpeg", reason="imageio-ffmpeg (the mujoco extra) is not installed")
    if not HAVE_EGL:
        pytest.skip("no libEGL on this machine: offscreen rendering needs it (Debian: libegl1)")
    out = tmp_path / "flight.mp4"
    env = {**os.environ, "MUJOCO_GL": "egl"}
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "dqmr.cli",
            "render",
            "--out",
            str(out),
            "--controllers",
            "tracking",
            "regulation",
            "--fps",
            "5",
            "--size",
            "160",
            "96",
            "--until",
            "3.0",
            "--layout",
            "side-by-side",
            "--draft",
        ],
        capture_output=True,
        text=True,
        env=env,
    )
    assert run.returncode == 0, run.stderr
    import imageio_ffmpeg

    frames, _ = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert frames == 15  # 3 s at 5 fps


def test_render_without_a_gl_backend_says_so(tmp_path):
    if ctypes.util.find_library("OSMesa") is not None:
        pytest.skip("OSMesa is installed here, so MUJOCO_GL=osmesa works and there is no error to see")
    env = {**os.environ, "MUJOCO_GL": "osmesa"}
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "dqmr.cli",
            "render",
            "--out",
            str(tmp_path / "x.mp4"),
            "--controllers",
            "tracking",
            "--until",
            "1",
        ],
        capture_output=True,
        text=True,
        env=env,
    )
    assert run.returncode == 2 and "no OpenGL backend" in run.stderr


def test_side_by_side_panels_are_each_flight_alone():
    # Each panel of the side-by-side view is the overlay view of that flight alone (same camera,
    # same panel size), which the frames are rendered from independently; the panels differ.
    if not HAVE_EGL or os.environ["MUJOCO_GL"] != "egl":
        pytest.skip("no libEGL on this machine (or MUJOCO_GL set otherwise): offscreen rendering needs it (Debian: libegl1)")
    from dqmr import render

    s = dqmr.Scenario.paper()
    flights = s.run(["tracking", "regulation"])
    t = np.array([20.0])
    (both,) = render.frames(s, flights, t, (320, 120), "side-by-side")
    assert both.shape == (120, 320, 3)
    body = slice(0, 120 - max(120 // 18, 10))  # above the time stamp, which only the first panel has
    panels = [both[body, :160], both[body, 160:]]
    for name, panel in zip(flights, panels):
        (alone,) = render.frames(s, {name: flights[name]}, t, (160, 120), "overlay")
        assert np.abs(alone[body].astype(int) - panel).max() <= 2, name
    assert np.abs(panels[0].astype(int) - panels[1]).mean() > 0.5
    with pytest.raises(ValueError, match="layout = 'grid'"):
        next(render.frames(s, flights, t, (320, 120), "grid"))


def _octorotor():
    # Eight rotors of the Neo 11's constants on a 0.3 m circle, canted ±25° about their arms.
    c, rotors = np.radians(25.0), []
    for i in range(8):
        th, sign = 2 * np.pi * i / 8, 1.0 if i % 2 == 0 else -1.0
        axis = [sign * np.sin(c) * np.sin(th), -sign * np.sin(c) * np.cos(th), np.cos(c)]
        rotors.append(
            {"position": [0.3 * np.cos(th), 0.3 * np.sin(th), 0.0], "axis": axis, "spin": "ccw" if i % 2 == 0 else "cw"}
        )
    constants = {"k_f": 1.269e-5, "k_m": 0.016754, "w_max": 1047.2, "tau_up": 0.0182, "tau_down": 0.0182, "drag": 2.0673e-4}
    return {"mass": 4.2, "inertia": [0.09, 0.09, 0.17], **constants, "rotors": rotors}


@pytest.mark.parametrize("case", ["octorotor", "wind from 270°", "a push", "3 m/s toward (-1, -1)"])
def test_recovery_holds_its_targets_on_mujoco(case):
    # The native table of crates/dqmr/tests/it/recovery.rs on the other plant: back on schedule
    # within 1.25× the bound from the flight's own state, λ after the release at most twice
    # regulation's, under 0.5% of the steps after the release saturated, at the end on time.
    # The strong wind with gusts and sensor noise through the [estimator] (without it, measured:
    # 2.8% saturated, and back for good only 2.34× the bound after falling behind again).
    spec = copy.deepcopy(dqmr.Scenario.paper().spec)
    spec["observer"] = {"controllers": ["regulation", "recovery-optimal"]}
    if case == "octorotor":
        spec["vehicle"] = _octorotor()
    elif case == "wind from 270°":
        spec["disturbances"].append({"kind": "wind", "velocity": [0.0, -1.5, 0.0]})
    elif case.startswith("3 m/s"):
        d = 3.0 / np.sqrt(2.0)
        spec["disturbances"] = [
            {"kind": "hold", "start": 9.0, "duration": 5.0},
            {"kind": "wind", "velocity": [-d, -d, 0.0]},
            {"kind": "gust", "start": 15.0, "duration": 2.0, "peak": [-2.0, -1.0, 0.0]},
            {"kind": "gust", "start": 18.0, "duration": 2.0, "peak": [-1.0, -2.0, 0.0]},
        ]
        spec["sensor_noise"] = {"position": 0.01, "attitude": 0.005, "velocity": 0.02, "rate": 0.01}
        spec["estimator"] = {}
    else:
        paper = dqmr.Scenario.paper()
        s9 = float(paper.s_desired(9.0))
        tangent = np.asarray(paper.path.position(s9 + 1e-4)) - np.asarray(paper.path.position(s9 - 1e-4))
        push = -8.0 * tangent / np.linalg.norm(tangent)
        spec["disturbances"] = [{"kind": "pulse", "start": 9.0, "duration": 1.0, "force": push.tolist()}]
    scenario = dqmr.Scenario(spec)
    regulation, optimal = (scenario.fly(c, backend="mujoco") for c in ("regulation", "recovery-optimal"))
    m = optimal["metrics"]
    assert optimal["error"] is None and regulation["error"] is None
    assert m["catch_up_bound_s"] <= m["delta_recovery_time_s"] <= 1.25 * m["catch_up_bound_s"], m
    assert m["lambda_max_after_release_m"] <= 2 * regulation["metrics"]["lambda_max_after_release_m"], m
    after = optimal["t"] >= scenario.after_release
    assert optimal["saturated"][after].mean() < 0.005
    assert m["completion_time_s"] <= scenario.nominal_end_time + 0.05, m


def test_se3_flights_of_a_quadrotor_and_a_coplanar_hexarotor_agree_with_the_native_backend():
    # SE(3) tracking on MuJoCo. The Crazyflie on the calm spiral: 40 µm apart at most (measured);
    # the coplanar hexarotor on the paper's experiment, held and released, within the tilted
    # airframes' tolerances (measured 4.7 mm, 1.2 mm, 1.7 mm). (The Crazyflie's catch-up after the
    # hold cuts across the spiral, where the plants' millimetres decide when its foot point
    # jumps a loop, and Δ parts by a loop for a moment.)
    # Maneuver regulation on SE(3) waits for the vehicle instead of cutting across: both airframes
    # held and released within the same tolerances (measured: Crazyflie 2.1 mm, 0.12 mm, 2.1 mm;
    # coplanar hexarotor 0.6 mm, 0.12 mm, 0.6 mm).
    base, tilted = dqmr.Scenario.paper().spec, (0.01, 0.005, 0.02)
    cases = [("crazyflie", "se3", True, (1e-4, 1e-4, 1e-4)), ("hex-coplanar", "se3", False, tilted)]
    cases += [(vehicle, "se3-regulation", False, tilted) for vehicle in ("crazyflie", "hex-coplanar")]
    for vehicle, controller, calm, (position, lam, delta) in cases:
        spec = copy.deepcopy(base)
        spec.update(vehicle={"preset": vehicle}, controllers=[controller], **({"disturbances": []} if calm else {}))
        s = dqmr.Scenario(spec)
        m, n = mb.fly(s, controller), s.fly(controller)
        assert m["error"] is None and len(m["t"]) == len(n["t"])
        assert np.linalg.norm(m["position"] - n["position"], axis=1).max() < position, (vehicle, controller)
        assert np.abs(m["lambda"] - n["lambda"]).max() < lam, (vehicle, controller)
        assert np.abs(m["delta"] - n["delta"]).max() < delta, (vehicle, controller)
        assert m["metrics"]["completion_time_s"] == pytest.approx(n["metrics"]["completion_time_s"], abs=0.01)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper", "circle-heading", "helix-heading", "lemniscate-heading", "spiral-heading", "yaw-ramp"])
def test_a_quadrotor_and_a_coplanar_hexarotor_fly_every_bundled_path_on_mujoco(name):
    # The Crazyflie and the coplanar hexarotor, se3 and se3-regulation, on MuJoCo as natively:
    # to the end, arriving when the native flight does, within 2 cm of it (measured: at most
    # 1.6 cm, SE(3) tracking cutting across the held spirals after the release; 0.1 mm on the
    # round paths).
    for vehicle in ("crazyflie", "hex-coplanar"):
        for controller in ("se3", "se3-regulation"):
            spec = copy.deepcopy(dqmr.Scenario.bundled(name).resolved)
            spec.update(vehicle={"preset": vehicle}, controllers=[controller], observer={"controllers": []})
            s = dqmr.Scenario(spec)
            m, n = mb.fly(s, controller), s.fly(controller)
            assert m["status"] == "ok" and len(m["t"]) == len(n["t"]), (vehicle, controller, m["error"])
            assert np.linalg.norm(m["position"] - n["position"], axis=1).max() < 0.02, (vehicle, controller)
            assert m["metrics"]["completion_time_s"] == pytest.approx(n["metrics"]["completion_time_s"], abs=0.01), (
                vehicle,
                controller,
            )


def test_mpcc_holds_its_native_targets_on_mujoco():
    # crates/dqmr/tests/it/mpcc.rs's targets on the other plant: back on schedule within 1.25×
    # the bound from the flight's own state, after the release at most twice as far from the path
    # as maneuver regulation on the same plant (measured 1.5 cm against 1.8), under
    # 0.5% of the steps after it saturated, at the end with the schedule; and at each solve the
    # command inside the rotor range the QP planned in (MuJoCo lags the thrust where the native
    # plant lags the rotor speed, so the plan meets another plant than its own model).
    scenario = dqmr.Scenario.paper()
    flight = scenario.fly("mpcc", backend="mujoco")
    m = flight["metrics"]
    assert flight["error"] is None
    assert m["delta_recovery_time_s"] <= 1.25 * m["catch_up_bound_s"], m
    regulation = scenario.fly("regulation", backend="mujoco")["metrics"]["lambda_max_after_release_m"]
    assert m["lambda_max_after_release_m"] <= 2.0 * regulation, (m, regulation)
    after = flight["t"] >= scenario.after_release
    assert flight["saturated"][after].mean() < 0.005
    assert m["completion_time_s"] <= scenario.nominal_end_time + 0.05, m
    solves = np.isclose(flight["t"] * 10.0, np.round(flight["t"] * 10.0), atol=1e-7)
    w2 = (flight["rotor_commands"][solves] / scenario.vehicle.speed_limits[1]) ** 2
    assert solves.sum() > 590 and w2.min() > 0.05 - 1e-4 and w2.max() < 0.9 + 1e-4
