"""Flight logs read into dqmr's frames (ENU world, FLU body): PX4 ULogs, CSV and Parquet tables, dqmr's own logs."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import _core, logs
from .._arrays import floats
from ..errors import ScenarioError, file_argument, no_such_file

#: The PX4 topics :func:`read_ulog` reads, and their fields.
ULOG_TOPICS = {
    "vehicle_local_position": ("timestamp", "x", "y", "z", "vx", "vy", "vz"),
    "vehicle_attitude": ("timestamp", "q[0]", "q[1]", "q[2]", "q[3]"),
}
#: Frames a table's columns may be in (:func:`read_table`).
FRAMES = ("enu", "ned")

#: A table's columns, by name: dqmr's own (:data:`dqmr.logs.POSE`, ENU/FLU) and short ones.
_DQMR = logs.POSE
_SHORT = {"t": "t", "position": ("x", "y", "z"), "attitude": ("qw", "qx", "qy", "qz"), "velocity": ("vx", "vy", "vz")}


def from_px4(positions_ned, attitudes_ned_frd=None, velocities_ned=None) -> dict:
    """PX4's NED world and FRD body as dqmr's ENU and FLU, by the core (``dqmr._core.from_px4``):
    ``positions`` and ``velocities`` (None if not given) in ENU, ``attitudes`` FLU body to ENU,
    w x y z (None if not given). ``attitudes_ned_frd``: PX4's ``vehicle_attitude.q``, FRD body
    to NED, w x y z."""
    p = np.atleast_2d(floats("positions_ned", positions_ned))
    q = None if attitudes_ned_frd is None else np.atleast_2d(floats("attitudes_ned_frd", attitudes_ned_frd))
    v = None if velocities_ned is None else np.atleast_2d(floats("velocities_ned", velocities_ned))
    # The core converts an attitude with every position; without one, identities go in and the
    # result is dropped.
    out = _core.from_px4(p, np.tile([1.0, 0.0, 0.0, 0.0], (len(p), 1)) if q is None else q, v)
    return {**out, "attitudes": None if q is None else out["attitudes"]}


def _ordered(file: Path, t: np.ndarray, field: str) -> None:
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        i = int(back[0]) + 1
        raise ValueError(f"{file}: {field}[{i}] = {t[i]:.9g} after {t[i - 1]:.9g}: expected times in increasing order")


def _track(file: Path, format: str, frame: str, time: str, t, position, attitude=None, velocity=None, **extra) -> dict:
    """A log read: rows whose time, position, velocity or attitude is not a finite number are
    dropped (PX4 logs NaN where an estimate is invalid) and counted. ``time``: the times' field,
    for the error if they go backwards."""
    t = np.asarray(t, dtype=float)
    _ordered(file, t, time)
    keep = np.isfinite(t) & np.isfinite(position).all(axis=1)
    for a in (attitude, velocity):
        if a is not None:
            keep &= np.isfinite(a).all(axis=1)
    if not keep.any():
        raise ValueError(f"{file}: no row with a finite time and position ({len(t)} rows)")
    for name, a, unit in (("position", position, "m"), ("velocity", velocity, "m/s")):
        far = np.flatnonzero(keep & (np.abs(a) > _core.MAX_COORDINATE).any(axis=1)) if a is not None else []
        if len(far):
            i = int(far[0])
            raise ValueError(
                f"{file}: row {i}: {name} = {a[i].tolist()}: expected values within ±{_core.MAX_COORDINATE:g} {unit}"
            )
    if attitude is not None:
        norm = np.linalg.norm(attitude, axis=1)
        far = np.flatnonzero(keep & ~(np.abs(norm - 1.0) < 1e-2))
        if len(far):
            i = int(far[0])
            raise ValueError(
                f"{file}: row {i}: attitude = {np.asarray(attitude)[i].tolist()}: expected a unit quaternion w, x, y, z"
            )
        attitude = attitude / norm[:, None]  # a log's rounding (float32, printed digits)
    cut = lambda a: None if a is None else np.ascontiguousarray(np.asarray(a)[keep])  # noqa: E731
    source = {"file": str(file), "format": format, "frame": frame, "rows": len(t), "dropped_rows": int((~keep).sum())}
    tail = {k: cut(v) if isinstance(v, np.ndarray) else v for k, v in extra.items()}
    return {
        "t": t[keep],
        "position": cut(position),
        "attitude": cut(attitude),
        "velocity": cut(velocity),
        **tail,
        "source": source,
    }


def _plan(file: Path, values) -> np.ndarray:
    """A dqmr log's ``plan`` column as its codes, checked."""
    codes = np.asarray(values, dtype=float)
    bad = np.flatnonzero(~np.isin(codes, (0, 1, 2)))
    if len(bad):
        i = int(bad[0])
        raise ValueError(
            f"{file}: row {i}: plan = {codes[i]!r}: expected 0 (within the margin), 1 (beyond it) or 2 (below the pace)"
        )
    return codes.astype(np.uint8)


