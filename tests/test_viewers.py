"""The MCAP file for Foxglove and PlotJuggler, read back with mcap's own reader and protobuf
decoder: every pose, frame, rotor speed and metric against the flight's log, the path's line
against the path, Foxglove's schemas, and the command line's ``--mcap``."""

from __future__ import annotations

import copy
import json
import math
import sys

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from scipy.spatial import cKDTree

import dqmr
from dqmr import cli, viewers

FLIGHTS = ["tracking", "recovery"]
ROWS_STEP = 7  # a thinned file: not a divisor of the rows, so its last row is not the log's


@pytest.fixture(scope="module")
def flown():
    """The paper's experiment cut to 10 s with a 1 s hold: tracking has no τ* (NaN), recovery has."""
    spec = copy.deepcopy(dqmr.Scenario.paper().spec)
    spec.update(duration=10.0, controllers=FLIGHTS, disturbances=[{"kind": "hold", "start": 8.0, "duration": 1.0}])
    s = dqmr.Scenario(spec)
    return s, s.run()


def read(file) -> dict:
    """Everything in ``file`` by topic: (log time, publish time, message) per message, protobuf
    decoded, JSON parsed; and the summary, metadata and attachments."""
    out: dict = {"topics": {}}
    protobuf = DecoderFactory()
    with open(file, "rb") as f:
        reader = make_reader(f)
        out["summary"] = reader.get_summary()
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if channel.message_encoding == "json":
                decoded = json.loads(message.data)
            else:
                decoded = protobuf.decoder_for(channel.message_encoding, schema)(message.data)
            out["topics"].setdefault(channel.topic, []).append((message.log_time, message.publish_time, decoded))
        out["metadata"] = {m.name: m.metadata for m in reader.iter_metadata()}
        out["attachments"] = {a.name: a.data for a in reader.iter_attachments()}
    return out


@pytest.fixture(scope="module")
def files(flown, tmp_path_factory):
    s, flights = flown
    folder = tmp_path_factory.mktemp("mcap")
    return {every: read(viewers.write_mcap(flights, s, folder / f"every{every}.mcap", every=every)) for every in (1, ROWS_STEP)}


def ns(t) -> list[int]:
    return [round(x * 1e9) for x in np.asarray(t).tolist()]


def test_topics_and_foxglove_schemas(files):
    summary = files[1]["summary"]
    by_topic = {c.topic: (c, summary.schemas[c.schema_id]) for c in summary.channels.values()}
    per_flight = {f"/{n}/{kind}" for n in FLIGHTS for kind in ("pose", "rotors", "metrics")}
    assert set(by_topic) == {"/path", "/tf", "/desired/pose", *per_flight}
    expected = {"/path": "foxglove.SceneUpdate", "/tf": "foxglove.FrameTransform", "/desired/pose": "foxglove.PoseInFrame"}
    expected |= {f"/{n}/pose": "foxglove.PoseInFrame" for n in FLIGHTS}
    for topic, name in expected.items():
        channel, schema = by_topic[topic]
        assert (schema.name, schema.encoding, channel.message_encoding) == (name, "protobuf", "protobuf")
    for topic, name in {f"/{n}/{k}": f"dqmr.{k.title()}" for n in FLIGHTS for k in ("rotors", "metrics")}.items():
        channel, schema = by_topic[topic]
        assert (schema.name, schema.encoding, channel.message_encoding) == (name, "jsonschema", "json")
        jsonschema.Draft202012Validator.check_schema(json.loads(schema.data))
    # The protobuf schema is Foxglove's own FileDescriptorSet: its fields are the published ones.
    _, pose_schema = by_topic["/tracking/pose"]
    fields = DecoderFactory().decoder_for("protobuf", pose_schema)(b"").DESCRIPTOR.fields_by_name
    assert set(fields) == {"timestamp", "frame_id", "pose"}


def test_poses_and_frames_are_the_log(flown, files):
    s, flights = flown
    topics = files[1]["topics"]
    tf = {}
    for _, _, m in topics["/tf"]:
        tf.setdefault(m.child_frame_id, []).append(m)
    assert set(tf) == {f"{n}/body" for n in FLIGHTS}
    for name, f in flights.items():
        rows = len(f["t"])
        poses = topics[f"/{name}/pose"]
        assert len(poses) == rows and len(tf[f"{name}/body"]) == rows
        assert [a for a, _, _ in poses] == [b for _, b, _ in poses] == ns(f["t"])
        assert [m.timestamp.ToNanoseconds() for _, _, m in poses] == ns(f["t"])
        assert {m.frame_id for _, _, m in poses} == {"world"}
        position = np.array([[m.pose.position.x, m.pose.position.y, m.pose.position.z] for _, _, m in poses])
        o = [m.pose.orientation for _, _, m in poses]
        np.testing.assert_array_equal(position, f["position"])
        np.testing.assert_array_equal(np.array([[q.w, q.x, q.y, q.z] for q in o]), f["attitude"])
        frames = tf[f"{name}/body"]
        assert {m.parent_frame_id for m in frames} == {"world"}
        assert [m.timestamp.ToNanoseconds() for m in frames] == ns(f["t"])
        np.testing.assert_array_equal(
            np.array([[m.translation.x, m.translation.y, m.translation.z] for m in frames]), f["position"]
        )
        np.testing.assert_array_equal(
            np.array([[m.rotation.w, m.rotation.x, m.rotation.y, m.rotation.z] for m in frames]), f["attitude"]
        )
    # The schedule's pose, from σ(t) computed here: the same for every flight.
    desired = topics["/desired/pose"]
    t = flights["tracking"]["t"]
    assert [a for a, _, _ in desired] == ns(t)
    sigma = s.s_desired(t)
    np.testing.assert_allclose(
        [[m.pose.position.x, m.pose.position.y, m.pose.position.z] for _, _, m in desired], s.path.position(sigma), atol=1e-12
    )
    np.testing.assert_allclose(
        [[m.pose.orientation.w, m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z] for _, _, m in desired],
        s.path.attitude(sigma),
        atol=1e-12,
    )


