"""What a long path costs and measures: `lemniscate-heading` with a 5 s hold from 9 s, a 1.4 m/s
wind and 30 s of flight, on paths of 41.89 s (the bundled two eights) to 10⁸ s, flown by PD
tracking (which cuts across after the hold, so its foot points ask the whole path) and maneuver
regulation.

    .venv/bin/python tools/long_paths.py

Prints one markdown row per path and controller: the time to build the scenario (its
controllers included: recovery-optimal's grid holds at most 100,000 intervals), to fly and
measure, and the metrics that depend on the path (the bound, λ max, Δ final).
"""

import copy
import time

import dqmr


def scenario(duration: float) -> dqmr.Scenario:
    spec = copy.deepcopy(dqmr.Scenario.bundled("lemniscate-heading").resolved)
    spec["duration"] = 30.0
    spec["path"]["duration"] = duration
    spec["disturbances"] = [{"kind": "hold", "start": 9.0, "duration": 5.0}, {"kind": "wind", "velocity": [1.4, 0.0, 0.0]}]
    return dqmr.Scenario(spec)


def main() -> None:
    print("| path, s | build, s | controller | fly and measure, s | bound, s | λ max, m | Δ final, m |")
    print("|---|---|---|---|---|---|---|")
    for duration in (41.89, 1e3, 1e4, 1e5, 1e6, 1e8):
        start = time.perf_counter()
        built = scenario(duration)
        build = time.perf_counter() - start
        for controller in ("tracking", "regulation"):
            start = time.perf_counter()
            m = built.fly(controller)["metrics"]
            fly = time.perf_counter() - start
            row = (
                f"{duration:g}",
                f"{build:.2f}",
                controller,
                f"{fly:.2f}",
                f"{m['catch_up_bound_s']:.4f}",
                f"{m['lambda_max_m']:.5f}",
                f"{m['delta_final_m']:.5f}",
            )
            print("| " + " | ".join(row) + " |", flush=True)


if __name__ == "__main__":
    main()
