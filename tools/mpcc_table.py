"""The tables of docs/control.md, "Model predictive contouring control": MPCC beside
time-optimal recovery on the paper's spiral and hold and on the recovery tests' variations (wind,
eight rotors, a push, two holds), on a helix and a lemniscate with a hold, each controller with
the disturbance observer; then MPCC's horizon and solve rate swept on the paper's experiment.

    .venv/bin/python tools/mpcc_table.py [--backend mujoco] [--sweep | --horizon STEPS]

Prints markdown rows: back on schedule / the catch-up bound from the flight's own state at its
release (ratio, and the first meeting's where the flight fell behind again), λ after the release, the control steps after the release that saturated, the
arrival against the schedule's, and the flight's wall time on this machine.
"""

import argparse
import copy
import time

import numpy as np
from recovery_table import HOLD, airframe

import dqmr

CONTROLLERS = ("recovery-optimal", "mpcc")


def observed(spec: dict) -> dict:
    spec = copy.deepcopy(spec)
    spec["observer"] = {"controllers": list(CONTROLLERS)}
    return spec


def cases() -> dict[str, dict]:
    paper = dqmr.Scenario.paper().spec
    out = {"paper: 7 s hold": observed(paper)}
    for heading, v in [(0, [1.5, 0.0, 0.0]), (135, [-1.06, 1.06, 0.0]), (270, [0.0, -1.5, 0.0])]:
        out[f"wind 1.5 m/s from {heading}°"] = observed({**paper, "disturbances": [HOLD, {"kind": "wind", "velocity": v}]})
    out["8 rotors"] = observed({**paper, "vehicle": airframe(8, 4.2)})
    s = dqmr.Scenario.paper()
    s9 = float(s.s_desired(9.0))
    tangent = np.asarray(s.path.position(s9 + 1e-4)) - np.asarray(s.path.position(s9 - 1e-4))
    push = (-8.0 * tangent / np.linalg.norm(tangent)).tolist()
    out["a push, 8 N for 1 s"] = observed(
        {**paper, "disturbances": [{"kind": "pulse", "start": 9.0, "duration": 1.0, "force": push}]}
    )
    out["two holds"] = observed(
        {**paper, "disturbances": [{**HOLD, "duration": 4.0}, {"kind": "hold", "start": 20.0, "duration": 3.0}]}
    )
    for name in ("helix-heading", "lemniscate-heading"):
        spec = dqmr.Scenario.load(name).spec
        out[f"{name}, 5 s hold at 10 s"] = observed({**spec, "disturbances": [{"kind": "hold", "start": 10.0, "duration": 5.0}]})
    return out


def row(name: str, scenario: dqmr.Scenario, flight: dict, seconds: float) -> str:
    m = flight["metrics"]
    back, bound = m["delta_recovery_time_s"], m["catch_up_bound_s"]
    t = flight["t"]
    after = t >= m["release_time_s"]
    # The schedule "arrives" where its point comes within 5 cm of the end, as a flight's completion counts.
    arrival = t[np.argmax(scenario.path.length - scenario.path.arc_length(scenario.s_desired(t)) < 0.05)]
    late = None if m["completion_time_s"] is None else m["completion_time_s"] - arrival
    fmt = lambda v, spec: "-" if v is None else format(v, spec)  # noqa: E731
    ratio = back / bound if back is not None and bound else None
    # Where the flight met its schedule and fell behind again, the meeting's ratio too.
    first = m["delta_first_on_schedule_s"]
    met = f" (first {first / bound:.2f})" if first is not None and back is not None and bound and back > first else ""
    return (
        f"| {name} | {flight['controller']} | {fmt(back, '.2f')} / {fmt(bound, '.2f')} s | {fmt(ratio, '.2f')}{met} "
        f"| {m['lambda_max_after_release_m']:.3f} m | {100 * flight['saturated'][after].mean():.2f}% "
        f"| {fmt(late, '+.2f')} s | {seconds:.1f} s |"
    )


def fly(scenario: dqmr.Scenario, controller: str, backend: str) -> tuple[dict, float]:
    start = time.perf_counter()
    flight = scenario.fly(controller, backend=backend)
    return flight, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--backend", default="native", choices=["native", "mujoco"])
    parser.add_argument("--sweep", action="store_true", help="MPCC's horizon and rate on the paper's experiment instead")
    parser.add_argument("--horizon", type=int, help="MPCC's horizon, steps, on every case (MPCC's rows only)")
    args = parser.parse_args()
    header = "| case | controller | back / bound | ratio | λ after release | saturated after release | arrival vs schedule | wall time |"
    print(header)
    print("| --- " * (header.count("|") - 1) + "|")
    if args.sweep:
        paper = observed(dqmr.Scenario.paper().spec)
        for steps, step in [(10, 0.1), (20, 0.1), (40, 0.1), (40, 0.05)]:
            for rate in (5.0, 10.0, 20.0):
                spec = {**paper, "mpcc": {"horizon": steps, "step": step, "rate": rate}}
                scenario = dqmr.Scenario(spec)
                flight, seconds = fly(scenario, "mpcc", args.backend)
                print(row(f"{steps} × {step} s at {rate:g} Hz", scenario, flight, seconds), flush=True)
        return
    for name, spec in cases().items():
        scenario = dqmr.Scenario(spec if args.horizon is None else {**spec, "mpcc": {"horizon": args.horizon}})
        for controller in CONTROLLERS if args.horizon is None else ("mpcc",):
            flight, seconds = fly(scenario, controller, args.backend)
            print(row(name, scenario, flight, seconds), flush=True)


if __name__ == "__main__":
    main()
