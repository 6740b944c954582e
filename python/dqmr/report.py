"""Writes a flown scenario to disk: metrics.json, the logs (Parquet, or CSV on request), the
scenario as flown, the figures, a manifest of it all, and a table for the terminal.

An out folder holds one run: :func:`prepare` empties a folder of an earlier run (the files its
manifest lists) and refuses one that holds anything else.
"""

from __future__ import annotations

import datetime
import json
import sys
from pathlib import Path

import numpy as np

from . import _core, logs, plots, provenance

#: The list of what an out folder holds, written last.
MANIFEST = "manifest.json"

#: What each file of a run is, by name or suffix, for the manifest.
_WHAT = {
    "metrics.json": "the metrics of each flight, the scenario's summary and the provenance",
    "scenario.toml": "the scenario as flown, every default written out (dqmr run it again)",
    "flights.parquet": "every flight's log, one row per control step, a controller column (dqmr.logs.columns)",
    "bound.json": "the time-optimal catch-up bound after the last hold, and each flight's ratio to it",
    "compare.json": "how far the native and MuJoCo flights are apart",
    ".csv": "one flight's log, one row per control step (dqmr.logs.columns)",
    ".mcap": "every flight for Foxglove and PlotJuggler: poses, the path, rotor speeds, λ, Δ (docs/viewers.md)",
    ".png": "a figure",
    ".pdf": "a figure, vector",
}


def _listed(manifest: Path) -> set[str]:
    """The files an earlier run's ``manifest`` lists: names of files in its own folder, each a
    plain name (no folder, no ``..``, not absolute), or the manifest is refused, named."""
    try:
        doc = json.loads(manifest.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{manifest}: expected the JSON manifest of a dqmr run, got text that does not parse ({e})") from None
    files = doc.get("files") if isinstance(doc, dict) else None
    if not isinstance(files, dict):
        raise ValueError(
            f'{manifest}: expected a JSON object whose "files" is an object of file names, got {type(files).__name__}'
        )
    for name in files:
        if not name or Path(name).name != name or name in (".", "..", MANIFEST):
            raise ValueError(
                f"{manifest}: files[{name!r}]: expected the name of a file in {manifest.parent} (no folder, no '..')"
            )
    return set(files)


def prepare(out: Path) -> Path:
    """``out`` ready for one run: created, or emptied of an earlier run's files (those its
    manifest lists, by plain name in the folder itself); a folder holding anything else, or a
    manifest that is damaged or names a file elsewhere, is refused before anything flies."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out}: expected a folder, got a file")
    if out.exists():
        manifest = out / MANIFEST
        listed = _listed(manifest) if manifest.is_file() else set()
        others = sorted(p.name for p in out.iterdir() if p.name not in listed and p.name != MANIFEST)
        if others:
            shown = ", ".join(others[:5]) + (", ..." if len(others) > 5 else "")
            raise ValueError(
                f"--out {out}: holds files no dqmr run wrote ({shown}): expected an empty folder, a new one, "
                "or the folder of an earlier run (its manifest.json lists what it may replace)"
            )
        for name in listed:
            if (out / name).is_file() and not (out / name).is_symlink():
                (out / name).unlink()
        manifest.unlink(missing_ok=True)
    out.mkdir(parents=True, exist_ok=True)
    return out


def write_manifest(out: Path, written: list[Path], scenario=None) -> Path:
    """``manifest.json``: the command, dqmr's version and build, the time, and each file written
    with its size and what it is."""
    files = {}
    for p in written:
        what = _WHAT.get(p.name) or _WHAT.get(p.suffix, "")
        files[p.name] = {"bytes": p.stat().st_size, "what": what}
    doc = {
        "command": ["dqmr", *sys.argv[1:]] if Path(sys.argv[0]).stem in ("dqmr", "__main__", "cli") else None,
        "dqmr": provenance.version(),
        "build": provenance.build(),
        "created": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "scenario": None if scenario is None else scenario.name,
        "files": files,
    }
    (out / MANIFEST).write_text(json.dumps(doc, indent=2) + "\n")
    return out / MANIFEST


def _resolved(flight: dict) -> dict:
    """The scenario a flight flew, every default written out (its provenance), or {}."""
    return (flight.get("provenance") or {}).get("scenario") or {}


def observed(flight: dict, name: str) -> str:
    """Whether the flight's controller flew with the disturbance observer (``[observer]
    controllers`` of the resolved scenario in its provenance): "yes", "no", or "-" for a
    controller of one's own or a flight without its scenario."""
    observer = _resolved(flight).get("observer")
    if observer is None or name not in _core.CONTROLLERS:
        return "-"
    names = observer["controllers"]
    return "yes" if name in _core.OBSERVING and ("all" in names or name in names) else "no"


