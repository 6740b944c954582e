"""The figures of a finished sweep."""

from __future__ import annotations

import itertools
from pathlib import Path

from .spec import Run, Sweep
from .store import Results, _cell


def summary_figures(sweep: Sweep, results: Results, out: Path) -> list[Path]:
    """Final Δ, λ after release and completion time against the first swept parameter, one line
    per controller; and λ against completion time across all runs (a Pareto view)."""
    import matplotlib.pyplot as plt

    from .. import plots

    rows = [r for r in results.rows() if r["metrics"] is not None]
    written = []
    with plots.style():
        if sweep.parameters:
            first, values = sweep.parameters[0]
            # Numbers on their own axis; anything else (a table, a name) at its place in the list.
            numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)
            where = (lambda v: v) if numeric else (lambda v: values.index(v))  # noqa: E731
            keys = [
                ("delta_final_m", "final Δ [m]"),
                ("lambda_max_after_release_m", "λ max after release [m]"),
                ("completion_time_s", "completion time [s]"),
            ]
            fig, axes = plt.subplots(1, 3, figsize=(11, 3.8), layout="constrained")
            backends = sorted({sweep.plant_of(Run("", r["params"], r["controller"]))["backend"] for r in rows})
            for ax, (key, label) in zip(axes, keys):
                for c, b in itertools.product(sweep.controllers, backends):
                    pts = sorted(
                        (where(r["params"][first]), r["metrics"][key])
                        for r in rows
                        if r["controller"] == c
                        and r["metrics"][key] is not None
                        and sweep.plant_of(Run("", r["params"], c))["backend"] == b
                    )
                    if pts:
                        x, y = zip(*pts)
                        name = plots.LABELS.get(c, c) + ("" if len(backends) == 1 else f" ({b})")
                        ax.plot(x, y, "o-" if b == "native" else "s--", color=plots.color(c), label=name, ms=3, lw=1)
                ax.set_xlabel(first)
                ax.set_ylabel(label)
                if not numeric:
                    ax.set_xticks(range(len(values)), [str(_cell(v)) for v in values], rotation=20, fontsize=7)
            fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center", ncols=4, frameon=False)
            written += plots.save(fig, out, "sweep_metrics")
        fig, ax = plt.subplots(figsize=(5.5, 4.4), layout="constrained")
        for c in sweep.controllers:
            pts = [
                (r["metrics"]["completion_time_s"], r["metrics"]["lambda_max_after_release_m"])
                for r in rows
                if r["controller"] == c and r["metrics"]["completion_time_s"] is not None
            ]
            if pts:
                x, y = zip(*pts)
                ax.scatter(x, y, color=plots.color(c), label=plots.LABELS.get(c, c), s=12)
        ax.set_xlabel("completion time [s]")
        ax.set_ylabel("λ max after release [m]")
        ax.set_yscale("log")
        fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncols=3, frameon=False)
        written += plots.save(fig, out, "sweep_pareto")
    return written
