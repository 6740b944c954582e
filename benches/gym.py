"""Throughput of the Gymnasium environments (python/dqmr/gym.py) on the paper's scenario:
vehicle control steps per second of the vector environment (one call into the core per step,
GIL released, one thread per core) at several sizes, against Gymnasium's SyncVectorEnv of the
single environment and the single environment itself, all timed in this process; medians of
``--samples`` timed runs.

    .venv/bin/python benches/gym.py [--samples 5]
"""

from __future__ import annotations

import argparse
import os
import time

import gymnasium
import numpy as np

from dqmr.gym import PathFollowEnv, PathFollowVectorEnv


def rate(env, actions, steps: int, samples: int) -> float:
    """Vehicle steps per second, median of ``samples`` runs of ``steps`` calls."""
    n = actions.shape[0] if actions.ndim == 2 else 1
    runs = []
    for _ in range(samples):
        env.reset(seed=0)
        env.step(actions)  # the pool's threads and the episodes' memory warm
        start = time.perf_counter()
        for _ in range(steps):
            env.step(actions)
        runs.append(n * steps / (time.perf_counter() - start))
    return float(np.median(runs))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=5)
    args = parser.parse_args()
    hover = np.zeros(6, np.float32)  # the hover wrench: every vehicle flies its whole episode
    single = rate(PathFollowEnv("paper"), hover, 2000, args.samples)
    sync = rate(
        gymnasium.vector.SyncVectorEnv([lambda: PathFollowEnv("paper") for _ in range(16)]),
        np.tile(hover, (16, 1)),
        200,
        args.samples,
    )
    print(f"cores: {os.cpu_count()}")
    print("| environment | vehicles | vehicle steps / s | × single env |")
    print("| --- | ---: | ---: | ---: |")
    print(f"| PathFollowEnv | 1 | {single:,.0f} | 1.00 |")
    print(f"| SyncVectorEnv(PathFollowEnv) | 16 | {sync:,.0f} | {sync / single:.2f} |")
    for n in (64, 256, 1024, 4096):
        v = rate(PathFollowVectorEnv(n, "paper"), np.tile(hover, (n, 1)), max(20, 200_000 // n), args.samples)
        print(f"| PathFollowVectorEnv | {n} | {v:,.0f} | {v / single:.0f} |")


if __name__ == "__main__":
    main()
