"""Paths, references and the metrics λ, Δ from Python, each against an independent number."""

import numpy as np
import pytest

import dqmr

ATT = {"roll_amp_deg": 5.0, "roll_freq": 0.8, "pitch_amp_deg": 5.0, "pitch_freq": 0.8}
SHAPES = {
    "spiral": lambda: dqmr.Spiral(r=1.0, kappa=0.05, zeta=0.5, center=(0, 0, 1), duration=40.0, attitude=ATT),
    "circle": lambda: dqmr.Circle(radius=2.0, zeta=-0.4, duration=20.0, attitude={"yaw": "tangent"}),
    "helix": lambda: dqmr.Helix(radius=1.0, zeta=0.9, climb=0.3, duration=15.0),
    "lemniscate": lambda: dqmr.Lemniscate(a=1.5, zeta=0.5, duration=25.0, attitude={"yaw": "tangent"}),
    "segment": lambda: dqmr.Segment([0, 0, 1], [2, -1, 3], speed=0.4),
    "spline": lambda: dqmr.Spline(
        [0, 1, 3, 4.5], [[0, 0, 1], [1, 1, 1], [2, 0, 1.5], [3, 1, 1]], yaw_deg=[0, 30, 10, -20], attitude={"yaw": "waypoints"}
    ),
}


@pytest.fixture(params=sorted(SHAPES))
def path(request):
    return SHAPES[request.param]()


def test_vectorized_shapes(path):
    s = np.linspace(0, path.duration, 12).reshape(3, 4)
    assert path.position(s).shape == (3, 4, 3)
    assert path.attitude(s).shape == (3, 4, 4)
    assert np.allclose(np.linalg.norm(path.attitude(s), axis=-1), 1.0)
    assert np.all(path.attitude(s)[..., 0] >= 0)
    assert np.allclose(path.position(s)[1, 2], path.position(s[1, 2]))


def test_derivatives_against_finite_differences(path):
    s = np.linspace(0.1, path.duration - 0.1, 37) + 0.013
    jets = path.position_derivatives(s)
    h = 1e-5
    fd1 = (path.position(s + h) - path.position(s - h)) / (2 * h)
    assert np.allclose(jets[:, 1], fd1, atol=1e-8)
    h = 1e-3
    fd2 = (path.position(s + h) - 2 * path.position(s) + path.position(s - h)) / h**2
    assert np.allclose(jets[:, 2], fd2, atol=1e-5)
    out = path.output_derivatives(s)
    fdy = (path.output_derivatives(s + 1e-5)[:, 0] - path.output_derivatives(s - 1e-5)[:, 0]) / 2e-5
    assert np.allclose(out[:, 1], fdy, atol=1e-8)


def test_arc_length_against_trapezoid_and_inverse(path):
    s = np.linspace(0, path.duration, 200_001)
    speed = np.linalg.norm(path.position_derivatives(s)[:, 1], axis=1)
    reference = np.concatenate([[0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(s))])
    picks = [0, 50_000, 123_457, 200_000]
    assert np.allclose(path.arc_length(s[picks]), reference[picks], rtol=1e-8, atol=1e-9)
    assert np.allclose(path.parameter_at_length(path.arc_length(s[picks])), s[picks], atol=1e-9)
    assert path.length == pytest.approx(reference[-1], rel=1e-8)


def test_spiral_closed_form_arc_length():
    p = SHAPES["spiral"]()
    r, k, z = 1.0, 0.05, 0.5

    def F(u):
        q = np.sqrt(u * u + k * k)
        return 0.5 * (u * q + k * k * np.log(u + q))

    s = np.array([1.0, 10.0, 40.0])
    assert np.allclose(p.arc_length(s), r / (z * k) * (F(z * (1 + k * s)) - F(z)), rtol=1e-13)


def test_spline_passes_through_its_waypoints_and_loads_from_csv(tmp_path):
    times, pts = [0, 1, 3, 4.5], np.array([[0, 0, 1], [1, 1, 1], [2, 0, 1.5], [3, 1, 1.0]])
    sp = dqmr.Spline(times, pts)
    assert np.allclose(sp.position(times), pts, atol=1e-12)
    # Natural end conditions: zero curvature at both ends.
    assert np.allclose(sp.position_derivatives([0.0, 4.5])[:, 2], 0, atol=1e-12)
    f = tmp_path / "wp.csv"
    f.write_text("t,x,y,z,yaw_deg\n" + "\n".join(f"{t},{x},{y},{z},{10 * i}" for i, (t, (x, y, z)) in enumerate(zip(times, pts))))
    from_csv = dqmr.Spline.from_csv(f, attitude={"yaw": "waypoints"})
    assert np.allclose(from_csv.position(2.2), sp.position(2.2))
    yaw = np.degrees(2 * np.arctan2(from_csv.attitude(times)[:, 3], from_csv.attitude(times)[:, 0]))
    assert np.allclose(yaw, [0, 10, 20, 30], atol=1e-9)
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x,y\n0,1,2\n")
    with pytest.raises(ValueError, match="missing"):
        dqmr.Spline.from_csv(bad)


