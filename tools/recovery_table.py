"""The table of docs/control.md, "Recovery in wind, on many rotors, after a push": the paper's
spiral and hold in a steady 1.5 m/s wind from each heading of the compass, in 3 m/s with gusts
and sensor noise (filtered by the `[estimator]`; ``--raw``: seen as it is), on eight and twelve
rotors, after a push and after two holds, flown by recovery-optimal and by maneuver regulation
with the same disturbance observer.

    .venv/bin/python tools/recovery_table.py [--backend mujoco] [--raw]

Prints one markdown row per case: back on schedule / the catch-up bound from the flight's own
state at its release (in the scenario's wind; its rotor range where the [topp] margin has no
catch-up from that state), their ratio (and the first meeting's, where the flight fell behind
again), λ after the release (regulation's),
the control steps after the release that saturated, the arrival against the schedule's, and the
longest stall. crates/dqmr/tests/it/recovery.rs holds the native cases to the targets.
"""

import argparse
import copy
import math

import numpy as np

import dqmr

HOLD = {"kind": "hold", "start": 9.0, "duration": 7.0}


def airframe(n: int, mass: float) -> dict:
    """``n`` rotors of the Neo 11's constants on a 0.3 m circle, canted ±25° about their arms."""
    c, rotors = math.radians(25.0), []
    for i in range(n):
        th, sign = 2 * math.pi * i / n, 1.0 if i % 2 == 0 else -1.0
        axis = [sign * math.sin(c) * math.sin(th), -sign * math.sin(c) * math.cos(th), math.cos(c)]
        rotors.append(
            {"position": [0.3 * math.cos(th), 0.3 * math.sin(th), 0.0], "axis": axis, "spin": "ccw" if i % 2 == 0 else "cw"}
        )
    constants = {"k_f": 1.269e-5, "k_m": 0.016754, "w_max": 1047.2, "tau_up": 0.0182, "tau_down": 0.0182, "drag": 2.0673e-4}
    return {"name": f"{n} rotors", "mass": mass, "inertia": [0.09, 0.09, 0.17], **constants, "rotors": rotors}


def cases(estimator: dict | None = None) -> dict[str, dict]:
    """The table's cases; ``estimator`` the strong-wind rows' ``[estimator]`` (None: without one)."""
    paper = dqmr.Scenario.paper()
    base = copy.deepcopy(paper.spec)
    base["observer"] = {"controllers": ["regulation", "recovery-optimal"]}

    def case(disturbances=None, **changes):
        spec = {**copy.deepcopy(base), **changes}
        if disturbances is not None:
            spec["disturbances"] = disturbances
        return spec

    out = {}
    for heading in range(0, 360, 45):
        a = math.radians(heading)
        out[f"wind 1.5 m/s from {heading}°"] = case(
            [HOLD, {"kind": "wind", "velocity": [1.5 * math.cos(a), 1.5 * math.sin(a), 0.0]}]
        )
    d = 3.0 / math.sqrt(2)
    filtered = {} if estimator is None else {"estimator": estimator}
    for sx, sy in [(1, 1), (-1, 1), (-1, -1), (1, -1)]:
        gusts = [
            {"kind": "gust", "start": 15.0, "duration": 2.0, "peak": [2.0 * sx, 1.0 * sy, 0.0]},
            {"kind": "gust", "start": 18.0, "duration": 2.0, "peak": [1.0 * sx, 2.0 * sy, 0.0]},
        ]
        hold = {"kind": "hold", "start": 9.0, "duration": 5.0}
        noise = {"position": 0.01, "attitude": 0.005, "velocity": 0.02, "rate": 0.01}
        wind = {"kind": "wind", "velocity": [sx * d, sy * d, 0.0]}
        out[f"3 m/s toward ({sx:+d}, {sy:+d}), two gusts, noise"] = case([hold, wind, *gusts], sensor_noise=noise, **filtered)
    out["8 rotors"] = case(vehicle=airframe(8, 4.2))
    out["12 rotors"] = case(vehicle=airframe(12, 4.8))
    s9 = float(paper.s_desired(9.0))
    tangent = np.asarray(paper.path.position(s9 + 1e-4)) - np.asarray(paper.path.position(s9 - 1e-4))
    push = (-8.0 * tangent / np.linalg.norm(tangent)).tolist()
    out["a push, 8 N for 1 s against the motion"] = case([{"kind": "pulse", "start": 9.0, "duration": 1.0, "force": push}])
    out["two holds, 9 s + 4 s and 20 s + 3 s"] = case(
        [{**HOLD, "duration": 4.0}, {"kind": "hold", "start": 20.0, "duration": 3.0}]
    )
    return out


def row(name: str, scenario: dqmr.Scenario, optimal: dict, regulation: dict) -> str:
    m = optimal["metrics"]
    back, bound, first = m["delta_recovery_time_s"], m["catch_up_bound_s"], m["delta_first_on_schedule_s"]
    after = optimal["t"] >= m["release_time_s"]
    # The schedule "arrives" where its point comes within 5 cm of the end, as a flight's completion counts.
    t = optimal["t"]
    arrival = t[np.argmax(scenario.path.length - scenario.path.arc_length(scenario.s_desired(t)) < 0.05)]
    late = None if m["completion_time_s"] is None else m["completion_time_s"] - arrival
    fmt = lambda v, spec: "-" if v is None else format(v, spec)  # noqa: E731
    # Where the flight met its schedule and fell behind again, the meeting the bound times too.
    met = (
        f" (first {first:.2f}: {first / bound:.2f})" if first is not None and back is not None and bound and back > first else ""
    )
    margin = [m["catch_up_bound_lo"], m["catch_up_bound_hi"]]
    within = f" in [{margin[0]:g}, {margin[1]:g}]" if margin[0] is not None and margin != list(scenario.topp_margin) else ""
    return (
        f"| {name} | {fmt(back, '.2f')} / {fmt(bound, '.2f')} s{within} | {fmt(back / bound if back and bound else None, '.2f')}{met} "
        f"| {m['lambda_max_after_release_m']:.3f} m ({regulation['metrics']['lambda_max_after_release_m']:.3f}) "
        f"| {100 * optimal['saturated'][after].mean():.2f}% | {fmt(late, '+.2f')} s | {m['stalled_s']:.2f} s |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--backend", default="native", choices=["native", "mujoco"])
    parser.add_argument("--raw", action="store_true", help="the strong-wind rows without their [estimator]")
    args = parser.parse_args()
    print(
        "| case | back / bound | ratio | λ after release (regulation's) | saturated after release | arrival vs schedule | stalled |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for name, spec in cases(None if args.raw else {}).items():
        try:
            scenario = dqmr.Scenario(spec)
        except dqmr.InfeasibleError as err:
            print(f"| {name} | refused: {err} | | | | | |")
            continue
        optimal, regulation = (scenario.fly(c, backend=args.backend) for c in ("recovery-optimal", "regulation"))
        print(row(name, scenario, optimal, regulation), flush=True)


if __name__ == "__main__":
    main()
