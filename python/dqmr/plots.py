"""Figures like the paper's Fig. 2 (paths, attitude) and Fig. 3 (λ and Δ), and rotor speeds."""

from __future__ import annotations

from pathlib import Path

import numpy as np

#: One colour per controller, the same in every figure.
COLORS = {
    "tracking": "#d62728",
    "pid": "#ff7f0e",
    "regulation": "#1f77b4",
    "regulation-30": "#17becf",
    "recovery": "#2ca02c",
    "recovery-paper": "#9467bd",
    "recovery-optimal": "#8c564b",
}
LABELS = {
    "tracking": "PD tracking",
    "pid": "PID tracking",
    "regulation": "maneuver regulation (29)",
    "regulation-30": "maneuver regulation (30)",
    "recovery": "MR + recovery",
    "recovery-paper": "MR + recovery (32) as printed",
    "recovery-optimal": "time-optimal recovery",
}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 9, "axes.grid": True, "grid.alpha": 0.3, "savefig.bbox": "tight"})
    return plt


def _shade_holds(ax, holds):
    for i, (a, b) in enumerate(holds):
        ax.axvspan(a, b, color="0.85", zorder=0, label="vehicle held" if i == 0 else None)


def _euler_deg(q):
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.degrees(np.stack([roll, pitch, yaw], axis=1))


def _save(fig, out: Path, stem: str) -> list[Path]:
    paths = [out / f"{stem}.png", out / f"{stem}.pdf"]
    fig.savefig(paths[0], dpi=160)
    fig.savefig(paths[1])
    return paths


def fig2_paths(flights: dict, scenario, out: Path) -> list[Path]:
    """3-D paths of every controller against the desired path, and attitude against its
    reference (the paper's Fig. 2)."""
    plt = _plt()
    fig = plt.figure(figsize=(11, 4.8), constrained_layout=True)
    grid = fig.add_gridspec(3, 2, width_ratios=[1.15, 1])
    ax = fig.add_subplot(grid[:, 0], projection="3d")
    path = scenario.path
    s = np.linspace(0, path.duration, 2000)
    p = path.position(s)
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color="k", lw=1.0, ls="--", label="desired path")
    for name, f in flights.items():
        q = f["position"]
        ax.plot(q[:, 0], q[:, 1], q[:, 2], color=COLORS.get(name), lw=1.1, label=LABELS.get(name, name))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("(a) paths")
    ax.legend(loc="upper left", fontsize=7)
    axes = [fig.add_subplot(grid[i, 1]) for i in range(3)]
    for name, f in flights.items():
        e = _euler_deg(f["attitude"])
        for i in range(3):
            axes[i].plot(f["t"], e[:, i], color=COLORS.get(name), lw=0.9, label=LABELS.get(name, name))
    first = next(iter(flights.values()))
    ref = _euler_deg(path.attitude(first["s_desired"]))
    for i, label in enumerate(["roll", "pitch", "yaw"]):
        axes[i].plot(first["t"], ref[:, i], color="k", lw=0.8, ls="--", label="scheduled")
        _shade_holds(axes[i], scenario.hold_windows)
        axes[i].set_ylabel(f"{label} [deg]")
    axes[0].set_title("(b) attitude")
    axes[-1].set_xlabel("time [s]")
    paths = _save(fig, out, "fig2_paths")
    plt.close(fig)
    return paths


def fig3_metrics(flights: dict, scenario, out: Path, bound: dict | None = None) -> list[Path]:
    """Δ(t) (top) and λ(t) (bottom), the hold window shaded (the paper's Fig. 3)."""
    plt = _plt()
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5.2), sharex=True, constrained_layout=True)
    for name, f in flights.items():
        top.plot(f["t"], f["delta"], color=COLORS.get(name), lw=1.1, label=LABELS.get(name, name))
        bottom.plot(f["t"], f["lambda"], color=COLORS.get(name), lw=1.1, label=LABELS.get(name, name))
    for ax in (top, bottom):
        _shade_holds(ax, scenario.hold_windows)
        ax.axvline(scenario.t0, color="0.5", lw=0.6, ls=":")
    bound = scenario.hold_bound() if bound is None else bound
    if bound is not None:
        top.axvline(
            bound["time"], color="k", lw=0.9, ls="-.", label=f"TOPP bound: on schedule {bound['after']:.2f} s after release"
        )
    top.set_ylabel("Δ, delay along the path [m]")
    bottom.set_ylabel("λ, distance to the path [m]")
    bottom.set_yscale("symlog", linthresh=1e-2)
    bottom.set_ylim(bottom=0)
    bottom.set_xlabel("time [s]")
    top.legend(fontsize=7, loc="upper right")
    paths = _save(fig, out, "fig3_metrics")
    plt.close(fig)
    return paths