def test_the_path_line_lies_on_the_path_end_to_end(flown, files):
    s, _ = flown
    ((log_time, _, update),) = files[1]["topics"]["/path"]
    (entity,) = update.entities
    (line,) = entity.lines
    assert log_time == 0 and entity.frame_id == "world" and entity.lifetime.ToNanoseconds() == 0
    assert line.type == line.LINE_STRIP and line.pose.orientation.w == 1.0
    points = np.array([[p.x, p.y, p.z] for p in line.points])
    # Against the path sampled here, 0.1 mm apart: every point of the line is on it.
    dense = s.path.position(np.linspace(0.0, s.path.duration, 400_001))
    assert np.median(np.linalg.norm(np.diff(dense, axis=0), axis=1)) < 2e-4
    distance, _ = cKDTree(dense).query(points)
    assert distance.max() < 1e-4
    # From one end to the other, no gap wider than the step: the line is the whole path.
    np.testing.assert_allclose(points[[0, -1]], s.path.position([0.0, s.path.duration]), atol=1e-12)
    steps = np.linalg.norm(np.diff(points, axis=0), axis=1)
    assert steps.max() <= viewers.PATH_STEP_M * 1.001
    assert steps.sum() == pytest.approx(s.path.length, rel=1e-4)


def test_rotors_and_metrics_are_the_log_and_nan_is_null(flown, files):
    _, flights = flown
    topics = files[1]["topics"]
    summary = files[1]["summary"]
    schemas = {
        c.topic: json.loads(summary.schemas[c.schema_id].data) for c in summary.channels.values() if c.message_encoding == "json"
    }
    for name, f in flights.items():
        rotors, metrics = topics[f"/{name}/rotors"], topics[f"/{name}/metrics"]
        assert [a for a, _, _ in rotors] == [a for a, _, _ in metrics] == ns(f["t"])
        np.testing.assert_array_equal([m["speeds"] for _, _, m in rotors], f["rotor_speeds"])
        np.testing.assert_array_equal([m["commands"] for _, _, m in rotors], f["rotor_commands"])
        for key, column in (("lambda", "lambda"), ("delta", "delta"), ("tau", "tau"), ("rho", "rho"), ("s_ref", "s_ref")):
            values = np.array([np.nan if m[key] is None else m[key] for _, _, m in metrics])
            np.testing.assert_array_equal(values, f[column])
        # NaN in the log (tracking has no τ*) is null in the file, and only there.
        tau_star = [m["tau_star"] for _, _, m in metrics]
        nan = np.isnan(f["tau_star"])
        assert [v is None for v in tau_star] == nan.tolist()
        np.testing.assert_array_equal([v for v in tau_star if v is not None], f["tau_star"][~nan])
        np.testing.assert_array_equal([m["mu"] for _, _, m in metrics], f["mu"])
        np.testing.assert_allclose([m["mu_norm"] for _, _, m in metrics], np.linalg.norm(f["mu"], axis=1), rtol=1e-15)
        assert [m["held"] for _, _, m in metrics] == f["held"].tolist() and any(f["held"])
        assert [m["saturated"] for _, _, m in metrics] == f["saturated"].tolist()
        for _, _, m in metrics[::500]:
            jsonschema.validate(m, schemas[f"/{name}/metrics"])
        for _, _, m in rotors[::500]:
            jsonschema.validate(m, schemas[f"/{name}/rotors"])
    assert np.isnan(flights["tracking"]["tau_star"]).all() and not np.isnan(flights["recovery"]["tau_star"][1:]).any()


