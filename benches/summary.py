"""Prints the medians of the last `cargo bench` run with their ratio to the in-process baseline."""

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent / "target" / "criterion" / "step"
BASELINE = "baseline_rigid_body_rk4"


def median_ns(name: str) -> float:
    return json.loads((ROOT / name / "new" / "estimates.json").read_text())["median"]["point_estimate"]


def main() -> int:
    names = sorted(p.name for p in ROOT.iterdir() if (p / "new" / "estimates.json").exists())
    if BASELINE not in names:
        print(f"no baseline under {ROOT}; run `cargo bench -p dqmr --bench core` first", file=sys.stderr)
        return 1
    base = median_ns(BASELINE)
    print(f"| benchmark | median | ratio to {BASELINE} |")
    print("| --- | ---: | ---: |")
    for name in [BASELINE] + [n for n in names if n != BASELINE]:
        m = median_ns(name)
        print(f"| {name} | {m / 1000:.3f} µs | {m / base:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