def resample_attitude(t_from, q_from, t_to) -> np.ndarray:
    """Quaternions ``q_from`` (N, 4) at times ``t_from`` at the times ``t_to``: each sample put
    in the hemisphere of the one before (q and −q are the same attitude), the components
    interpolated linearly and normalized (nlerp), the ends held outside ``t_from``. Between
    samples 20 ms apart (PX4 logs vehicle_attitude at 50 Hz or more) nlerp departs from slerp by
    under 1e-4 rad at 2 rad/s."""
    t_from, q, t_to = floats("t_from", t_from), floats("q_from", q_from).copy(), floats("t_to", t_to)
    if t_from.ndim != 1 or len(t_from) == 0 or q.shape != (len(t_from), 4) or t_to.ndim != 1:
        raise ScenarioError(
            f"t_from {t_from.shape}, q_from {q.shape}, t_to {t_to.shape}: expected N >= 1 times, (N, 4) quaternions and M times"
        )
    for name, a in (("t_from", t_from), ("q_from", q), ("t_to", t_to)):
        if not np.isfinite(a).all():
            raise ScenarioError(f"{name}: expected finite numbers, got NaN or inf")
    if (np.diff(t_from) <= 0).any() or (np.linalg.norm(q, axis=1) == 0).any():
        raise ScenarioError("t_from, q_from: expected increasing times and non-zero quaternions")
    flips = np.einsum("ij,ij->i", q[1:], q[:-1]) < 0
    q[1:][np.cumsum(flips) % 2 == 1] *= -1  # a flip carries to every later sample
    out = np.stack([np.interp(t_to, t_from, q[:, k]) for k in range(4)], axis=1)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def read_ulog(path: str | Path) -> dict:
    """A PX4 ULog as dqmr's: ``t`` (s from the first ``vehicle_local_position`` sample),
    ``position`` and ``velocity`` (ENU, from ``vehicle_local_position``: x, y, z, vx, vy, vz in
    NED) and ``attitude`` (FLU body to ENU, from ``vehicle_attitude.q``, resampled onto the
    position times by :func:`resample_attitude`). Rows PX4 marks invalid (``xy_valid``,
    ``z_valid`` false, where logged) are dropped."""
    file = Path(path)
    try:
        from pyulog import ULog
    except ImportError:
        raise ValueError(f'{file}: reading a ULog needs pyulog (the px4 extra): pip install "dqmr[px4]"') from None
    if not file.is_file():
        raise no_such_file(file, "flight log: no such file")
    try:
        ulog = ULog(str(file), list(ULOG_TOPICS))
    except Exception as err:  # pyulog's own errors, and struct's on a truncated file
        raise ValueError(f"{file}: not a ULog file pyulog can read ({err})") from None
    topics = {}
    for name, fields in ULOG_TOPICS.items():
        sets = [d for d in ulog.data_list if d.name == name]
        if not sets:
            # The filter above hides the other topics: read again, all of them, for the message.
            logged = sorted({d.name for d in ULog(str(file)).data_list})
            raise ValueError(f"{file}: no {name} topic (the topics are: {', '.join(logged) or 'none'})")
        data = min(sets, key=lambda d: d.multi_id).data  # the first instance, as PX4's own tools
        missing = [f for f in fields if f not in data]
        if missing:
            raise ValueError(f"{file}: {name} has no field {missing[0]} (its fields are: {', '.join(data)})")
        if len(data["timestamp"]) == 0:
            raise ValueError(f"{file}: {name} has no samples")
        topics[name] = data
    lp, att = topics["vehicle_local_position"], topics["vehicle_attitude"]
    stamps = lp["timestamp"].astype(np.int64)
    t = (stamps - stamps[0]) / 1e6  # divided, not multiplied by 1e-6: 3700000 µs is 3.7 s to the last bit
    pos_ned = np.stack([lp[k] for k in "xyz"], axis=1).astype(float)
    vel_ned = np.stack([lp[k] for k in ("vx", "vy", "vz")], axis=1).astype(float)
    for flag in ("xy_valid", "z_valid"):
        if flag in lp:
            pos_ned[lp[flag] == 0] = np.nan
    t_att = (att["timestamp"].astype(np.int64) - stamps[0]) / 1e6
    _ordered(file, t_att, "vehicle_attitude.timestamp")
    q = np.stack([att[f"q[{i}]"] for i in range(4)], axis=1).astype(float)
    good = np.isfinite(q).all(axis=1) & (np.linalg.norm(q, axis=1) > 0.5)  # PX4 logs zeros before the estimator starts
    if not good.any():
        raise ValueError(f"{file}: vehicle_attitude has no valid q ({len(q)} samples)")
    q_at = resample_attitude(t_att[good], q[good], t)
    track = _track(file, "ulog", "ned", "vehicle_local_position.timestamp", t, pos_ned, q_at, vel_ned)
    enu = from_px4(track["position"], track["attitude"], track["velocity"])
    return {**track, "position": enu["positions"], "attitude": enu["attitudes"], "velocity": enu["velocities"]}