#: |Δ| under this, m, is on schedule (the core's threshold of "back on schedule").
ON_SCHEDULE = _core.ON_SCHEDULE

#: How close the TOPP bound is to its converged value (docs/topp.md, "A bound you can quote"): a
#: flight back sooner by more than this left the path; within it, it met the bound.
BOUND_ACCURACY = 0.005

#: A flight that stood still behind its schedule for longer than this, s, says so under the table
#: (and never arriving, is "stalled").
STALL_S = _core.STALL_S


def table(flights: dict) -> str:
    """The main metrics as a fixed-width table."""
    head = (
        f"{'controller':16} {'λ max after release [m]':>23} {'λ rms [m]':>9} {'Δ max [m]':>9} {'Δ final [m]':>11} "
        f"{'back on schedule [s]':>20} {'TOPP bound [s]':>14} {'ratio':>6} {'done at [s]':>11} {'skipped [m]':>11} "
        f"{'saturated':>9} {'attitude rms [deg]':>18} {'observer':>8}"
    )
    lines = [head, "-" * len(head)]
    fmt = lambda v: "never" if v is None else f"{round(v, 3) + 0.0:.3f}"  # noqa: E731 (no "-0.000")
    for name, f in flights.items():
        m = f["metrics"]
        back, bound = m["delta_recovery_time_s"], m.get("catch_up_bound_s")
        # Sooner than the bound is not possible along the path: such a flight cut across it. One
        # that ran ahead did not catch up with its schedule but overtook it.
        ahead = m["ahead_max_after_release_m"] >= ON_SCHEDULE
        ratio = (
            "-"
            if back is None or not bound
            else f"{back / bound:.2f}" + ("*" if back < (1.0 - BOUND_ACCURACY) * bound else "") + ("^" if ahead else "")
        )
        lines.append(
            f"{name:16} {fmt(m['lambda_max_after_release_m']):>23} {fmt(m['lambda_rms_m']):>9} "
            f"{fmt(m['delta_max_m']):>9} {fmt(m['delta_final_m']):>11} {fmt(back):>20} "
            f"{'-' if bound is None else f'{bound:.2f}':>14} {ratio:>6} {fmt(m['completion_time_s']):>11} "
            f"{fmt(m['path_skipped_m']):>11} {m['saturated_fraction']:>9.1%} {m['attitude_error_rms_deg']:>18.2f} {observed(f, name):>8}"
        )
        if "*" in ratio:
            lines.append(
                f"  * back on schedule sooner than the time-optimal bound allows along the path: it left the path "
                f"(skipped {m['path_skipped_m']:.2f} m, λ max after release {m['lambda_max_after_release_m']:.2f} m)"
            )
        if ratio.endswith("^"):
            lines.append(
                f"  ^ ran up to {m['ahead_max_after_release_m']:.2f} m ahead of its schedule after the release: "
                "back on schedule is when it fell back, not a catch-up to compare with the bound"
            )
        if f["error"]:
            lines.append(f"  stopped ({f['status']}): {f['error']}")
        first = m.get("delta_first_on_schedule_s")
        if first is not None and back is not None and back > first:  # equal unless it fell behind again
            share = f" ({first / bound:.2f}× the bound)" if bound else ""
            lines.append(f"  first on schedule {first:.2f} s after the release{share}, then behind it again")
        if m["stalled_s"] > STALL_S:
            lines.append(f"  stalled: {m['stalled_s']:.1f} s behind its schedule without moving along the path")
        margin = (m.get("catch_up_bound_lo"), m.get("catch_up_bound_hi"))
        lo, hi = _resolved(f).get("topp", {}).get("margin", (None, None))
        if margin[0] is not None and list(margin) != [lo, hi]:
            lines.append(
                f"  TOPP bound within the rotor range [{margin[0]:g}, {margin[1]:g}]: its state at the release has no catch-up "
                f"within the [topp] margin [{lo:g}, {hi:g}]"
            )
        if m["beyond_margin_s"] > 0:
            lines.append(
                f"  planned beyond the rotor margin for {m['beyond_margin_s']:.1f} s, where the margin (less its reserve) "
                "could not keep the schedule's pace"
            )
        if m["below_pace_s"] > 0:
            lines.append(
                f"  below the schedule's pace for {m['below_pace_s']:.1f} s, where not even the whole rotor range could keep it"
            )
    return "\n".join(lines)


