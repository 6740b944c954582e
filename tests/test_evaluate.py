"""`dqmr evaluate`: a flight flown here, written as PX4 would log it (a real ULog, by pyulog's own
writer, in NED/FRD converted here with numpy and scipy, not with dqmr) and as tables, read back
and scored: the metrics are the simulation's own, the start is found, and bad logs are refused
naming the file and the field."""

from __future__ import annotations

import copy
import json
import struct
import sys

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
from scipy.spatial.transform import Rotation

import dqmr
from dqmr import _core, cli, evaluate, logs

pyulog = pytest.importorskip("pyulog")

#: NED from ENU and back; FRD from FLU and back (each its own inverse).
M = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
D = np.diag([1.0, -1.0, -1.0])


def matrices(q_wxyz: np.ndarray) -> np.ndarray:
    return Rotation.from_quat(np.asarray(q_wxyz)[:, [1, 2, 3, 0]]).as_matrix()


def quaternions(rot: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(rot).as_quat()[:, [3, 0, 1, 2]]


def to_px4(position, attitude, velocity):
    """dqmr's ENU/FLU as PX4's NED/FRD: R_ned_frd = M R_enu_flu D."""
    return position @ M.T, quaternions(M @ matrices(attitude) @ D), velocity @ M.T


def write_ulog(path, topics: dict, start_us: int = 0) -> None:
    """A ULog of ``topics`` ({name: {field: (type, values)}}, ``float[4]`` fields as (N, 4)) by
    pyulog's writer: an empty ULog given the formats and data sets its reader would have made."""
    from pyulog import ULog

    log = ULog(None)
    log._file_version = 1
    log._start_timestamp = start_us
    for msg_id, (name, fields) in enumerate(topics.items()):
        spec = "".join(f"{typ} {field};" for field, (typ, _) in fields.items())
        log._message_formats[name] = ULog.MessageFormat(f"{name}:{spec}".encode(), None)
        added = ULog._MessageAddLogged(struct.pack("<BH", 0, msg_id) + name.encode(), None, log._message_formats)
        rows = np.zeros(len(next(iter(fields.values()))[1]), dtype=added.dtype)
        for field, (typ, values) in fields.items():
            if "[" in typ:
                for i in range(values.shape[1]):
                    rows[f"{field}[{i}]"] = values[:, i]
            else:
                rows[field] = values
        added.buffer = bytearray(rows.tobytes())
        log._data_list.append(ULog.Data(added))
    log.write_ulog(str(path))


def px4_topics(t, p_ned, q_ned_frd, v_ned, t0_us: int = 1_234_000_000, drop=()) -> dict:
    stamps = t0_us + np.round(np.asarray(t) * 1e6).astype(np.uint64)
    position = {"timestamp": ("uint64_t", stamps)}
    position |= {k: ("float", p_ned[:, i]) for i, k in enumerate("xyz")}
    position |= {k: ("float", v_ned[:, i]) for i, k in enumerate(("vx", "vy", "vz"))}
    topics = {
        "vehicle_local_position": {k: v for k, v in position.items() if k not in drop},
        "vehicle_attitude": {"timestamp": ("uint64_t", stamps), "q": ("float[4]", q_ned_frd)},
    }
    return {k: v for k, v in topics.items() if k not in drop}


# The paper's scenario shortened to 14 s, its hold 2 s long, on a plant without motor lag or drag:
# the flight is then on schedule up to the hold to well under a sample (with them it lags by
# about 40 ms, which the detected start absorbs: docs/flight-logs.md).
def _spec() -> dict:
    spec = copy.deepcopy(dqmr.Scenario.paper().spec)
    spec.update(
        duration=14.0, controllers=["tracking", "recovery"], disturbances=[{"kind": "hold", "start": 5.0, "duration": 2.0}]
    )
    spec["path"]["duration"] = 10.0
    spec["timing"]["t0"] = 2.0
    spec["vehicle"].update(drag=0.0, tau_up=0.0, tau_down=0.0)
    return spec


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """The scenario, its recovery flight, and the flight as a ULog (flight.ulg) and a scenario file."""
    s = dqmr.Scenario(_spec())
    f = s.fly("recovery")
    assert f["error"] is None
    folder = tmp_path_factory.mktemp("flown")
    write_ulog(folder / "flight.ulg", px4_topics(f["t"], *to_px4(f["position"], f["attitude"], f["velocity"])))
    (folder / "scenario.toml").write_text(s.resolved_toml())
    return s, f, folder


def assert_same_metrics(got: dict, want: dict, dt: float, lengths: float = 1e-4) -> None:
    """Lengths within ``lengths`` m, times within a sample, the catch-up bound within 1%."""
    for key in ("lambda_max_after_release_m", "lambda_rms_m", "lambda_max_m", "delta_final_m", "delta_max_m", "path_skipped_m"):
        assert got[key] == pytest.approx(want[key], abs=lengths), key
    for key in ("delta_recovery_time_s", "completion_time_s"):
        assert (got[key] is None) == (want[key] is None), key
        if want[key] is not None:
            assert got[key] == pytest.approx(want[key], abs=1.01 * dt), key
    assert got["catch_up_bound_s"] == pytest.approx(want["catch_up_bound_s"], rel=1e-2, nan_ok=True)


def test_from_px4_is_the_frame_matrices(rng):
    # R_enu_flu = M R_ned_frd D, positions and velocities by M, on random attitudes.
    n = 200
    q = Rotation.random(n, random_state=7).as_quat()[:, [3, 0, 1, 2]]
    p, v = rng.normal(size=(n, 3)) * 50, rng.normal(size=(n, 3))
    out = _core.from_px4(p, q, v)
    np.testing.assert_allclose(matrices(out["attitudes"]), M @ matrices(q) @ D, atol=1e-12)
    np.testing.assert_allclose(out["positions"], p @ M.T, atol=1e-12)
    np.testing.assert_allclose(out["velocities"], v @ M.T, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(out["attitudes"], axis=1), 1.0, atol=1e-12)
    # The wrapper: the same, and without attitudes or velocities, none back.
    bare = evaluate.from_px4(p, None, None)
    assert bare["attitudes"] is None and bare["velocities"] is None
    np.testing.assert_array_equal(bare["positions"], out["positions"])


def test_resampled_attitude_is_nlerp_across_sign_flips():
    # A turn about z sampled at 50 Hz with every other sample negated (the same attitude): at the
    # midpoints, within nlerp's 1e-4 rad of the true attitude.
    t = np.arange(0.0, 2.0, 0.02)
    rot = Rotation.from_rotvec(np.outer(2.0 * t, [0.0, 0.0, 1.0]))
    q = rot.as_quat()[:, [3, 0, 1, 2]] * np.where(np.arange(len(t)) % 2, -1.0, 1.0)[:, None]
    mid = t[:-1] + 0.01
    got = Rotation.from_quat(evaluate.resample_attitude(t, q, mid)[:, [1, 2, 3, 0]])
    want = Rotation.from_rotvec(np.outer(2.0 * mid, [0.0, 0.0, 1.0]))
    assert (got.inv() * want).magnitude().max() < 1e-4


def test_a_ulog_gives_back_the_simulations_metrics(flown):
    s, f, folder = flown
    r = evaluate.evaluate(folder / "flight.ulg", s, start=0.0)
    # float32 positions: λ and Δ of every sample to well under 0.1 mm.
    np.testing.assert_allclose(r["t"], f["t"], atol=1e-9)
    np.testing.assert_allclose(r["lambda"], f["lambda"], atol=1e-5)
    np.testing.assert_allclose(r["delta"], f["delta"], atol=1e-5)
    np.testing.assert_allclose(r["position"], f["position"], atol=1e-5)
    np.testing.assert_allclose(r["velocity"], f["velocity"], atol=1e-5)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", r["attitude"], f["attitude"])), 1.0, atol=1e-6)
    assert_same_metrics(r["metrics"], f["metrics"], s.control_dt, lengths=1e-5)
    # What a ULog does not hold is not made up.
    assert r["metrics"]["saturated_fraction"] is None and r["metrics"]["rotor_speed_max_rad_s"] is None
    assert r["log"]["format"] == "ulog" and r["log"]["dropped_rows"] == 0 and not r["start_detected"]
    # Detected on a log that starts with the flight: within a sample of 0.
    d = evaluate.evaluate(folder / "flight.ulg", s)
    assert d["start_detected"] and abs(d["start"]) < s.control_dt


def test_the_start_is_found_after_hover_and_the_metrics_match(flown, tmp_path):
    # Logging began 3.7 s before the scenario's clock (hovering where the flight starts); the
    # log's clock is the ULog's, microseconds from an arbitrary boot time.
    s, f, _ = flown
    dt, lead = s.control_dt, 3.7
    before = np.arange(0.0, lead - dt / 2, dt)
    t = np.concatenate([before, f["t"] + lead])
    hover = lambda a: np.concatenate([np.repeat(a[:1], len(before), axis=0), a])  # noqa: E731
    px4 = to_px4(hover(f["position"]), hover(f["attitude"]), hover(f["velocity"]))
    write_ulog(tmp_path / "late.ulg", px4_topics(t, *px4, t0_us=987_654_321))
    r = evaluate.evaluate(tmp_path / "late.ulg", s)
    assert r["start_detected"] and abs(r["start"] - lead) < dt
    assert len(r["t"]) in (len(f["t"]), len(f["t"]) - 1)  # the hover before is not the flight's
    # Δ moves by the speed times the start's error (< 1 mm here); the rest as the flight's.
    assert_same_metrics(r["metrics"], f["metrics"], dt, lengths=1e-3)
    assert r["alignment_window_s"] == [0.0, 5.0] and r["alignment_rms_m"] < 1e-3


def test_tables_in_enu_and_ned_give_the_ulogs_metrics(flown, tmp_path):
    s, f, folder = flown
    ulog = evaluate.evaluate(folder / "flight.ulg", s, start=0.0)["metrics"]
    cols = lambda names, a: {n: a[:, i] for i, n in enumerate(names)}  # noqa: E731
    enu = {"t": f["t"], **cols("xyz", f["position"]), **cols(("qw", "qx", "qy", "qz"), f["attitude"])}
    enu |= cols(("vx", "vy", "vz"), f["velocity"])
    pacsv.write_csv(pa.table(enu), tmp_path / "enu.csv")
    # NED in a local frame whose origin is 1 m east and 2 m north of the scenario's: --origin.
    p, q, v = to_px4(f["position"] - [1.0, 2.0, 0.0], f["attitude"], f["velocity"])
    ned = {"t": f["t"], **cols("xyz", p), **cols(("qw", "qx", "qy", "qz"), q), **cols(("vx", "vy", "vz"), v)}
    pq.write_table(pa.table(ned), tmp_path / "ned.parquet")
    a = evaluate.evaluate(tmp_path / "enu.csv", s, start=0.0)
    b = evaluate.evaluate(tmp_path / "ned.parquet", s, start=0.0, frame="ned", origin=[1.0, 2.0, 0.0])
    for r in (a, b):
        np.testing.assert_allclose(r["lambda"], f["lambda"], atol=1e-9)
        np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", r["attitude"], f["attitude"])), 1.0, atol=1e-9)
        assert_same_metrics(r["metrics"], ulog, s.control_dt, lengths=1e-5)
    # Positions only: the metrics of positions, no catch-up bound (it needs the velocity).
    pacsv.write_csv(pa.table({k: enu[k] for k in "txyz"}), tmp_path / "bare.csv")
    bare = evaluate.evaluate(tmp_path / "bare.csv", s, start=0.0)
    assert bare["attitude"] is None and bare["metrics"]["catch_up_bound_s"] is None
    assert bare["metrics"]["lambda_rms_m"] == pytest.approx(a["metrics"]["lambda_rms_m"], abs=1e-12)


@pytest.mark.slow
def test_a_dqmr_run_evaluates_to_its_metrics_json(flown, tmp_path):
    # A full-rate log holds every control step the metrics were computed from: the same numbers.
    s, _, folder = flown
    out = tmp_path / "run"
    assert cli.main(["run", str(folder / "scenario.toml"), "--out", str(out), "--log-rate", "full"]) == 0
    written = json.loads((out / "metrics.json").read_text())
    for name in ("tracking", "recovery"):
        r = evaluate.evaluate(out / "flights.parquet", folder / "scenario.toml", controller=name)
        assert r["start"] == 0.0 and r["start_from"] == "dqmr log" and r["name"] == name
        assert r["metrics"] == pytest.approx(written[name], nan_ok=True)
    # The same flight as dqmr's CSV (dqmr run --format csv).
    flights = {"recovery": s.fly("recovery")}
    logs.write(flights, s.path, tmp_path, "csv")
    r = evaluate.evaluate(tmp_path / "recovery.csv", s)
    assert r["metrics"] == pytest.approx(written["recovery"], nan_ok=True)


def test_the_default_log_is_lighter_and_scores_within_its_rows_of_the_flight(tmp_path):
    # The paper's recovery-optimal flight: the default log keeps every fifth control step (100 Hz)
    # and the last; scored, it gives the flight's metrics to within what 10 ms between rows can
    # tell, the governor's time beyond the margin included (the log's plan column); a full-rate
    # log gives that time exactly.
    s = dqmr.Scenario.paper()
    flight = s.fly("recovery-optimal")
    m = flight["metrics"]
    assert m["beyond_margin_s"] > 0.3
    for rate, out in ((logs.LOG_RATE_HZ, tmp_path / "light"), (None, tmp_path / "full")):
        out.mkdir()
        (file,) = logs.write({"recovery-optimal": flight}, s.path, out, "parquet", logs.every(rate, s.control_dt))
        rows = len(logs.read(file)["recovery-optimal"]["t_s"])
        n = len(flight["t"])
        assert rows == (n if rate is None else len(range(0, n, 5)) + ((n - 1) % 5 != 0))
        got = evaluate.evaluate(file, s)["metrics"]
        if rate is None:
            assert got["beyond_margin_s"] == pytest.approx(m["beyond_margin_s"], rel=1e-12)
        else:
            assert_same_metrics(got, m, dt=0.01, lengths=2e-3)
            assert got["beyond_margin_s"] == pytest.approx(m["beyond_margin_s"], abs=0.02)
    with pytest.raises(ValueError, match=r"log rate = 1000.0 Hz: expected a rate above 0 and at most the control rate, 500 Hz"):
        logs.every(1000.0, s.control_dt)
    with pytest.raises(ValueError, match=r"log rate = 'fast': expected rows a second \(a number\)"):
        logs.every("fast", s.control_dt)


@pytest.mark.parametrize(
    "case, message",
    [
        ("no-topic", "flight.ulg: no vehicle_local_position topic (the topics are: vehicle_attitude)"),
        ("no-field", "flight.ulg: vehicle_local_position has no field vz (its fields are: timestamp, x, y, z, vx, vy)"),
        ("not-ulog", "flight.ulg: not a ULog file pyulog can read"),
        ("no-column", "flight.csv: no column y: expected x, y, z (m, ENU world) beside t"),
        ("backwards", "flight.csv: t[3] = 0.002 after 0.003: expected times in increasing order"),
        ("controller", "flights.parquet: controller = 'nope': not in its controller column (it holds tracking, recovery)"),
        ("which", "flights.parquet: flights of tracking, recovery (column controller): expected one picked"),
        ("no-pyulog", 'reading a ULog needs pyulog (the px4 extra): pip install "dqmr[px4]"'),
    ],
)
def test_bad_logs_are_refused_naming_the_file_and_the_field(flown, tmp_path, monkeypatch, case, message):
    s, f, _ = flown
    n = 5
    p, q, v = to_px4(f["position"][:n], f["attitude"][:n], f["velocity"][:n])
    if case in ("no-topic", "no-field", "no-pyulog"):
        drop = {"no-topic": ("vehicle_local_position",), "no-field": ("vz",), "no-pyulog": ()}[case]
        write_ulog(tmp_path / "flight.ulg", px4_topics(f["t"][:n], p, q, v, drop=drop))
        file = tmp_path / "flight.ulg"
        if case == "no-pyulog":
            monkeypatch.setitem(sys.modules, "pyulog", None)  # import pyulog then fails
    elif case == "not-ulog":
        file = tmp_path / "flight.ulg"
        file.write_bytes(b"not a log at all")
    elif case in ("no-column", "backwards"):
        t = np.array([0.0, 0.001, 0.003, 0.002, 0.004]) if case == "backwards" else f["t"][:n]
        cols = {"t": t, "x": f["position"][:n, 0], "z": f["position"][:n, 2]}
        if case == "backwards":
            cols["y"] = f["position"][:n, 1]
        file = tmp_path / "flight.csv"
        pacsv.write_csv(pa.table(cols), file)
    else:
        flights = {name: s.fly(name) for name in ("tracking", "recovery")}
        (file,) = logs.write(flights, s.path, tmp_path, "parquet")
    with pytest.raises(ValueError) as err:
        evaluate.evaluate(file, s, controller="nope" if case == "controller" else None)
    assert message in str(err.value)


@pytest.mark.slow
def test_cli_evaluate_writes_metrics_and_figures(flown, tmp_path, capsys):
    s, f, folder = flown
    out = tmp_path / "eval"
    argv = ["evaluate", str(folder / "flight.ulg"), "--scenario", str(folder / "scenario.toml"), "--out", str(out)]
    assert cli.main(argv) == 0
    printed = capsys.readouterr().out
    assert "(detected;" in printed and "λ rms" in printed and "Δ final" in printed
    doc = json.loads((out / "metrics.json").read_text())
    assert_same_metrics(doc["flight.ulg"], f["metrics"], s.control_dt, lengths=1e-3)
    assert doc["_alignment"]["start_detected"] and abs(doc["_alignment"]["start_s"]) < s.control_dt
    assert doc["_log"]["format"] == "ulog" and doc["_provenance"]["build"] == dqmr.provenance.build()
    assert len(doc["_provenance"]["log"]["sha256"]) == 64 and doc["_provenance"]["scenario"] == s.resolved
    manifest = json.loads((out / "manifest.json").read_text())
    assert sorted(manifest["files"]) == sorted(p.name for p in out.iterdir() if p.name != "manifest.json")
    for fig in ("fig3_metrics", "fig2_paths"):
        assert (out / f"{fig}.png").stat().st_size > 10_000 and (out / f"{fig}.pdf").exists()
    # A table in NED with its origin and start given; an error is one line and code 2.
    p, q, v = to_px4(f["position"], f["attitude"], f["velocity"])
    # Logged 1 s late, in a frame 0.5 m north of the scenario's (north: NED x, ENU y).
    pacsv.write_csv(pa.table({"t": f["t"] + 1.0, "x": p[:, 0] - 0.5, "y": p[:, 1], "z": p[:, 2]}), tmp_path / "ned.csv")
    argv = ["evaluate", str(tmp_path / "ned.csv"), "--scenario", str(folder / "scenario.toml"), "--out", str(out)]
    assert cli.main([*argv, "--frame", "ned", "--start", "1", "--origin", "0", "0.5", "0"]) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["ned.csv"]["lambda_rms_m"] == pytest.approx(f["metrics"]["lambda_rms_m"], abs=1e-9)
    assert doc["_alignment"] == {**doc["_alignment"], "start_s": 1.0, "start_detected": False, "start_from": "given"}
    assert cli.main([*argv, "--controller", "recovery"]) == 2
    assert "has no controller column" in capsys.readouterr().err


def test_doubtful_alignments_are_written_with_warnings(flown, tmp_path):
    s, f, folder = flown
    cols = lambda a: {"t": a[0], "x": a[1][:, 0], "y": a[1][:, 1], "z": a[1][:, 2]}  # noqa: E731
    # The log begins 1 s into the motion (t0 = 2 s): no start before it is admissible, and the
    # detection is pressed against the edge.
    late = f["t"] >= 3.0
    pacsv.write_csv(pa.table(cols((f["t"][late], f["position"][late]))), tmp_path / "late.csv")
    r = evaluate.evaluate(tmp_path / "late.csv", s)
    assert any("at the edge of the starts the log admits" in w for w in r["warnings"]), r["warnings"]
    # A frame 1 m off without --origin: a poor fit.
    pacsv.write_csv(pa.table(cols((f["t"], f["position"] + [1.0, 0.0, 0.0]))), tmp_path / "off.csv")
    r = evaluate.evaluate(tmp_path / "off.csv", s, start=0.0)
    assert [w for w in r["warnings"] if "m RMS from its schedule" in w] and r["alignment_rms_m"] > 0.9
    # Half the flight: a part of the scenario.
    half = f["t"] < 0.5 * s.duration
    pacsv.write_csv(pa.table(cols((f["t"][half], f["position"][half]))), tmp_path / "half.csv")
    r = evaluate.evaluate(tmp_path / "half.csv", s, start=0.0)
    assert r["warnings"] == [f"the log covers 0.00 to {f['t'][half][-1]:.2f} s of the scenario's 0 to {s.duration:g} s"]
    # A good log has none.
    assert evaluate.evaluate(folder / "flight.ulg", s, start=0.0)["warnings"] == []


@pytest.mark.slow
def test_the_folder_holding_the_log_is_not_an_out_folder(flown, tmp_path, capsys):
    s, _, folder = flown
    out = tmp_path / "run"
    assert cli.main(["run", str(folder / "scenario.toml"), "--out", str(out), "--controllers", "tracking"]) == 0
    argv = ["evaluate", str(out / "flights.parquet"), "--scenario", str(folder / "scenario.toml"), "--out", str(out)]
    assert cli.main(argv) == 2
    assert "holds the log being evaluated (flights.parquet)" in capsys.readouterr().err
    assert (out / "flights.parquet").is_file()


@pytest.mark.parametrize("start", ["a", float("nan"), float("inf"), [0.0, 1.0]])
def test_a_start_that_is_no_finite_time_is_refused_naming_it(flown, start):
    s, _, folder = flown
    with pytest.raises(dqmr.ScenarioError, match=r"start = .*: expected (a finite number|numbers)"):
        evaluate.evaluate(folder / "flight.ulg", s, start=start)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"log_path": 5}, r"log_path = 5: expected the path of a flight log \(a str or a pathlib.Path\)"),
        ({"scenario": 5}, r"scenario = 5: expected the path of a scenario file, or a bundled name"),
        ({"origin": [1.0, 2.0]}, r"origin = \[1.0, 2.0\]: expected 3 numbers"),
        ({"frame": "enu"}, r"flight.ulg: a ULog is PX4's, in NED/FRD: frame = 'enu' does not apply"),
    ],
)
def test_an_argument_that_is_not_what_evaluate_takes_is_named(flown, kwargs, message):
    s, _, folder = flown
    with pytest.raises(ValueError, match=message):
        evaluate.evaluate(**{"log_path": folder / "flight.ulg", "scenario": s, **kwargs})


def test_a_ulog_of_a_quadrotor_gives_back_its_flights_metrics(tmp_path):
    # PX4's X500 flown by maneuver regulation on SE(3) through the paper's hold, written as a PX4
    # ULog (NED/FRD, float32) and scored against its scenario: the flight's own λ, Δ and metrics,
    # as for the hexarotor, the bound included (the thrust model's, a quadrotor turning its thrust).
    s = dqmr.Scenario.bundled("paper-quadrotor")
    f = s.fly("se3-regulation")
    write_ulog(tmp_path / "x500.ulg", px4_topics(f["t"], *to_px4(f["position"], f["attitude"], f["velocity"])))
    r = evaluate.evaluate(tmp_path / "x500.ulg", s, start=0.0)
    np.testing.assert_allclose(r["lambda"], f["lambda"], atol=1e-5)
    np.testing.assert_allclose(r["delta"], f["delta"], atol=1e-5)
    assert f["metrics"]["catch_up_bound_s"] > 0.0
    assert_same_metrics(r["metrics"], f["metrics"], s.control_dt, lengths=1e-5)
