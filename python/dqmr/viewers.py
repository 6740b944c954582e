"""Flown scenarios as one MCAP file, for Foxglove and PlotJuggler (docs/viewers.md).

What a viewer draws is in Foxglove's own protobuf schemas, so its 3D panel shows it without
configuration: each flight's pose (``/<controller>/pose``) and body frame (``/tf``), the pose the
schedule asks for (``/desired/pose``) and the desired path as a line (``/path``). What one plots is
JSON with a JSON Schema, which both viewers read field by field: each flight's rotor speeds
(``/<controller>/rotors``) and λ, Δ, τ, τ*, ρ, μ (``/<controller>/metrics``). A message's time is
the flight's, from t = 0, in nanoseconds; the numbers are the log's (:func:`dqmr.logs.columns`)::

    flights = scenario.run()
    viewers.write_mcap(flights, scenario, "out/paper.mcap")
"""

from __future__ import annotations

import heapq
import json
import math
from collections.abc import Callable, Iterator
from operator import itemgetter
from pathlib import Path

import numpy as np

from . import logs, provenance

#: Spacing of the points of the path's line along its arc, m (the chord leaves a 1 m radius by 12 µm).
PATH_STEP_M = 0.01

#: The JSON Schema of ``/<controller>/rotors``.
ROTORS_SCHEMA = {
    "title": "dqmr.Rotors",
    "type": "object",
    "properties": {
        "speeds": {"type": "array", "items": {"type": ["number", "null"]}, "description": "rotor speeds, rad/s"},
        "commands": {"type": "array", "items": {"type": ["number", "null"]}, "description": "rotor speed commands, rad/s"},
    },
}

#: The scalar fields of ``/<controller>/metrics``: name, the log's column (None: ‖μ‖, computed
#: here), what it is. null where the log has NaN: a value the controller has not got, such as
#: tracking's τ* (JSON has no NaN).
METRICS = (
    ("lambda", "lambda_m", "λ, distance from the vehicle to the path, m (34)"),
    ("delta", "delta_m", "Δ, delay along the path behind the schedule, m (35)"),
    ("tau", "tau_s", "τ, the schedule's time of the reference's path point, s"),
    ("tau_star", "tau_star_s", "τ*, the schedule's time of the vehicle's own path point, s (28)"),
    ("rho", "rho", "ρ, the recovery term: 0 maneuver regulation, 1 tracking (32)"),
    ("s_ref", "s_ref_s", "path parameter the controller steers to, s"),
    ("s_ref_dot", "s_ref_dot", "its rate"),
    ("s_desired", "s_desired_s", "path parameter of the schedule σ(t), s"),
    ("s_closest", "s_closest_s", "path parameter of the nearest path point, s"),
    ("mu_norm", None, "‖μ‖, the linearizing input's norm in the chart in use (docs/model.md)"),
)

#: The JSON Schema of ``/<controller>/metrics``.
METRICS_SCHEMA = {
    "title": "dqmr.Metrics",
    "type": "object",
    "properties": {
        **{name: {"type": ["number", "null"], "description": what} for name, _, what in METRICS},
        "mu": {"type": "array", "items": {"type": ["number", "null"]}, "description": "μ, the linearizing input (6)"},
        "saturated": {"type": "boolean", "description": "a rotor at its limit"},
        "held": {"type": "boolean", "description": "the vehicle held by a hold disturbance"},
        "plan": {
            "type": "integer",
            "description": "where the time-optimal governor planned the step: 0 within the rotor margin, "
            "1 beyond it at the schedule's pace, 2 below the pace (dqmr::control::Plan)",
        },
    },
}

_Messages = Iterator[tuple[int, int, bytes]]  # (time in ns, channel, data), in time order


def check(every: int = 1) -> None:
    """What :func:`write_mcap` needs, checked before anything flies: the viewers extra, and a
    row step ``every`` of 1 or more."""
    if not isinstance(every, int) or isinstance(every, bool) or every < 1:
        raise ValueError(f"every = {every!r}: expected a whole number of log rows >= 1")
    try:
        import foxglove_schemas_protobuf  # noqa: F401
        import mcap  # noqa: F401
        import mcap_protobuf  # noqa: F401
    except ImportError as err:
        raise ValueError(
            f'MCAP needs the viewers extra (mcap, mcap-protobuf-support, foxglove-schemas-protobuf): pip install "dqmr[viewers]" ({err})'
        ) from None


