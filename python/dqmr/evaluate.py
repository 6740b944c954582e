"""Scores a flight log from anywhere (a PX4 ULog, a CSV or Parquet table, dqmr's own logs)
against a scenario with the paper's metrics λ (34) and Δ (35): read, put in dqmr's frames
(ENU world, FLU body), aligned with the scenario's clock, measured by the core
(:func:`dqmr.metrics.flight_metrics`), written out like a run (docs/flight-logs.md).

>>> import numpy as np, dqmr
>>> from dqmr import evaluate
>>> r = evaluate.from_px4([[1.0, 2.0, -3.0]], [[1.0, 0.0, 0.0, 0.0]])
>>> r["positions"].tolist()   # north 1, east 2, 3 m up: x east, y north, z up
[[2.0, 1.0, 3.0]]
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from . import _core, logs, plots, provenance, report
from ._arrays import floats
from .errors import no_such_file
from .metrics import flight_metrics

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


def resample_attitude(t_from, q_from, t_to) -> np.ndarray:
    """Quaternions ``q_from`` (N, 4) at times ``t_from`` at the times ``t_to``: each sample put
    in the hemisphere of the one before (q and −q are the same attitude), the components
    interpolated linearly and normalized (nlerp), the ends held outside ``t_from``. Between
    samples 20 ms apart (PX4 logs vehicle_attitude at 50 Hz or more) nlerp departs from slerp by
    under 1e-4 rad at 2 rad/s."""
    q = np.array(q_from, dtype=float)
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
        return pacsv.read_csv(file) if file.suffix.lower() == ".csv" else pq.read_table(file)
    except Exception as err:  # pyarrow's ArrowInvalid and the like: the file, not the code
        raise ValueError(f"{file}: not a table pyarrow can read ({err})") from None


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
    file = Path(path)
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

#: Coarse scan step of :func:`detect_start`, s: well inside the basin of the right offset (the
#: schedule starts from rest, so the distance grows slowly with a wrong offset).
SCAN_STEP = 0.05
#: About this many samples of the alignment window in the coarse scan (every k-th sample).
SCAN_SAMPLES = 1000


def alignment_window(scenario) -> tuple[float, float]:
    """The part of the scenario's clock the alignment compares: from 0 to the first hold that
    starts after the motion does (a hold delays the flight on purpose, and what follows it is
    the delay the metrics measure), or to the end without one."""
    holds = [a for a, _ in scenario.hold_windows if a > scenario.t0]
    return 0.0, min(holds) if holds else scenario.duration


def alignment_rms(scenario, t, positions, start: float, window: tuple[float, float] | None = None) -> float:
    """RMS distance between ``positions`` at log times ``t`` and the schedule's positions
    α(σ(t − start)) over the log's samples in the :func:`alignment_window` (inf if none)."""
    lo, hi = alignment_window(scenario) if window is None else window
    i, j = np.searchsorted(t, start + lo), np.searchsorted(t, start + hi, side="right")
    if j <= i:
        return float("inf")
    d = positions[i:j] - scenario.path.position(scenario.s_desired(t[i:j] - start))
    return float(np.sqrt(np.mean(np.einsum("ij,ij->i", d, d))))


def admissible_starts(scenario, t) -> tuple[float, float]:
    """The starts :func:`detect_start` searches: those that put the scheduled start of motion
    (``t0``) inside the log, and the alignment window's end too where the log is long enough."""
    hi_w = alignment_window(scenario)[1]
    low, high = t[0] - scenario.t0, t[-1] - hi_w
    if high < low:  # a log shorter than the window: the start of motion inside it is enough
        high = t[-1] - scenario.t0
    return low, high


