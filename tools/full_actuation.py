"""What full actuation buys on the paper's experiment: the tilted hexarotor (`paper`) flown by
maneuver regulation and the time-optimal recovery, beside a quadrotor (`paper-quadrotor`, PX4's
X500) flown by SE(3) tracking and maneuver regulation on SE(3).

    .venv/bin/python tools/full_actuation.py

Prints one markdown row per flight: λ after the release, λ rms, Δ max, back on schedule, done
at, saturated, and the attitude-profile error (the angle between the vehicle's attitude and the
path's at the foot point, largest and rms from t0: the ±5° roll and pitch a quadrotor cannot
hold while it accelerates).
"""

import numpy as np

import dqmr


def attitude_error_deg(flight: dict, scenario) -> np.ndarray:
    """The angle between the flown attitude and the path's at the foot point, degrees."""
    q, q_path = flight["attitude"], scenario.path.attitude(flight["s_closest"])
    return np.degrees(2 * np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", q, q_path)), 0.0, 1.0)))


def main() -> None:
    print(
        "| vehicle | controller | λ after release [m] | λ rms [m] | Δ max [m] | back on schedule [s] | done at [s] | saturated | attitude error max / rms [deg] |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for name, controllers in (("paper", ["regulation", "recovery-optimal"]), ("paper-quadrotor", ["se3", "se3-regulation"])):
        s = dqmr.Scenario.bundled(name)
        for c in controllers:
            f = s.fly(c)
            m = f["metrics"]
            err = attitude_error_deg(f, s)[f["t"] >= s.t0]
            back = "never" if m["delta_recovery_time_s"] is None else f"{m['delta_recovery_time_s']:.2f}"
            print(
                f"| {s.vehicle.name} | {c} | {m['lambda_max_after_release_m']:.3f} | {m['lambda_rms_m']:.4f} | {m['delta_max_m']:.2f} | "
                f"{back} | {m['completion_time_s']:.2f} | {m['saturated_fraction']:.1%} | {err.max():.1f} / {np.sqrt(np.mean(err**2)):.2f} |"
            )


if __name__ == "__main__":
    main()
