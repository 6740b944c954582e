"""The table of docs/control.md, "A state estimator": the paper's experiment with the strong
sensor noise of the recovery table's 3 m/s rows (1 cm, 5 mrad, 2 cm/s, 10 mrad/s) and no wind,
flown by recovery-optimal, MPCC and maneuver regulation with the noise seen as it is and through
the `[estimator]` (its defaults, or ``--jerk J``).

    .venv/bin/python tools/estimator_table.py [--jerk J]

Prints one markdown row per flight: the rotor commands' jitter after the release (the standard
deviation of their step-to-step change over √2, in ω_max²: a white jitter's own standard
deviation), the control steps after the release that saturated, and λ after the release.
"""

import argparse
import copy

import numpy as np

import dqmr

NOISE = {"position": 0.01, "attitude": 0.005, "velocity": 0.02, "rate": 0.01}


def jitter(scenario: dqmr.Scenario, flight: dict) -> float:
    """The rotor commands' jitter after the release, in ω_max²."""
    after = flight["t"] >= scenario.after_release
    w2 = (flight["rotor_commands"][after] / scenario.vehicle.speed_limits[1]) ** 2
    return float(np.diff(w2, axis=0).std() / np.sqrt(2.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--jerk", type=float, help="the estimator's jerk and angular jerk (default: its defaults)")
    args = parser.parse_args()
    estimator = {} if args.jerk is None else {"jerk": args.jerk, "angular_jerk": args.jerk}
    print("| flight | rotor command jitter | saturated after the release | λ after the release |")
    print("| --- | --- | --- | --- |")
    base = copy.deepcopy(dqmr.Scenario.paper().spec) | {"sensor_noise": NOISE}
    for label, spec in (("noise seen as it is", base), ("through the estimator", base | {"estimator": estimator})):
        scenario = dqmr.Scenario(spec)
        for controller in ("recovery-optimal", "mpcc", "regulation"):
            f = scenario.fly(controller)
            after = f["t"] >= scenario.after_release
            print(
                f"| {controller}, {label} | {jitter(scenario, f):.4f} ω_max² | {100 * f['saturated'][after].mean():.2f}% "
                f"| {1000 * f['metrics']['lambda_max_after_release_m']:.1f} mm |",
                flush=True,
            )


if __name__ == "__main__":
    main()