def foot_point_speed(flight: dict, path) -> np.ndarray:
    """ṡ of a flight's foot point, ``v·α'/|α'|²`` at ``s_closest``: the rate at which the vehicle
    moves along the path (no differencing of the foot point, which jumps where a flight cuts
    across loops)."""
    tangent = path.position_derivatives(flight["s_closest"])[:, 1]
    return np.einsum("ij,ij->i", flight["velocity"], tangent) / np.einsum("ij,ij->i", tangent, tangent)


def phase_plane(flights: dict, scenario, out: Path | None = None, bound: dict | None = None):
    """The (s, ṡ) plane of the time-optimal bound (docs/topp.md): the maximum-velocity curve,
    the schedule, the time-optimal catch-up (``bound``, a :meth:`Scenario.catch_up_bound` dict;
    :meth:`Scenario.hold_bound` when None) and each flight's foot-point speed after the release. Writes
    ``phase_plane.png/pdf`` under ``out`` and returns the paths; returns the Figure when ``out``
    is None."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.2), constrained_layout=True)
    mvc = scenario.max_velocity_curve()
    ax.plot(mvc["s"], np.minimum(mvc["s_dot_max"], 10.0), color="k", lw=1.0, label="maximum-velocity curve")
    first = next(iter(flights.values()), None)
    release = max((b for _, b in scenario.hold_windows), default=scenario.t0)
    fastest = [1.0]
    if first is not None:
        ds = np.gradient(first["s_desired"], first["t"])
        ax.plot(first["s_desired"], ds, color="0.4", lw=1.0, ls="--", label="schedule")
        fastest.append(float(np.max(ds)))
    bound = scenario.hold_bound() if bound is None else bound
    if bound is not None:
        p = bound["profile"]
        ax.plot(p["s"], p["s_dot"], color="k", lw=1.6, ls="-.", label=f"time-optimal catch-up ({bound['after']:.2f} s)")
        fastest.append(float(np.max(p["s_dot"])))
    for name, f in flights.items():
        keep = f["t"] >= release
        ax.plot(
            f["s_closest"][keep],
            foot_point_speed(f, scenario.path)[keep],
            color=COLORS.get(name),
            lw=0.9,
            alpha=0.9,
            label=LABELS.get(name, name),
        )
    # Up to the fastest of the bound and the schedule: a flight that cuts across the path can
    # move its foot point far faster, and would flatten the rest.
    ax.set_ylim(0, 1.5 * max(fastest))
    ax.set_xlim(0, scenario.path.duration)
    ax.set_xlabel("s, path parameter [s of the nominal schedule]")
    ax.set_ylabel("ṡ [1/s]")
    ax.legend(fontsize=7, loc="upper left")
    if out is None:
        return fig
    paths = _save(fig, out, "phase_plane")
    plt.close(fig)
    return paths


def rotor_speeds(flights: dict, scenario, out: Path) -> list[Path]:
    """Rotor speeds of every controller with the rotor limits."""
    plt = _plt()
    n = len(flights)
    fig, axes = plt.subplots(n, 1, figsize=(7, 1.6 * n + 0.6), sharex=True, sharey=True, constrained_layout=True, squeeze=False)
    w_min, w_max = scenario.vehicle.speed_limits
    for ax, (name, f) in zip(axes[:, 0], flights.items()):
        ax.plot(f["t"], f["rotor_speeds"], color=COLORS.get(name), lw=0.6, alpha=0.8)
        ax.axhline(w_max.max(), color="k", lw=0.8, ls="--")
        ax.axhline(w_min.min(), color="k", lw=0.8, ls="--")
        _shade_holds(ax, scenario.hold_windows)
        ax.set_title(LABELS.get(name, name), fontsize=8, loc="left")
        ax.set_ylabel("w [rad/s]")
    axes[-1, 0].set_xlabel("time [s]")
    paths = _save(fig, out, "rotor_speeds")
    plt.close(fig)
    return paths