def detect_start(scenario, t, positions) -> tuple[float, float]:
    """The log time at which the scenario's clock is 0, and the :func:`alignment_rms` there: the
    offset minimizing it, by a scan every :data:`SCAN_STEP` over the offsets that put the
    scheduled start of motion (``t0``) inside the log and the alignment window's end too where
    the log is long enough, then a golden-section search within a scan step of the best."""
    t = floats("t", t)
    p = np.atleast_2d(floats("positions", positions))
    lo_w, hi_w = window = alignment_window(scenario)
    low, high = admissible_starts(scenario, t)
    if high < low:
        raise ValueError(
            f"the log spans {t[-1] - t[0]:.3f} s and holds no moment the scheduled motion could begin at "
            f"(t0 = {scenario.t0:g} s on the scenario's clock): give the start"
        )
    step = max(SCAN_STEP, (high - low) / 20_000)
    offsets = np.arange(low, high + step / 2, step)
    rate = (len(t) - 1) / max(t[-1] - t[0], 1e-9)
    k = max(1, int(rate * (hi_w - lo_w) / SCAN_SAMPLES))
    coarse = [alignment_rms(scenario, t[::k], p[::k], o, window) for o in offsets]
    best = float(offsets[int(np.argmin(coarse))])
    cost = lambda o: alignment_rms(scenario, t, p, o, window)  # noqa: E731
    a, b = max(low, best - step), min(high, best + step)
    g = (np.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = b - g * (b - a), a + g * (b - a)
    f1, f2 = cost(x1), cost(x2)
    while b - a > 1e-6:
        if f1 < f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - g * (b - a)
            f1 = cost(x1)
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + g * (b - a)
            f2 = cost(x2)
    start = 0.5 * (a + b)
    return start, cost(start)


# --- the evaluation ------------------------------------------------------------------------------

#: Above this RMS distance from its schedule over the alignment window, a log is suspect (a real
#: vehicle fits its schedule to centimetres; a wrong scenario, origin or frame to metres).
SUSPECT_FIT_M = 0.1
#: Below this share of the scenario's clock covered by the log, the metrics are of a part.
SUSPECT_COVER = 0.9


def _warnings(scenario, t, start: float, detected: bool, fit: float, tau) -> list[str]:
    """What makes the numbers doubtful: a detected start pressed against the edge of those the
    log admits (a log that began after the motion did, or in another frame), a poor fit to the
    schedule, a log covering only part of the scenario."""
    out = []
    low, high = admissible_starts(scenario, t)
    if detected and min(start - low, high - start) < SCAN_STEP:
        out.append(
            f"the detected start {start:.3f} s is at the edge of the starts the log admits ({low:.3f} to {high:.3f} s): "
            "the log may begin after the scheduled motion did, or be in another frame; give --start"
        )
    if fit > SUSPECT_FIT_M:
        out.append(
            f"the log is {fit:.3f} m RMS from its schedule over the alignment window (over {SUSPECT_FIT_M} m): "
            "check the scenario, --origin, --frame and the start"
        )
    if tau[-1] - tau[0] < SUSPECT_COVER * scenario.duration:
        out.append(f"the log covers {tau[0]:.2f} to {tau[-1]:.2f} s of the scenario's 0 to {scenario.duration:g} s")
    return out


def _sha256(file: Path) -> str:
    h = hashlib.sha256()
    with file.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def evaluate(
    log_path: str | Path,
    scenario,
    start: float | None = None,
    controller: str | None = None,
    frame: str | None = None,
    origin=None,
) -> dict:
    """The paper's metrics of the flight in ``log_path`` (:func:`read`) against ``scenario`` (a
    :class:`~dqmr.Scenario`, a bundled name or a file). ``start``: the log time at which the
    scenario's clock is 0 (s; detected by :func:`detect_start` when None, 0 for dqmr's own logs);
    ``origin``: ENU metres added to the log's positions (a PX4 local frame whose origin is not
    the scenario's). Evaluated: the samples from 0 to the scenario's duration on its clock.

    Returns ``metrics`` (as :func:`~dqmr.metrics.flight_metrics`; None for what the log cannot
    tell: rotor and thrust figures without rotor speeds, ``saturated_fraction`` without
    saturation, the catch-up bound without velocities), the arrays ``t`` (scenario clock),
    ``lambda``, ``delta``, ``s_closest``, ``s_desired``, ``position``, ``attitude`` and
    ``velocity`` (None where the log has none), ``start``, ``start_detected``, ``start_from``
    ("given", "detected" or "dqmr log"), ``alignment_rms_m`` (the fit of the alignment window at ``start``), ``alignment_window_s``,
    ``name`` (the controller picked, or the file's name) and ``log`` (where it came from)."""
    from .scenario import Scenario

    scenario = scenario if isinstance(scenario, Scenario) else Scenario.load(scenario)
    track = read(log_path, frame, controller)
    file = Path(log_path)
    t, position = track["t"], track["position"]
    if origin is not None:
        shift = floats("origin", origin)
        if shift.shape != (3,):
            raise ValueError(f"origin = {origin!r}: expected 3 numbers, x y z in metres (ENU)")
        position = position + shift
    window = alignment_window(scenario)
    if start is not None:
        how, start = "given", float(start)
    elif track.get("start") is not None:
        how, start = "dqmr log", track["start"]
    else:
        how = "detected"
    if how == "detected":
        try:
            start, fit = detect_start(scenario, t, position)
        except ValueError as err:
            raise ValueError(f"{file}: {err}") from None
    else:
        fit = alignment_rms(scenario, t, position, start, window)
    tau = t - start
    # A start given as a sample's time may land a rounding error after it: that sample is kept, at 0.
    keep = (tau >= -1e-9) & (tau <= scenario.duration + 1e-9)
    tau = np.maximum(tau, 0.0)
    if not keep.any():
        raise ValueError(
            f"{file}: no sample on the scenario's clock from 0 to {scenario.duration:g} s with start = {start:g} s "
            f"(the log runs from {t[0]:g} s to {t[-1]:g} s)"
        )
    part = lambda a: None if a is None else a[keep]  # noqa: E731
    velocity, rotors, saturated = part(track["velocity"]), part(track.get("rotor_speeds")), part(track.get("saturated"))
    m = flight_metrics(scenario, tau[keep], position[keep], velocity, rotors, saturated)
    metrics = dict(m["metrics"])
    # What the log cannot tell is None, not the core's 0 for no data.
    if rotors is None:
        metrics.update(dict.fromkeys(("mean_total_thrust_n", "rotor_speed_min_rad_s", "rotor_speed_max_rad_s")))
    if saturated is None:
        metrics["saturated_fraction"] = None
    source = {**track["source"], "evaluated_rows": int(keep.sum()), "origin_m": None if origin is None else shift.tolist()}
    source.update(bytes=file.stat().st_size, sha256=_sha256(file))
    return {
        "name": track.get("controller") or file.name,
        "metrics": metrics,
        "t": tau[keep],
        "lambda": m["lambda"],
        "delta": m["delta"],
        "s_closest": m["s_closest"],
        "s_desired": m["s_desired"],
        "position": position[keep],
        "attitude": part(track["attitude"]),
        "velocity": velocity,
        "start": float(start),
        "start_detected": how == "detected",
        "start_from": how,
        "alignment_rms_m": fit,
        "alignment_window_s": list(window),
        "warnings": _warnings(scenario, t, float(start), how == "detected", fit, tau[keep]),
        "log": source,
    }


def table(result: dict) -> str:
    """The alignment and the main metrics, for the terminal."""
    m, src = result["metrics"], result["log"]
    fmt = lambda v, unit: "-" if v is None else f"{round(v, 3) + 0.0:.3f} {unit}"  # noqa: E731 (no "-0.000")
    how = {"dqmr log": "dqmr's log, on the scenario's clock"}.get(result["start_from"], result["start_from"])
    window = result["alignment_window_s"]
    lines = [
        f"{result['name']}: scenario clock 0 at log time {result['start']:.3f} s ({how}; RMS distance to the schedule "
        f"{result['alignment_rms_m']:.3f} m from {window[0]:g} to {window[1]:g} s)",
        f"{src['evaluated_rows']} samples from {result['t'][0]:.3f} to {result['t'][-1]:.3f} s on the scenario's clock"
        + (f" ({src['dropped_rows']} rows without a valid position dropped)" if src["dropped_rows"] else ""),
        "",
    ]
    back, bound = m["delta_recovery_time_s"], m["catch_up_bound_s"]
    rows = [
        ("λ rms", fmt(m["lambda_rms_m"], "m")),
        ("λ max", fmt(m["lambda_max_m"], "m")),
        ("λ max after release", fmt(m["lambda_max_after_release_m"], "m")),
        ("Δ max", fmt(m["delta_max_m"], "m")),
        ("Δ final", fmt(m["delta_final_m"], "m")),
        ("back on schedule", "never" if back is None else fmt(back, "s")),
        ("TOPP bound", fmt(bound, "s")),
        ("done at", "never" if m["completion_time_s"] is None else fmt(m["completion_time_s"], "s")),
        ("path skipped", fmt(m["path_skipped_m"], "m")),
        ("saturated", "-" if m["saturated_fraction"] is None else f"{m['saturated_fraction']:.1%}"),
    ]
    lines += [f"{k:22} {v:>12}" for k, v in rows]
    lines += [f"\nwarning: {w}" for w in result["warnings"]]
    return "\n".join(lines)


def _figure_flight(result: dict) -> dict:
    """What :mod:`dqmr.plots`' figures read of a flight; attitudes NaN where the log has none
    (the attitude panels then show the schedule alone)."""
    n = len(result["t"])
    attitude = result["attitude"] if result["attitude"] is not None else np.full((n, 4), np.nan)
    keys = ("t", "lambda", "delta", "position", "s_desired")
    return {**{k: result[k] for k in keys}, "attitude": attitude}


def write(result: dict, scenario, out: Path) -> list[Path]:
    """``metrics.json`` (the metrics under the result's name, the scenario's summary, the
    alignment and the log, the provenance with the log's SHA-256), ``scenario.toml``, the
    figures ``fig3_metrics`` (λ and Δ) and ``fig2_paths``, and the manifest under ``out``
    (ready by :func:`dqmr.report.prepare`); returns what was written."""
    out = Path(out)
    summary = {
        "scenario": scenario.name,
        "mu_max": scenario.mu_max,
        "nominal_end_time_s": scenario.nominal_end_time,
        "hold_windows_s": scenario.hold_windows,
    }
    alignment = {
        "start_s": result["start"],
        "start_detected": result["start_detected"],
        "start_from": result["start_from"],
        "alignment_rms_m": result["alignment_rms_m"],
        "alignment_window_s": result["alignment_window_s"],
        "warnings": result["warnings"],
    }
    src = result["log"]
    origin = {
        "dqmr": provenance.version(),
        "build": provenance.build(),
        "scenario": scenario.resolved,
        "log": {"file": Path(src["file"]).name, "bytes": src["bytes"], "sha256": src["sha256"]},
    }
    doc = report._finite(
        {result["name"]: result["metrics"], "_scenario": summary, "_alignment": alignment, "_log": src, "_provenance": origin}
    )
    written = [out / "metrics.json", out / "scenario.toml"]
    (out / "metrics.json").write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    (out / "scenario.toml").write_text(scenario.resolved_toml())
    flights = {result["name"]: _figure_flight(result)}
    written += plots.save(plots.fig3_metrics(flights, scenario), out, "fig3_metrics")
    written += plots.save(plots.fig2_paths(flights, scenario), out, "fig2_paths")
    return [*written, report.write_manifest(out, written, scenario)]
