"""What full actuation buys on the paper's experiment: the tilted hexarotor (`paper`) flown by
maneuver regulation and the time-optimal recovery, beside a quadrotor (`paper-quadrotor`, PX4's
X500) flown by SE(3) tracking and maneuver regulation on SE(3).

    .venv/bin/python tools/full_actuation.py

Prints one markdown row per flight: λ after the release, λ rms, Δ max, back on schedule, the
flight's TOPP bound (the pose model's for the hexarotor, the thrust model's for the quadrotor),
done at, saturated, and the attitude-profile error (`attitude_error_max_deg` / `_rms_deg`: the angle
between the vehicle's attitude and the path's at the foot point, from t0: the ±5° roll and
pitch a quadrotor cannot hold while it accelerates).
"""

import dqmr


def main() -> None:
    print(
        "| vehicle | controller | λ after release [m] | λ rms [m] | Δ max [m] | back on schedule [s] | bound [s] | done at [s] | saturated | attitude error max / rms [deg] |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for name, controllers in (("paper", ["regulation", "recovery-optimal"]), ("paper-quadrotor", ["se3", "se3-regulation"])):
        s = dqmr.Scenario.bundled(name)
        for c in controllers:
            f = s.fly(c)
            m = f["metrics"]
            back = "never" if m["delta_recovery_time_s"] is None else f"{m['delta_recovery_time_s']:.2f}"
            bound = "-" if m["catch_up_bound_s"] is None else f"{m['catch_up_bound_s']:.2f}"
            print(
                f"| {s.vehicle.name} | {c} | {m['lambda_max_after_release_m']:.3f} | {m['lambda_rms_m']:.4f} | {m['delta_max_m']:.2f} | "
                f"{back} | {bound} | {m['completion_time_s']:.2f} | {m['saturated_fraction']:.1%} | {m['attitude_error_max_deg']:.1f} / {m['attitude_error_rms_deg']:.2f} |"
            )


if __name__ == "__main__":
    main()
