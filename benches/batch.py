"""Throughput of the batch API (``dqmr.fly_many``) on flights like the sweep's: the paper's scenario
with 5 mm of sensor noise, ``--holds`` hold lengths from 1 to 10 s (one family per controller:
their flights share the start up to each release) × the five controllers of the Monte Carlo
sweep. Against the baseline of the same flights each in a call of its own on one thread (no
family, no pool), all timed in this process; medians of ``--samples`` timed runs. Checks first
that every way gives every flight the same metrics.

    .venv/bin/python benches/batch.py [--samples 5] [--holds 10]
"""

from __future__ import annotations

import argparse
import copy
import os
import time

import numpy as np

import dqmr

CONTROLLERS = ["tracking", "regulation", "recovery", "recovery-paper", "recovery-optimal"]


def flights(holds: int) -> tuple[list[dqmr.Scenario], list[str]]:
    """The flights of one seed of the Monte Carlo sweep, ordered as the sweep batches them."""
    base = dqmr.Scenario.paper().resolved
    base["sensor_noise"]["position"] = 0.005
    scenarios, names = [], []
    for name in CONTROLLERS:
        for d in np.linspace(1.0, 10.0, holds):
            spec = copy.deepcopy(base)
            spec["disturbances"][0]["duration"] = float(d)
            scenarios.append(dqmr.Scenario(spec))
            names.append(name)
    return scenarios, names


def metrics(results: list[dict]) -> list[dict]:
    return [r["metrics"] for r in results]


def median_seconds(run, samples: int) -> float:
    times = []
    for _ in range(samples):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=5)
    parser.add_argument("--holds", type=int, default=10)
    args = parser.parse_args()
    scenarios, names = flights(args.holds)
    pairs = list(zip(scenarios, names))

    def alone():
        return [dqmr.fly_many([s], [c], threads=1)[0] for s, c in pairs]

    ways = {
        "each alone, one `fly_many` call per flight, 1 thread (baseline)": alone,
        "`Scenario.fly` one by one (whole log into Python)": lambda: [s.fly(c) for s, c in pairs],
        "`fly_many`, metrics only, 1 thread (families)": lambda: dqmr.fly_many(scenarios, names, threads=1),
        "`fly_many`, metrics only, 2 threads": lambda: dqmr.fly_many(scenarios, names, threads=2),
        '`fly_many`, keep="full", 2 threads (each flight alone)': lambda: dqmr.fly_many(scenarios, names, keep="full", threads=2),
    }
    reference = metrics(alone())
    for label, run in ways.items():
        got = [{k: v for k, v in r["metrics"].items() if k in reference[0]} for r in run()]
        if got != reference:
            raise SystemExit(f"{label}: metrics differ from the flights flown alone")
    base = median_seconds(alone, args.samples)
    print(f"cores: {os.cpu_count()}; {len(pairs)} flights of {scenarios[0].duration:.0f} s")
    print("| way | median | × baseline speed |")
    print("| --- | ---: | ---: |")
    for label, run in ways.items():
        t = base if run is alone else median_seconds(run, args.samples)
        print(f"| {label} | {t:.3f} s | {base / t:.2f} |")


if __name__ == "__main__":
    main()