def _read_arrow(file: Path):
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    if not file.is_file():
        raise no_such_file(file, "flight log: no such file")
    try:
        table = pacsv.read_csv(file) if file.suffix.lower() == ".csv" else pq.read_table(file)
        names = table.column_names  # decoded here: a name that is not UTF-8 fails
    except Exception as err:  # pyarrow's ArrowInvalid and the like: the file, not the code
        raise ValueError(f"{file}: not a table pyarrow can read ({err})") from None
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ValueError(f"{file}: column {twice[0]} is given {names.count(twice[0])} times: expected each column once")
    return table


def read_table(path: str | Path, frame: str = "enu", controller: str | None = None) -> dict:
    """A CSV or Parquet log as dqmr's: columns ``t`` (s), ``x, y, z`` (m) and optionally
    ``qw, qx, qy, qz`` (body to world) and ``vx, vy, vz`` (m/s), in dqmr's frames
    (``frame="enu"``: ENU world, FLU body) or PX4's (``frame="ned"``: NED world, FRD body,
    converted by :func:`from_px4`). dqmr's own logs (``flights.parquet``, ``dqmr run --format
    csv``: ``t_s``, ``p_world_x_m`` ..., :func:`dqmr.logs.columns`) are read as they are, rotor
    speeds and saturation included, and are on the scenario's clock (``start`` 0). A table with
    a ``controller`` column (``flights.parquet``) holds several flights: ``controller`` picks one."""
    file = Path(path)
    if frame not in FRAMES:
        raise ValueError(f"frame = {frame!r}: expected one of {', '.join(FRAMES)}")
    table = _read_arrow(file)
    names = table.column_names
    if "controller" in names:
        flown = list(dict.fromkeys(table.column("controller").to_pylist()))
        if not flown:
            raise ValueError(f"{file}: no rows: expected a flight's log")
        if not all(isinstance(c, str) for c in flown):
            raise ValueError(f"{file}: column controller = {flown[:3]!r}: expected the names of the controllers flown")
        if controller is None and len(flown) > 1:
            raise ValueError(
                f"{file}: flights of {', '.join(map(str, flown))} (column controller): expected one picked (--controller)"
            )
        controller = flown[0] if controller is None else controller
        if controller not in flown:
            raise ValueError(
                f"{file}: controller = {controller!r}: not in its controller column (it holds {', '.join(map(str, flown))})"
            )
        import pyarrow.compute as pc

        table = table.filter(pc.equal(table.column("controller").cast("string"), controller))
    elif controller is not None:
        raise ValueError(f"{file}: controller = {controller!r}: the table has no controller column (only flights.parquet does)")
    ours = _DQMR["t"] in names
    if ours and frame == "ned":
        raise ValueError(f"{file}: dqmr's columns (t_s, p_world_x_m, ...) are in ENU: frame 'ned' is for tables of t, x, y, z")
    cols = _DQMR if ours else _SHORT
    if cols["t"] not in names:
        raise ValueError(
            f"{file}: no column t: expected t (s) with x, y, z (m), or dqmr's t_s with p_world_x_m, ... "
            f"(the columns are: {', '.join(names[:12])}{', ...' if len(names) > 12 else ''})"
        )
    world = "ENU world" if frame == "enu" else "NED world"

    def column(name: str) -> np.ndarray:
        try:
            return np.asarray(table.column(name).to_numpy(), dtype=float)
        except (TypeError, ValueError) as err:
            raise ValueError(f"{file}: column {name}: expected numbers ({err})") from None

    def group(key: str, what: str, required: bool = False) -> np.ndarray | None:
        wanted = cols[key]
        present = [c for c in wanted if c in names]
        if not present and not required:
            return None
        if len(present) < len(wanted):
            missing = next(c for c in wanted if c not in names)
            raise ValueError(f"{file}: no column {missing}: expected {', '.join(wanted)} ({what}) beside {cols['t']}")
        return np.stack([column(c) for c in wanted], axis=1)

    extra: dict = {"start": 0.0 if ours else None, "controller": controller}
    if ours:  # what dqmr's metrics.json has from the same flight: thrust, rotor extremes, saturation
        rotors = [f"w{i}_rad_s" for i in range(len(names)) if f"w{i}_rad_s" in names]
        extra["rotor_speeds"] = np.stack([column(c) for c in rotors], axis=1) if rotors else None
        extra["saturated"] = np.asarray(table.column("saturated").to_numpy(), dtype=bool) if "saturated" in names else None
        extra["plan"] = _plan(file, column("plan")) if "plan" in names else None
    track = _track(
        file,
        file.suffix.lower().lstrip("."),
        frame,
        cols["t"],
        column(cols["t"]),
        group("position", f"m, {world}", required=True),
        group("attitude", f"unit quaternion w x y z, body to {world}"),
        group("velocity", f"m/s, {world}"),
        **extra,
    )
    track["source"]["controller"] = controller
    if frame == "ned":
        enu = from_px4(track["position"], track["attitude"], track["velocity"])
        track.update(position=enu["positions"], attitude=enu["attitudes"], velocity=enu["velocities"])
    return track


def read(path: str | Path, frame: str | None = None, controller: str | None = None) -> dict:
    """A log by its suffix: ``.ulg`` (:func:`read_ulog`, PX4's NED/FRD) or ``.csv``,
    ``.parquet`` (:func:`read_table`, ``frame`` "enu" unless given)."""
    file = file_argument("log_path", path, "a flight log")
    suffix = file.suffix.lower()
    if suffix == ".ulg":
        if frame not in (None, "ned"):
            raise ValueError(f"{file}: a ULog is PX4's, in NED/FRD: frame = {frame!r} does not apply")
        if controller is not None:
            raise ValueError(f"{file}: controller = {controller!r}: a ULog holds one flight (only flights.parquet holds several)")
        return read_ulog(file)
    if suffix in (".csv", ".parquet", ".pq"):
        return read_table(file, frame or "enu", controller)
    raise ValueError(f"{file}: expected a PX4 log (.ulg) or a table (.csv, .parquet)")


# --- alignment with the scenario's clock ---------------------------------------------------------
