"""``dqmr compare``: a scenario flown by each controller on both plants, native and MuJoCo,
and how far apart the flights are (docs/mujoco.md has what to expect and why)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from . import plots

#: Metrics compared between the backends.
METRICS = ("lambda_max_after_release_m", "delta_max_m", "completion_time_s")


def differences(native: dict, mujoco: dict) -> dict:
    """Largest differences of two flights of the same controller, over the rows both logged."""
    n = min(len(native["t"]), len(mujoco["t"]))
    out = {
        "position_m": float(np.linalg.norm(native["position"][:n] - mujoco["position"][:n], axis=1).max(initial=0.0)),
        "lambda_m": float(np.abs(native["lambda"][:n] - mujoco["lambda"][:n]).max(initial=0.0)),
        "delta_m": float(np.abs(native["delta"][:n] - mujoco["delta"][:n]).max(initial=0.0)),
        "errors": [native["error"], mujoco["error"]],
    }
    for key in METRICS:
        a, b = native["metrics"][key], mujoco["metrics"][key]
        out[key] = None if a is None or b is None else float(b - a)
    return out


def run(scenario, controllers: list[str] | None = None, integrator: str = "RK4", progress=None) -> tuple[dict, dict]:
    """Flights on both backends (``{"native": {name: log}, "mujoco": {...}}``) and their
    differences by controller."""
    flights = {b: scenario.run(controllers, progress=progress, backend=b, integrator=integrator) for b in ("native", "mujoco")}
    return flights, {name: differences(flights["native"][name], flights["mujoco"][name]) for name in flights["native"]}


def table(diffs: dict) -> str:
    lines = [f"{'controller':16} {'max |Δp|':>10} {'max |Δλ|':>10} {'max |ΔΔ|':>10} {'done later':>10}", "-" * 60]
    for name, d in diffs.items():
        done = "—" if d["completion_time_s"] is None else f"{d['completion_time_s']:+.3f} s"
        lines.append(
            f"{name:16} {d['position_m'] * 1e3:>7.2f} mm {d['lambda_m'] * 1e3:>7.2f} mm {d['delta_m'] * 1e3:>7.2f} mm {done:>10}"
        )
        for backend, err in zip(("native", "mujoco"), d["errors"]):
            if err:
                lines.append(f"  {backend} stopped: {err}")
    return "\n".join(lines)


def write(flights: dict, diffs: dict, scenario, out: Path) -> list[Path]:
    """``compare.json`` and the figure ``backends`` (position difference and λ of both, over time)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.json").write_text(json.dumps(diffs, indent=2))
    plt = plots._plt()
    fig, (ax_p, ax_l) = plt.subplots(2, 1, figsize=(7.0, 5.0), sharex=True)
    for name, native in flights["native"].items():
        mj = flights["mujoco"][name]
        n = min(len(native["t"]), len(mj["t"]))
        color = plots.COLORS.get(name)
        ax_p.semilogy(
            native["t"][:n],
            np.linalg.norm(native["position"][:n] - mj["position"][:n], axis=1) + 1e-9,
            color=color,
            lw=1.0,
            label=plots.LABELS.get(name, name),
        )
        ax_l.plot(native["t"], native["lambda"], color=color, lw=1.0)
        ax_l.plot(mj["t"], mj["lambda"], color=color, lw=1.0, ls="--")
    for ax in (ax_p, ax_l):
        plots._shade_holds(ax, scenario.hold_windows)
    ax_p.set_ylabel("|p_MuJoCo − p_native| [m]")
    ax_p.legend(loc="lower right", fontsize=7)
    ax_l.set_ylabel("λ [m] (solid native, dashed MuJoCo)")
    ax_l.set_xlabel("t [s]")
    fig.suptitle(f"{scenario.name}: native against MuJoCo")
    paths = [out / "compare.json", *plots._save(fig, out, "backends")]
    plt.close(fig)
    return paths