def path_points(path) -> np.ndarray:
    """The path's positions (N, 3) every :data:`PATH_STEP_M` of arc length, both ends included:
    evenly spaced along the line whatever the schedule's speed."""
    n = max(2, math.ceil(path.length / PATH_STEP_M) + 1)
    return path.position(path.parameter_at_length(np.linspace(0.0, path.length, n)))


def _ns(t: np.ndarray) -> np.ndarray:
    """Times in s as whole nanoseconds, MCAP's clock."""
    return np.rint(t * 1e9).astype(np.int64)


def _rows(*columns: np.ndarray, convert: Callable[[np.ndarray], list] = np.ndarray.tolist) -> Iterator[tuple]:
    """The rows of ``columns`` as Python values, ``convert``-ed a block of rows at a time: all at
    once, the series of the paper's six flights, which are written together, took 330 MB more."""
    block = 4096
    for start in range(0, len(columns[0]), block):
        yield from zip(*(convert(c[start : start + block]) for c in columns))


class _Channels:
    """A writer's channel per topic, each schema registered once: a protobuf message class
    (with its FileDescriptorSet), or a JSON Schema (a dict with a title)."""

    def __init__(self, writer):
        self.writer, self.schemas, self.ids = writer, {}, {}

    def __call__(self, topic: str, schema) -> int:
        from mcap.well_known import MessageEncoding, SchemaEncoding
        from mcap_protobuf.schema import register_schema

        if topic not in self.ids:
            if isinstance(schema, dict):
                name, encoding = schema["title"], MessageEncoding.JSON
                if name not in self.schemas:
                    data = json.dumps(schema, ensure_ascii=False).encode()
                    self.schemas[name] = self.writer.register_schema(name, SchemaEncoding.JSONSchema, data)
            else:
                name, encoding = schema.DESCRIPTOR.full_name, MessageEncoding.Protobuf
                if name not in self.schemas:
                    self.schemas[name] = register_schema(self.writer, schema)
            self.ids[topic] = self.writer.register_channel(topic, encoding, self.schemas[name])
        return self.ids[topic]


def _poses(channel: int, t: np.ndarray, p: np.ndarray, q: np.ndarray) -> _Messages:
    """A ``foxglove.PoseInFrame`` in ``world`` per row. One message is refilled, in a quarter
    less time than a new one per row: a paper flight has 30,000 rows."""
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame

    msg = PoseInFrame(frame_id="world")
    position, orientation = msg.pose.position, msg.pose.orientation
    for ns, (x, y, z), (w, qx, qy, qz) in _rows(t, p, q):
        msg.timestamp.FromNanoseconds(ns)
        position.x, position.y, position.z = x, y, z
        orientation.w, orientation.x, orientation.y, orientation.z = w, qx, qy, qz
        yield ns, channel, msg.SerializeToString()


def _transforms(channel: int, t: np.ndarray, p: np.ndarray, q: np.ndarray, child: str) -> _Messages:
    """A ``foxglove.FrameTransform`` from ``world`` to ``child`` per row."""
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform

    msg = FrameTransform(parent_frame_id="world", child_frame_id=child)
    translation, rotation = msg.translation, msg.rotation
    for ns, (x, y, z), (w, qx, qy, qz) in _rows(t, p, q):
        msg.timestamp.FromNanoseconds(ns)
        translation.x, translation.y, translation.z = x, y, z
        rotation.w, rotation.x, rotation.y, rotation.z = w, qx, qy, qz
        yield ns, channel, msg.SerializeToString()


def _json_values(values: np.ndarray) -> list:
    """``values`` (N,) or (N, k) as Python values by row, NaN and infinities None: JSON has no
    NaN, and null is what Foxglove and PlotJuggler skip."""
    v = np.asarray(values)
    if v.dtype == bool:
        return v.tolist()
    out = v.astype(object)
    out[~np.isfinite(v)] = None
    return out.tolist()


def _json(channel: int, t: np.ndarray, fields: dict[str, np.ndarray]) -> _Messages:
    """A JSON object per row of ``fields`` (name: values by row)."""
    encode = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode
    names = list(fields)
    for ns, *values in _rows(t, *fields.values(), convert=_json_values):
        yield ns, channel, encode(dict(zip(names, values))).encode()


