"""What `dqmr paper` costs beside its flights: the flights of the paper's scenario flown from
Python with their logs (the baseline), then written as `dqmr paper` writes them (metrics, logs,
figures), alternating in one process.

    .venv/bin/python tools/paper_speed.py [--rounds 5] [--log-rate HZ|full]

Prints the median of each part over the rounds and its ratio to the flights' (issue target:
writing everything at most 2.5 times the flights), and the size of what was written.
"""

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import dqmr
from dqmr import logs, plots, report


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--log-rate", default=str(logs.LOG_RATE_HZ), help="rows a second, or full")
    args = parser.parse_args()
    plots.headless()
    scenario = dqmr.Scenario.paper()
    times: dict[str, list[float]] = {"fly": [], "write": []}
    size = 0
    for _ in range(args.rounds):
        start = time.perf_counter()
        flights = scenario.run(scenario.controllers)
        times["fly"].append(time.perf_counter() - start)
        with tempfile.TemporaryDirectory() as out:
            start = time.perf_counter()
            report.write(flights, scenario, Path(out), log_rate=None if args.log_rate == "full" else float(args.log_rate))
            times["write"].append(time.perf_counter() - start)
            size = sum(f.stat().st_size for f in Path(out).iterdir())
    fly = statistics.median(times["fly"])
    print(f"fly {len(scenario.controllers)} flights with logs: {fly:.2f} s (median of {args.rounds})")
    write = statistics.median(times["write"])
    print(
        f"write metrics, logs, figures: {write:.2f} s, {write / fly:.1f}× the flights; the whole command {(fly + write) / fly:.1f}×"
    )
    print(f"written: {size / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
