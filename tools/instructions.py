"""Instructions per flight of the paper's scenario, metrics only, for each controller without
and with 5 mm of sensor noise: callgrind's count of two flights less that of one (the
scenario's build and the process cancel), from ``flight_cost`` (tools/src/bin). Unlike a
time, the count does not move on a busy or shared machine, so it compares builds across
sessions and machines (BENCHMARKS.md, "Measuring"). Needs valgrind; builds into
``CARGO_TARGET_DIR`` where that is set (another commit's build needs a directory of its own).

    .venv/bin/python tools/instructions.py [--controllers tracking recovery ...]
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONTROLLERS = ["tracking", "pid", "regulation", "recovery", "recovery-paper", "recovery-optimal"]


def instructions(binary: Path, flights: int, controller: str, scenario: Path) -> int:
    """Callgrind's total for ``flights`` flights (one process)."""
    out = subprocess.run(
        ["valgrind", "--tool=callgrind", "--callgrind-out-file=/dev/null", str(binary), str(flights), controller, str(scenario)],
        capture_output=True,
        text=True,
        check=True,
    ).stderr
    return int(re.search(r"refs:\s+([\d,]+)", out).group(1).replace(",", ""))


def main() -> int:
    """Prints the table (Markdown) of instructions per flight."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--controllers", nargs="+", default=CONTROLLERS)
    args = parser.parse_args()
    if shutil.which("valgrind") is None:
        print("tools/instructions.py needs valgrind (callgrind)", file=sys.stderr)
        return 1
    subprocess.run(["cargo", "build", "--quiet", "--release", "-p", "dqmr-tools", "--bin", "flight_cost"], cwd=ROOT, check=True)
    # Cargo runs in ROOT, so a relative target directory is relative to it.
    binary = ROOT / os.environ.get("CARGO_TARGET_DIR", "target") / "release" / "flight_cost"
    paper = ROOT / "scenarios" / "paper.toml"
    with tempfile.TemporaryDirectory() as tmp:
        noisy = Path(tmp) / "paper_noisy.toml"
        noisy.write_text(paper.read_text() + "\n[sensor_noise]\nposition = 0.005\n")
        print("| controller | noise-free | with 5 mm of sensor noise |\n| --- | ---: | ---: |")
        for c in args.controllers:
            counts = [instructions(binary, 2, c, s) - instructions(binary, 1, c, s) for s in (paper, noisy)]
            print(f"| {c} | " + " | ".join(f"{n / 1e6:.1f} M" for n in counts) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
