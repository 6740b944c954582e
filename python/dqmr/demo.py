"""The demo flight: the tilted hexarotor recovers a hover pose from an offset start.

Until the paper's experiment lands, this is the longest end-to-end path through the core:
vehicle preset -> feedback linearization (20)+(25) with a PD law -> bounded allocation ->
first-order motors with limits -> RK4 on the dual-quaternion state -> log.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ._core import Vehicle, fly_pose_hold, state_from_pose


def _quat_to_euler(q: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad) of [w, x, y, z] rows, ZYX convention."""
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=1)


def run(out: Path, duration: float = 6.0) -> dict:
    """Flies the demo, writes ``hover.csv`` and ``hover.png`` into ``out``, returns a summary."""
    out.mkdir(parents=True, exist_ok=True)
    vehicle = Vehicle.preset("neo11-tilted")
    yaw0 = math.radians(30.0)
    x0 = state_from_pose([0.5, -0.3, -0.2], [math.cos(yaw0 / 2), 0.0, 0.0, math.sin(yaw0 / 2)])
    log = fly_pose_hold(vehicle, x0, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], kp=4.0, kd=4.0, duration=duration)
    t, x, p = log["t"], log["x"], log["position"]
    euler = _quat_to_euler(x[:, 0:4])
    speeds = log["rotor_speeds"]

    csv_path = out / "hover.csv"
    with csv_path.open("w", newline="") as f:
        w = csv.writer(f)
        rotor_cols = [f"w{i}_rad_s" for i in range(speeds.shape[1])]
        w.writerow(["t_s", "x_m", "y_m", "z_m", "roll_rad", "pitch_rad", "yaw_rad", *rotor_cols, "saturated"])
        for k in range(len(t)):
            w.writerow([f"{t[k]:.4f}", *(f"{v:.6g}" for v in p[k]), *(f"{v:.6g}" for v in euler[k]),
                        *(f"{v:.6g}" for v in speeds[k]), int(log["saturated"][k])])

    png_path = out / "hover.png"
    _plot(png_path, t, p, euler, speeds, vehicle)
    return {
        "csv": str(csv_path),
        "figure": str(png_path),
        "final_position_error_m": float(np.linalg.norm(p[-1])),
        "final_yaw_deg": float(np.degrees(euler[-1, 2])),
        "saturated_fraction": float(np.mean(log["saturated"])),
        "error": log["error"],
    }


def _plot(path: Path, t, p, euler, speeds, vehicle) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True, constrained_layout=True)
    for i, name in enumerate("xyz"):
        axes[0].plot(t, p[:, i], label=name)
    axes[0].set_ylabel("position [m]")
    axes[0].legend(loc="right")
    for i, name in enumerate(["roll", "pitch", "yaw"]):
        axes[1].plot(t, np.degrees(euler[:, i]), label=name)
    axes[1].set_ylabel("attitude [deg]")
    axes[1].legend(loc="right")
    axes[2].plot(t, speeds, lw=1)
    _, w_max = vehicle.speed_limits
    axes[2].axhline(w_max.max(), color="k", ls="--", lw=0.8, label="$w_{max}$")
    axes[2].set_ylabel("rotor speed [rad/s]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(loc="right")
    fig.suptitle(f"{vehicle.name}: pose hold from an offset start (PD on linearized outputs)")
    fig.savefig(path, dpi=130)
    plt.close(fig)
