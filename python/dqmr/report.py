"""Writes a flown scenario to disk: metrics.json, one CSV log per controller, the figures, and a
table for the terminal."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from . import plots

#: Columns of the per-controller CSV: name -> (log key, column index or None).
_COLUMNS = [
    ("t_s", "t", None),
    *[(f"{a}_m", "position", i) for i, a in enumerate("xyz")],
    *[(f"q{a}", "attitude", i) for i, a in enumerate("wxyz")],
    *[(f"v{a}_m_s", "velocity", i) for i, a in enumerate("xyz")],
    *[(f"omega_{a}_rad_s", "omega", i) for i, a in enumerate("xyz")],
    ("tau_s", "tau", None),
    ("tau_star_s", "tau_star", None),
    ("rho", "rho", None),
    ("s_ref", "s_ref", None),
    ("s_ref_dot", "s_ref_dot", None),
    ("s_ref_ddot", "s_ref_ddot", None),
    *[(f"mu{i}", "mu", i) for i in range(6)],
    *[(f"req_{n}", "wrench_requested", i) for i, n in enumerate(["fx_N", "fy_N", "fz_N", "tx_Nm", "ty_Nm", "tz_Nm"])],
    *[(f"del_{n}", "wrench_delivered", i) for i, n in enumerate(["fx_N", "fy_N", "fz_N", "tx_Nm", "ty_Nm", "tz_Nm"])],
    ("saturated", "saturated", None),
    ("held", "held", None),
    ("s_desired", "s_desired", None),
    ("s_closest", "s_closest", None),
    ("lambda_m", "lambda", None),
    ("delta_m", "delta", None),
]


def write_csv(flight: dict, file: Path) -> None:
    """The log of one flight, one row per control step."""
    n = flight["rotor_speeds"].shape[1]
    cols = [(name, flight[key] if i is None else flight[key][:, i]) for name, key, i in _COLUMNS]
    cols += [(f"w{i}_rad_s", flight["rotor_speeds"][:, i]) for i in range(n)]
    cols += [(f"w{i}_cmd_rad_s", flight["rotor_commands"][:, i]) for i in range(n)]
    data = np.column_stack([np.asarray(c, dtype=float) for _, c in cols])
    with file.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([name for name, _ in cols])
        for row in data:
            w.writerow([f"{v:.9g}" for v in row])


def table(flights: dict) -> str:
    """The main metrics as a fixed-width table."""
    head = (
        f"{'controller':16} {'λ max after release':>19} {'λ rms':>8} {'Δ max':>8} {'Δ final':>9} {'back on schedule':>17} "
        f"{'TOPP bound':>10} {'ratio':>6} {'done at':>8} {'skipped':>8} {'saturated':>9}"
    )
    lines = [head, "-" * len(head)]
    fmt = lambda v, unit="": "never" if v is None else f"{v:.3f}{unit}"  # noqa: E731
    for name, f in flights.items():
        m = f["metrics"]
        back, bound = m["delta_recovery_time_s"], m.get("catch_up_bound_s")
        ratio = f"{back / bound:.2f}" if back is not None and bound else "-"
        lines.append(
            f"{name:16} {fmt(m['lambda_max_after_release_m'], ' m'):>19} {fmt(m['lambda_rms_m']):>8} "
            f"{fmt(m['delta_max_m']):>8} {fmt(m['delta_final_m']):>9} {fmt(back, ' s'):>17} "
            f"{'-' if bound is None else f'{bound:.2f} s':>10} {ratio:>6} {fmt(m['completion_time_s']):>8} "
            f"{fmt(m['path_skipped_m'], ' m'):>8} {m['saturated_fraction']:>9.1%}"
        )
        if f["error"]:
            lines.append(f"  stopped: {f['error']}")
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


def write(flights: dict, scenario, out: Path) -> list[Path]:
    """metrics.json, <controller>.csv and the figures under ``out``; returns what was written."""
    out.mkdir(parents=True, exist_ok=True)
    metrics = {name: f["metrics"] for name, f in flights.items()}
    summary = {
        "scenario": scenario.name,
        "mu_max": scenario.mu_max,
        "nominal_end_time_s": scenario.nominal_end_time,
        "hold_windows_s": scenario.hold_windows,
    }
    # Every flight of one call shares the scenario; the plant is each flight's own.
    first = next(iter(flights.values()), {})
    origin = {**first.get("provenance", {}), "plant": {name: f.get("provenance", {}).get("plant") for name, f in flights.items()}}
    written = [out / "metrics.json"]
    doc = _finite({**metrics, "_scenario": summary, "_provenance": origin})
    (out / "metrics.json").write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    for name, f in flights.items():
        write_csv(f, out / f"{name}.csv")
        written.append(out / f"{name}.csv")
    written += plots.fig2_paths(flights, scenario, out)
    bound = scenario.hold_bound()  # one TOPP bound for both figures
    written += plots.fig3_metrics(flights, scenario, out, bound=bound)
    written += plots.rotor_speeds(flights, scenario, out)
    if bound is not None:
        written += plots.phase_plane(flights, scenario, out, bound=bound)
    return written