def test_closest_points_at_known_normal_offsets():
    p = SHAPES["spiral"]()
    s = np.linspace(0, 40, 801)
    jets = p.position_derivatives(s)
    normal = np.cross([0, 0, 1], jets[:, 1])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    found, dist = p.closest(jets[:, 0] + 0.15 * normal)
    assert np.allclose(found, s, atol=1e-7) and np.allclose(dist, 0.15, atol=1e-10)
    found, dist = p.closest_global(jets[::40, 0] + [0, 0, 0.7])
    assert np.allclose(found, s[::40], atol=1e-6) and np.allclose(dist, 0.7, atol=1e-10)


def test_lambda_and_delta_of_a_stop_on_a_segment():
    # A vehicle flies the segment on schedule, then stops for 3 s at s = 2 while the schedule
    # runs on: Δ grows at 0.4 m/s (the speed), λ stays 0; then it is 0.25 m off to the side.
    seg = dqmr.Segment([0, 0, 0], [4, 0, 0], speed=0.4)
    s_d = np.linspace(0, 5, 51)
    s_vehicle = np.minimum(s_d, 2.0)
    pos = seg.position(s_vehicle) + np.where(s_d[:, None] > 4.5, [0, 0.25, 0], 0)
    e = dqmr.path_errors(seg, s_d, pos, s_d)  # t = s_d: the schedule runs at 1 s of s per s
    assert np.allclose(e["delta"], 0.4 * (s_d - s_vehicle), atol=1e-12)
    assert np.allclose(e["lambda"], np.where(s_d > 4.5, 0.25, 0), atol=1e-12)
    t = s_d
    assert dqmr.settling_time(t, e["delta"], 0.1) is None  # the delay never comes back
    recovered = np.where(t > 4.0, 0.0, e["delta"])  # as if it caught up at once at t = 4
    assert dqmr.settling_time(t, recovered, 0.05) == pytest.approx(4.1)
    stats = dqmr.window_stats(t, e["delta"], 2.0, 5.0)
    assert stats["max_abs"] == pytest.approx(0.4 * 3.0)


def test_reference_rates_and_pose():
    p = SHAPES["spiral"]()
    ref = dqmr.Reference(p, dqmr.TimeLaw(5.0, 2.0, 1.0, 40.0))
    tau = np.array([2.0, 5.3, 6.5, 8.0, 30.0])
    h = 1e-5
    a, lo, hi = ref.at(tau), ref.at(tau - h), ref.at(tau + h)
    assert np.allclose(a["z"][:, 6:], (hi["z"][:, :6] - lo["z"][:, :6]) / (2 * h), atol=1e-9)
    assert np.allclose(a["mu"], (hi["z"][:, 6:] - lo["z"][:, 6:]) / (2 * h), atol=1e-7)
    # The pose in z_d is the path's: position 2 vec(q_d q_r*), with q_r0 >= 0.
    qv, dv = a["z"][:, 0:3], a["z"][:, 3:6]
    q0 = np.sqrt(1 - np.sum(qv**2, axis=1))
    d0 = -np.sum(dv * qv, axis=1) / q0
    pos = 2 * (-d0[:, None] * qv + q0[:, None] * dv - np.cross(dv, qv))
    assert np.allclose(pos, p.position(a["s"]), atol=1e-12)
    assert np.allclose(np.column_stack([q0, qv]), p.attitude(a["s"]), atol=1e-12)


