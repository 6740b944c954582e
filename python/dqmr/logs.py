"""Flight logs on disk: one Parquet file for all controllers (CSV on request), one row per control
step, each column named with its frame and unit, and the desired pose and the foot point beside
the flown one.

```pycon
>>> import numpy as np, dqmr
>>> s = dqmr.Scenario({"vehicle": {"preset": "neo11-tilted"}, "duration": 1.0,
...                    "path": {"shape": "circle", "radius": 1.0, "zeta": 0.5, "duration": 5.0}})
>>> cols = columns(s.fly("tracking"), s.path)
>>> [c for c in cols if c.startswith("p_")][:3]
['p_world_x_m', 'p_world_y_m', 'p_world_z_m']
>>> bool(np.allclose(cols["p_ref_world_x_m"], s.path.position(cols["s_ref_s"])[:, 0]))
True

```
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

#: Formats :func:`write` writes.
FORMATS = ("parquet", "csv")

#: Rows a second of the logs ``dqmr run`` and ``dqmr paper`` write unless told (``--log-rate``):
#: the paper's six flights take 9.8 MB at 100 Hz, 51 MB at every 500 Hz control step. Metrics and
#: figures always come from the flight at its full rate.
LOG_RATE_HZ = 100.0

_XYZ, _WXYZ = "xyz", "wxyz"


def names(prefix: str, frame: str, unit: str, axes: str = _XYZ) -> tuple[str, ...]:
    """The columns of a vector: ``{prefix}_{frame}_{axis}_{unit}``, one per axis."""
    tail = f"_{unit}" if unit else ""
    return tuple(f"{prefix}_{frame}_{a}{tail}" for a in axes)


#: The columns of the time and the flown pose and velocity, which readers of logs look for
#: (``dqmr.evaluate``).
POSE = {
    "t": "t_s",
    "position": names("p", "world", "m"),
    "attitude": names("q", "body_to_world", "", _WXYZ),
    "velocity": names("v", "world", "m_s"),
}


def _vector(prefix: str, frame: str, unit: str, values: np.ndarray, axes: str = _XYZ) -> dict[str, np.ndarray]:
    return {name: values[:, i] for i, name in enumerate(names(prefix, frame, unit, axes))}


def every(rate_hz: float | None, control_dt: float) -> int:
    """The log keeps every how-many-th control step at ``rate_hz`` rows a second (None: every
    one); a rate above the control rate is refused."""
    if rate_hz is None:
        return 1
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError):
        raise ValueError(f"log rate = {rate_hz!r}: expected rows a second (a number), or None for every control step") from None
    if not (np.isfinite(rate) and 0.0 < rate <= 1.0 / control_dt * (1 + 1e-9)):
        raise ValueError(
            f"log rate = {rate_hz!r} Hz: expected a rate above 0 and at most the control rate, {1.0 / control_dt:g} Hz"
        )
    return max(1, round(1.0 / (rate * control_dt)))


def thinned(flight: dict, step: int) -> dict:
    """``flight`` with every ``step``-th row of its per-row arrays, the last row kept too (so the
    log ends where the flight did)."""
    rows = len(flight["t"])
    if step == 1 or rows == 0:
        return flight
    keep = np.unique(np.r_[np.arange(0, rows, step), rows - 1])
    return {k: v[keep] if isinstance(v, np.ndarray) and v.ndim >= 1 and len(v) == rows else v for k, v in flight.items()}


def columns(flight: dict, path) -> dict[str, np.ndarray]:
    """The log of one flight as named columns. Frames: ``world`` (z up) and ``body``; ``q_*``
    are unit quaternions body to world, scalar first. ``ref``: the pose the controller steered
    to (the path at ``s_ref_s``); ``sched``: the schedule's (at ``s_desired_s``); ``foot``: the
    nearest path point (at ``s_closest_s``), from which λ is measured."""
    x = flight["x"]
    ref, sched, foot = flight["s_ref"], flight["s_desired"], flight["s_closest"]

    def wrench(kind: str) -> dict[str, np.ndarray]:
        w = flight[f"wrench_{kind}"]
        return {**_vector(f"force_{kind}", "body", "N", w[:, :3]), **_vector(f"torque_{kind}", "body", "N_m", w[:, 3:])}

    out = {
        POSE["t"]: flight["t"],
        **_vector("p", "world", "m", flight["position"]),
        **_vector("q", "body_to_world", "", flight["attitude"], _WXYZ),
        **_vector("v", "world", "m_s", flight["velocity"]),
        **_vector("v", "body", "m_s", x[:, 11:14]),
        **_vector("omega", "body", "rad_s", flight["omega"]),
        **_vector("p_ref", "world", "m", path.position(ref)),
        **_vector("q_ref", "body_to_world", "", path.attitude(ref), _WXYZ),
        **_vector("p_sched", "world", "m", path.position(sched)),
        **_vector("p_foot", "world", "m", path.position(foot)),
        "s_ref_s": ref,
        "s_ref_dot": flight["s_ref_dot"],
        "s_ref_ddot_1_s": flight["s_ref_ddot"],
        "s_desired_s": sched,
        "s_closest_s": foot,
        "tau_s": flight["tau"],
        "tau_star_s": flight["tau_star"],
        "rho": flight["rho"],
        "lambda_m": flight["lambda"],
        "delta_m": flight["delta"],
        **{f"mu_{i}": flight["mu"][:, i] for i in range(6)},
        **wrench("requested"),
        **wrench("delivered"),
        "saturated": flight["saturated"].astype(bool),
        "plan": flight["plan"].astype(np.uint8),
        "held": flight["held"].astype(bool),
    }
    for i in range(flight["rotor_speeds"].shape[1]):
        out[f"w{i}_rad_s"] = flight["rotor_speeds"][:, i]
        out[f"w{i}_cmd_rad_s"] = flight["rotor_commands"][:, i]
    return out


def table(flights: dict, path, step: int = 1):
    """All flights in one ``pyarrow.Table`` (every ``step``-th control step, :func:`thinned`), a
    ``controller`` column first; the Table's metadata holds each flight's ``error``,
    ``provenance`` and ``log_every`` (JSON)."""
    import pyarrow as pa

    parts = []
    for name, flight in flights.items():
        cols = columns(thinned(flight, step), path)
        rows = len(cols["t_s"])
        parts.append(pa.table({"controller": pa.DictionaryArray.from_arrays(np.zeros(rows, np.int8), [name]), **cols}))
    joined = pa.concat_tables(parts, promote_options="permissive") if parts else pa.table({})
    meta = {
        name: {"error": f["error"], "backend": f.get("backend"), "provenance": f.get("provenance"), "log_every": step}
        for name, f in flights.items()
    }
    return joined.replace_schema_metadata({"dqmr": json.dumps(meta, default=str)})


def write(flights: dict, path, out: Path, format: str = "parquet", step: int = 1) -> list[Path]:
    """``flights.parquet`` (all flights) or one ``<controller>.csv`` each under ``out``, of every
    ``step``-th control step (:func:`thinned`)."""
    if format not in FORMATS:
        raise ValueError(f"format = {format!r}: expected one of {', '.join(FORMATS)}")
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    if format == "parquet":
        import pyarrow as pa

        t = table(flights, path, step)
        # Floats split by byte before zstd, no dictionaries of floats: 0.27 s and 51 MB for the
        # paper's six flights, against 1.3 s and 79 MB with pyarrow's defaults (BENCHMARKS.md).
        floats = [f.name for f in t.schema if pa.types.is_floating(f.type)]
        pq.write_table(
            t,
            out / "flights.parquet",
            compression="zstd",
            compression_level=1,
            use_dictionary=["controller"],
            use_byte_stream_split=floats,
        )
        return [out / "flights.parquet"]
    written = []
    for name, flight in flights.items():
        t = table({name: flight}, path, step).drop_columns(["controller"])
        pacsv.write_csv(t, out / f"{name}.csv")
        written.append(out / f"{name}.csv")
    return written


def read(file: str | Path) -> dict[str, dict[str, np.ndarray]]:
    """A ``flights.parquet`` back as ``{controller: {column: array}}``."""
    import pyarrow.parquet as pq

    t = pq.read_table(file)
    names = t.column("controller").to_numpy()
    return {
        name: {c: t.column(c).to_numpy()[names == name] for c in t.column_names if c != "controller"}
        for name in dict.fromkeys(names.tolist())
    }
