"""A small parameter sweep: three PD gains × two controllers on the figure eight.

``sweep_gains.toml`` (next to this file) varies ``gains.kp`` of ``lemniscate_gust.toml`` (through
``lemniscate_gains.toml``, which writes its ``[gains]`` table out) over 2, 4 and 8 with k_d = 4;
``dqmr.sweep.run`` flies every combination with every controller in batches on this process's
threads (``dqmr.fly_many``), stores each batch of runs in ``OUT/sweep.sqlite`` as it finishes (a second run into the same OUT flies only what is
missing) and exports ``OUT/sweep.csv``.

    python examples/sweep.py [OUT]      # OUT: a folder (default: a new temporary one)

Output: one row per run, sorted by gain and controller, and ``OUT/sweep.csv``.
"""

import sys
import tempfile
from pathlib import Path

import dqmr.sweep

HERE = Path(__file__).resolve().parent


def main(out: Path) -> None:
    sweep = dqmr.sweep.Sweep.from_toml(HERE / "sweep_gains.toml")
    results = dqmr.sweep.run(sweep, out, workers=2, progress=False)  # 2 threads: this machine's cores
    print(f"{len(results.rows())} runs in {out / 'sweep.sqlite'} ({results.flown} flown now, the rest were there)")
    # The database keeps rows in key (hash) order: sort them by the parameter for reading.
    rows = sorted(results.rows(), key=lambda r: (r["params"]["gains.kp"], r["controller"]))
    print(f"{'k_p':>5} {'controller':12} {'λ max after release':>20} {'Δ max':>8} {'back on schedule':>17} {'done at':>8}")
    fmt = lambda v, unit="": "never" if v is None else f"{v:.3f}{unit}"  # noqa: E731
    for r in rows:
        kp, m = r["params"]["gains.kp"], r["metrics"]
        print(
            f"{kp:>5.1f} {r['controller']:12} {fmt(m['lambda_max_after_release_m'], ' m'):>20} "
            f"{fmt(m['delta_max_m'], ' m'):>8} {fmt(m['delta_recovery_time_s'], ' s'):>17} {fmt(m['completion_time_s'], ' s'):>8}"
            + ("" if r["status"] == "ok" else f"  {r['status']}: {r['error']}")
        )
    print(f"wrote {out / 'sweep.csv'}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="dqmr-sweep-")))