def test_time_law_schedule():
    law = dqmr.TimeLaw(5.0, 2.0, 1.0, 40.0)
    sig = law.at([0.0, 5.0, 6.0, 7.0, 10.0, law.end_time, law.end_time + 3])
    assert np.allclose(sig[:, 0], [0, 0, 0.25, 1.0, 4.0, 40.0, 40.0])
    assert np.allclose(sig[:, 1], [0, 0, 0.5, 1.0, 1.0, 0.0, 0.0])
    assert law.end_time == pytest.approx(5 + 2 + 38 + 2)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: dqmr.Segment([1, 1, 1], [1, 1, 1]), "zero-length path"),
        (lambda: dqmr.Spline([0], [[0, 0, 0]]), "at least 2 waypoints"),
        (lambda: dqmr.Spline([0, 1], [[0, 0, 0], [1, np.nan, 0]]), "finite"),
        (lambda: dqmr.Spiral(r=-1.0), "path.r = -1"),
        (lambda: dqmr.Circle(duration=0.0), "path.duration = 0"),
        (lambda: dqmr.TimeLaw(5.0, 2.0, -0.5, 40.0), "timing.speed = -0.5"),
        (
            lambda: dqmr.Path({"shape": "spiral", "r": 1, "kappa": 0.1, "zeta": 1, "duration": 5, "radius": 2}),
            "no `radius` for shape 'spiral'",
        ),
        (lambda: dqmr.Circle(attitude={"roll_amp": 3}), "unknown field `roll_amp`"),
        (lambda: SHAPES["spiral"]().position([0.0, np.inf]), r"s\[1\] = inf"),
        (lambda: SHAPES["spiral"]().closest([[0, 0]]), r"\(N, 3\)"),
    ],
)
def test_bad_paths(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_a_path_of_no_finite_length_is_refused():
    # Rates so large that the arc length overflows (or comes out NaN) are refused at once.
    with pytest.raises(ValueError, match=r"path = length (NaN|inf) m: expected a path that moves, of a finite length"):
        dqmr.Spiral(kappa=1e300)
    with pytest.raises(ValueError, match=r"path = length (NaN|inf) m"):
        dqmr.Helix(zeta=1e300)


def test_a_figure_eight_in_wind_is_measured_on_the_turn_flown():
    # The bundled lemniscate (two eights) in 2 m/s of wind, PD controllers without the
    # observer: 0.1–0.17 m off the path, nearer the other branch at every crossing. Oracle: the
    # vehicle follows its reference (at τ*, the schedule's time for tracking), so each foot point
    # is the nearest point within ±1.5 s of parameter of the reference's (brute force on a 1 ms
    # grid), and the flight ends on time.
    spec = dqmr.scenario.base_spec("lemniscate-heading", dqmr.scenario.Path("."))
    spec.update(disturbances=[{"kind": "wind", "velocity": [2.0, 0.0, 0.0]}], observer={"controllers": []})
    s = dqmr.Scenario(spec)
    grid = np.arange(0.0, s.path.duration, 1e-3)
    points = s.path.position(grid)
    for name in ["tracking", "regulation"]:
        f = s.fly(name)
        idx = np.arange(0, len(f["t"]), 50)
        tau = np.where(np.isnan(f["tau_star"]), f["t"], f["tau_star"])[idx]
        s_d = np.clip(s.s_desired(tau), 0.0, s.path.duration)
        for i, sd in zip(idx, s_d):
            near = np.abs(grid - sd) < 1.5
            d = np.linalg.norm(points[near] - f["position"][i], axis=1)
            assert abs(f["s_closest"][i] - grid[near][np.argmin(d)]) < 2e-3, (name, f["t"][i])
        m = f["metrics"]
        assert abs(m["delta_final_m"]) < 0.1 and m["path_skipped_m"] == 0.0
        # On time, within the 5 cm of arc that count as the end (0.7 s of the slow final ramp)
        # and the 2.8 s that regulation's drift in the wind costs it; a jump to the other turn
        # would be 21 s early or never.
        assert s.nominal_end_time - 1.0 < m["completion_time_s"] < s.nominal_end_time + 4.0, m


def test_a_figure_eight_that_ends_on_its_crossing_is_measured_on_its_end_in_wind():
    # Two eights ending where they started, 2 m/s across, no hold, the PD controllers without
    # the observer: at rest at the end about 8 cm off, nearer the branch through the crossing
    # three quarters of the way along. Arrived on the path and on time, not 9 m behind.
    spec = dqmr.Scenario.bundled("lemniscate-heading").spec
    spec["path"] = {"shape": "lemniscate", "a": 3.0, "zeta": 0.35, "duration": 35.9, "attitude": {"yaw": "tangent"}}
    spec["disturbances"] = [{"kind": "wind", "velocity": [0.0, 2.0, 0.0]}]
    spec["observer"] = {"controllers": []}
    s = dqmr.Scenario(spec)
    for name in ("tracking", "regulation"):
        f = s.fly(name)
        m = f["metrics"]
        assert f["lambda"][-1] > 0.05, "the case needs the vehicle off the path at the end"
        assert abs(m["delta_final_m"]) < 0.1 and m["completion_time_s"] is not None, (name, m)
        assert f["s_closest"][-1] == pytest.approx(s.path.duration)