def test_every_nth_row_and_the_provenance(flown, files):
    s, flights = flown
    thin = files[ROWS_STEP]
    for name, f in flights.items():
        poses = thin["topics"][f"/{name}/pose"]
        assert len(poses) == math.ceil(len(f["t"]) / ROWS_STEP)
        assert [a for a, _, _ in poses] == ns(f["t"][::ROWS_STEP])
        np.testing.assert_array_equal(
            [[m.pose.position.x, m.pose.position.y, m.pose.position.z] for _, _, m in poses], f["position"][::ROWS_STEP]
        )
        np.testing.assert_array_equal([m["lambda"] for _, _, m in thin["topics"][f"/{name}/metrics"]], f["lambda"][::ROWS_STEP])
    assert thin["metadata"]["dqmr"] == {"scenario": s.name, "dqmr": dqmr.provenance.version(), "build": dqmr.provenance.build()}
    assert thin["attachments"]["scenario.toml"].decode() == s.resolved_toml()
    for every in (0, 1.5, True):
        with pytest.raises(ValueError, match="every = .*: expected a whole number of log rows >= 1"):
            viewers.write_mcap(flights, s, "unused.mcap", every=every)


def test_a_stopped_flight_is_written_up_to_where_it_stopped(tmp_path):
    s = dqmr.Scenario(
        {
            "vehicle": {"preset": "neo11-tilted"},
            "path": {"shape": "circle", "radius": 1.0, "zeta": 0.5, "duration": 4.0},
            "duration": 3.0,
            "controllers": ["tracking", "regulation"],
            "disturbances": [{"kind": "pulse", "start": 1.0, "duration": 0.3, "force": [1e15, 0, 0]}],
        }
    )
    flights = s.run()
    assert all(f["error"] for f in flights.values())
    out = read(viewers.write_mcap(flights, s, tmp_path / "deep" / "er" / "stopped.mcap"))
    for name, f in flights.items():
        assert len(out["topics"][f"/{name}/pose"]) == len(f["t"]) < 1500
        assert out["metadata"]["dqmr"][f"error.{name}"] == f["error"]
    assert len(out["topics"]["/desired/pose"]) == max(len(f["t"]) for f in flights.values())


SCENARIO = (
    '[vehicle]\npreset = "neo11-tilted"\n[timing]\nt0 = 1.0\n[path]\nshape = "circle"\nradius = 1.0\nzeta = 0.5\nduration = 4.0\n'
)


@pytest.mark.slow
def test_the_command_line_writes_it_and_lists_it_in_the_manifest(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(SCENARIO)
    out = tmp_path / "out"
    apart = tmp_path / "viewers" / "f.mcap"
    assert (
        cli.main(
            [
                "run",
                str(f),
                "--out",
                str(out),
                "--controllers",
                "regulation",
                "--mcap",
                str(apart),
                "--mcap-every",
                "10",
                "--log-rate",
                "full",
            ]
        )
        == 0
    )
    assert f"wrote {apart}" in capsys.readouterr().out
    topics = read(apart)["topics"]
    assert set(topics) == {"/path", "/tf", "/desired/pose", "/regulation/pose", "/regulation/metrics", "/regulation/rotors"}
    rows = len(dqmr.logs.read(out / "flights.parquet")["regulation"]["t_s"])
    assert len(topics["/regulation/pose"]) == math.ceil(rows / 10)
    assert "f.mcap" not in json.loads((out / "manifest.json").read_text())["files"]
    # Inside --out it is listed, so that the next run into the folder replaces it.
    inside = out / "flights.mcap"
    # MCAP has every control step unless --mcap-every thins it, whatever --log-rate the Parquet has.
    assert (
        cli.main(["run", str(f), "--out", str(out), "--controllers", "tracking", "--mcap", str(inside), "--log-rate", "full"])
        == 0
    )
    files = json.loads((out / "manifest.json").read_text())["files"]
    assert files["flights.mcap"]["bytes"] == inside.stat().st_size and "Foxglove" in files["flights.mcap"]["what"]
    assert len(read(inside)["topics"]["/tracking/pose"]) == len(dqmr.logs.read(out / "flights.parquet")["tracking"]["t_s"])
    dqmr.report.prepare(out)
    assert not inside.exists()
    # paper takes it too.
    with pytest.raises(SystemExit):
        cli.main(["paper", "--help"])
    assert "--mcap FILE" in capsys.readouterr().out


def test_without_the_viewers_extra_nothing_flies(tmp_path, capsys, monkeypatch):
    f = tmp_path / "s.toml"
    f.write_text(SCENARIO)
    monkeypatch.setitem(sys.modules, "mcap_protobuf", None)  # import mcap_protobuf now raises ImportError
    with pytest.raises(ValueError, match=r'pip install "dqmr\[viewers\]"'):
        viewers.check()
    assert cli.main(["run", str(f), "--out", str(tmp_path / "out"), "--mcap", str(tmp_path / "f.mcap")]) == 2
    err = capsys.readouterr().err
    assert "dqmr: error: MCAP needs the viewers extra" in err and "flying" not in err
    assert not (tmp_path / "out").exists() and not (tmp_path / "f.mcap").exists()
    assert cli.main(["run", str(f), "--out", str(tmp_path / "out"), "--mcap", str(tmp_path / "f.mcap"), "--mcap-every", "0"]) == 2
    assert "--mcap-every 0: expected a whole number of log rows >= 1" in capsys.readouterr().err
    assert cli.main(["run", str(f), "--out", str(tmp_path / "out"), "--mcap-every", "5"]) == 2
    assert "--mcap-every 5: applies to --mcap FILE, which is not given" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