def _finite(value):
    """``value`` with every non-finite float as None: JSON has no NaN or Infinity, and a metric
    that is not a number is not one (the flight's ``error`` says why)."""
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not np.isfinite(value):
        return None
    return value


def write(
    flights: dict,
    scenario,
    out: Path,
    format: str = "parquet",
    log_rate: float | None = logs.LOG_RATE_HZ,
    figure_size=None,
) -> list[Path]:
    """metrics.json, scenario.toml, the logs (``flights.parquet``, or ``<controller>.csv`` with
    ``format="csv"``; ``log_rate`` rows a second, None for every control step), the figures (at
    ``figure_size``, :func:`dqmr.plots.figure_size`; the attitude errors for a vehicle that is not
    fully actuated, the phase plane where a flight has a bound) and the manifest under ``out`` (see
    :func:`prepare`); returns what was written."""
    step = logs.every(log_rate, scenario.control_dt)
    metrics = {name: f["metrics"] for name, f in flights.items()}
    summary = {
        "scenario": scenario.name,
        "mu_max": scenario.mu_max,
        "nominal_end_time_s": scenario.nominal_end_time,
        "hold_windows_s": scenario.hold_windows,
        "status": {name: f["status"] for name, f in flights.items()},
    }
    # Every flight of one call shares the scenario; the plant is each flight's own.
    first = next(iter(flights.values()), {})
    origin = {**first.get("provenance", {}), "plant": {name: f.get("provenance", {}).get("plant") for name, f in flights.items()}}
    written = [out / "metrics.json", out / "scenario.toml"]
    doc = _finite({**metrics, "_scenario": summary, "_provenance": origin})
    (out / "metrics.json").write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    (out / "scenario.toml").write_text(scenario.resolved_toml())
    written += logs.write(flights, scenario.path, out, format, step)
    size = figure_size
    written += plots.save(plots.fig2_paths(flights, scenario, size=size), out, "fig2_paths")
    bound = plots.own_bound(flights, scenario)  # one flight's own bound for both figures
    written += plots.save(plots.fig3_metrics(flights, scenario, bound=bound, size=size), out, "fig3_metrics")
    written += plots.save(plots.rotor_speeds(flights, scenario, size=size), out, "rotor_speeds")
    if not scenario.vehicle.is_fully_actuated:  # a vehicle off its path's attitude by degrees
        written += plots.save(plots.attitude_errors(flights, scenario, size=size), out, "attitude_errors")
    if bound is not None:
        written += plots.save(plots.phase_plane(flights, scenario, bound=bound, size=size), out, "phase_plane")
    return [*written, write_manifest(out, written, scenario)]
