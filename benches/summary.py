"""Prints the medians of the last `cargo bench` run with their ratio to the in-process baseline."""

import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent / "target" / "criterion"
BASELINE = "step/baseline_rigid_body_rk4"


def medians() -> dict[str, float]:
    out = {}
    for est in sorted(ROOT.glob("*/*/new/estimates.json")):
        name = f"{est.parent.parent.parent.name}/{est.parent.parent.name}"
        out[name] = json.loads(est.read_text())["median"]["point_estimate"]
    return out


def main() -> int:
    m = medians()
    if BASELINE not in m:
        print(f"no baseline under {ROOT}; run `cargo bench -p dqmr-tools --bench core` first", file=sys.stderr)
        return 1
    base = m[BASELINE]
    print(f"| benchmark | median | ratio to {BASELINE} | |")
    print("| --- | ---: | ---: | --- |")
    for name in [BASELINE] + [n for n in m if n != BASELINE]:
        group = name.split("/")[0]
        note = ""
        flown = re.fullmatch(r"(closed_loop|paper_flight)_(\d+)s", group)
        if flown:
            note = f"{float(flown[2]) / (m[name] * 1e-9):.0f}× real time"
        print(f"| {name} | {m[name] / 1000:.3f} µs | {m[name] / base:.2f} | {note} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