def _path_update(path) -> bytes:
    """A ``foxglove.SceneUpdate``: the path as one line in ``world``, kept for ever (lifetime 0)."""
    from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    update = SceneUpdate()
    entity = update.entities.add(frame_id="world", id="path")
    line = entity.lines.add(type=LinePrimitive.LINE_STRIP, thickness=2.0, scale_invariant=True)  # 2 px at any zoom
    line.pose.orientation.w = 1.0
    line.color.r, line.color.g, line.color.b, line.color.a = 0.6, 0.6, 0.6, 1.0
    for x, y, z in path_points(path).tolist():
        line.points.add(x=x, y=y, z=z)
    return update.SerializeToString()


def _flight(channels: _Channels, name: str, c: dict[str, np.ndarray]) -> list[_Messages]:
    """The messages of one flight from its log columns ``c``: pose, body frame, rotors, metrics."""
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame

    t = _ns(c["t_s"])
    p = np.stack([c[f"p_world_{a}_m"] for a in "xyz"], axis=1)
    q = np.stack([c[f"q_body_to_world_{a}"] for a in "wxyz"], axis=1)
    rotors = sum(1 for k in c if k.endswith("_cmd_rad_s"))
    mu = np.stack([c[f"mu_{i}"] for i in range(6)], axis=1)
    metrics = {key: c[col] if col else np.linalg.norm(mu, axis=1) for key, col, _ in METRICS}
    return [
        _poses(channels(f"/{name}/pose", PoseInFrame), t, p, q),
        _transforms(channels("/tf", FrameTransform), t, p, q, f"{name}/body"),
        _json(
            channels(f"/{name}/rotors", ROTORS_SCHEMA),
            t,
            {
                "speeds": np.stack([c[f"w{i}_rad_s"] for i in range(rotors)], axis=1),
                "commands": np.stack([c[f"w{i}_cmd_rad_s"] for i in range(rotors)], axis=1),
            },
        ),
        _json(
            channels(f"/{name}/metrics", METRICS_SCHEMA),
            t,
            {**metrics, "mu": mu, "saturated": c["saturated"], "held": c["held"], "plan": c["plan"]},
        ),
    ]


def write_mcap(flights: dict, scenario, path: str | Path, every: int = 1) -> Path:
    """Writes ``flights`` (as :meth:`Scenario.run` returns them) of ``scenario`` to the MCAP file
    ``path`` (its folder made if missing), every ``every``-th log row (1: all; 10 writes a paper
    flight in a tenth of the time and space); returns the path. Metadata ``dqmr`` names the
    scenario, dqmr's version and build and each stopped flight's error; the attachment
    ``scenario.toml`` is the scenario as flown (``dqmr run`` it again)."""
    check(every)
    from foxglove_schemas_protobuf.PoseInFrame_pb2 import PoseInFrame
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
    from mcap.writer import Writer

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    cols = {name: {k: v[::every] for k, v in logs.columns(f, scenario.path).items()} for name, f in flights.items()}
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(library=f"dqmr {provenance.version()} (build {provenance.build()})")
        channels = _Channels(writer)
        writer.add_message(channels("/path", SceneUpdate), 0, _path_update(scenario.path), 0)
        series = [messages for name, c in cols.items() for messages in _flight(channels, name, c)]
        if cols:  # the schedule is the scenario's, read where the longest log has it
            longest = max(cols.values(), key=lambda c: len(c["t_s"]))
            sched = np.stack([longest[f"p_sched_world_{a}_m"] for a in "xyz"], axis=1)
            attitude = scenario.path.attitude(longest["s_desired_s"])
            series.append(_poses(channels("/desired/pose", PoseInFrame), _ns(longest["t_s"]), sched, attitude))
        # In time order, the flights interleaved: a reader streaming the file plays them together.
        for ns, channel, data in heapq.merge(*series, key=itemgetter(0)):
            writer.add_message(channel, ns, data, ns)
        stopped = {f"error.{name}": f["error"] for name, f in flights.items() if f["error"]}
        writer.add_metadata(
            "dqmr", {"scenario": scenario.name, "dqmr": provenance.version(), "build": provenance.build(), **stopped}
        )
        writer.add_attachment(0, 0, "scenario.toml", "application/toml", scenario.resolved_toml().encode())
        writer.finish()
    return path
