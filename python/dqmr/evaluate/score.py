"""A log scored against its scenario with the core's metrics, and written out like a run."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from .. import plots, provenance, report
from .._arrays import floats, number
from ..metrics import flight_metrics
from .align import _warnings, alignment_rms, alignment_window, detect_start
from .readers import read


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
    from ..scenario import Scenario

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
        how, start = "given", number("start", start)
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
    m = flight_metrics(
        scenario, tau[keep], position[keep], velocity, rotors, saturated, part(track.get("plan")), part(track["attitude"])
    )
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
        ("stalled", fmt(m["stalled_s"], "s")),
        ("path skipped", fmt(m["path_skipped_m"], "m")),
        ("attitude error rms", fmt(m["attitude_error_rms_deg"], "deg")),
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
