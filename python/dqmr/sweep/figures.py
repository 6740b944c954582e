"""The figures of a finished sweep.

- ``sweep_metrics``: final Δ, λ max after release and done at (docs/metrics.md) against the first
  swept parameter, one line per controller. A sweep of more parameters gets one column for each
  combination of the others (small multiples sharing their rows' scales, at most four to a figure:
  ``sweep_metrics_2`` and on hold the rest).
- ``sweep_heatmap``: where exactly two parameters are swept, both numbers, each metric over
  both, one panel per controller, its row on one colour scale.
- ``sweep_pareto``: λ max after release against done at, every run.

No run is left out. One without metrics (an error, an infeasible request) is a ✕ on the bottom
edge at its parameter's value; one that crashed, diverged or stalled is a hollow marker, off its
controller's line; a metric without a value (a flight never done) is a ▲ on the top edge (in the
trade-off, on the right edge).
"""

from __future__ import annotations

import functools
import itertools
from pathlib import Path

import numpy as np

from .. import schema
from .spec import PLANT, Run, Sweep, _parse_path
from .store import Results, _cell

#: The metrics drawn: key in metrics.json, name (as in the table), unit.
METRICS = (
    ("delta_final_m", "Δ final", "m"),
    ("lambda_max_after_release_m", "λ max after release", "m"),
    ("completion_time_s", "done at", "s"),
)
#: Columns of small multiples in one figure.
COLUMNS = 4
#: The markers of runs that are not a flight to its end.
FAILED = {"marker": "x", "color": "k", "ms": 6, "ls": "none", "label": "no flight (error, infeasible)"}
ENDED = {"mfc": "none", "mew": 1.2, "ms": 6, "ls": "none"}
NEVER = {"marker": "^", "ms": 5, "ls": "none", "clip_on": False}


def _unit(path: str) -> str:
    """The unit the scenario format gives the swept field at ``path``."""
    return "" if path in PLANT else schema.unit(_parse_path(path))


def axis_label(path: str) -> str:
    """A parameter's axis: its path and unit, ``disturbances[0].duration [s]``."""
    unit = _unit(path)
    return f"{path} [{unit}]" if unit else path


def _setting(path: str, value) -> str:
    """``disturbances[0].duration = 5 s``."""
    unit = _unit(path)
    return f"{path} = {_cell(value)}" + (f" {unit}" if unit else "")


def _styled(draw):
    """``draw`` in dqmr's figure style (:func:`dqmr.plots.style`)."""

    @functools.wraps(draw)
    def styled(*args, **kwargs):
        from .. import plots

        with plots.style():
            return draw(*args, **kwargs)

    return styled


def _numeric(values: list) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _where(values: list):
    """A parameter's value on its axis: numbers as they are, anything else (a table, a name) at
    its place in the sweep's list."""
    return (lambda v: v) if _numeric(values) else values.index


def _categories(ax, values: list) -> None:
    """Ticks named by the values of a parameter that is not a number."""
    if not _numeric(values):
        ax.set_xticks(range(len(values)), [str(_cell(v)) for v in values], rotation=20, fontsize=7)


def _edge(ax, xs, y_axes: float, **style) -> None:
    """Markers at data ``xs`` on the axes' edge ``y_axes`` (0 the bottom, 1 the top)."""
    if xs:
        ax.plot(xs, [y_axes] * len(xs), transform=ax.get_xaxis_transform(), **style)


def _panel(ax, sweep: Sweep, rows: list[dict], key: str, first: str, where) -> None:
    """One metric against the first parameter for ``rows`` (the runs of one column)."""
    from .. import plots

    on = [sweep.plant_of(Run("", r["params"], r["controller"]))["backend"] for r in rows]
    backends = sorted(set(on))
    for c, b in itertools.product(sweep.controllers, backends):
        mine = [r for r, where_flown in zip(rows, on) if r["controller"] == c and where_flown == b]
        style = plots.line_style(c, 1.0)
        if len(backends) > 1:
            style["label"] += f" ({b})"
            style["ls"] = "-" if b == "native" else "--"
        marker = "o" if b == "native" else "s"
        flown = [r for r in mine if r["metrics"] is not None]
        line = sorted(
            (where(r["params"][first]), r["metrics"][key]) for r in flown if r["status"] == "ok" and r["metrics"][key] is not None
        )
        if line:
            ax.plot(*zip(*line), marker=marker, ms=3, **style)
        ended = [
            (where(r["params"][first]), r["metrics"][key]) for r in flown if r["status"] != "ok" and r["metrics"][key] is not None
        ]
        if ended:
            ax.plot(*zip(*ended), marker=marker, color=style["color"], **ENDED)
        _edge(ax, [where(r["params"][first]) for r in flown if r["metrics"][key] is None], 1.0, color=style["color"], **NEVER)
        _edge(ax, [where(r["params"][first]) for r in mine if r["metrics"] is None], 0.0, **FAILED)


def _fates(rows: list[dict]) -> list:
    """Legend entries for the kinds of run ``rows`` hold besides flights to their end."""
    from matplotlib.lines import Line2D

    out = []
    if any(r["metrics"] is None for r in rows):
        out.append(Line2D([], [], **FAILED))
    if any(r["metrics"] is not None and r["status"] != "ok" for r in rows):
        out.append(Line2D([], [], marker="o", color="k", label="ended early (crashed, diverged, stalled)", **ENDED))
    if any(r["metrics"] is not None and r["metrics"][k] is None for r in rows for k, _, _ in METRICS):
        out.append(Line2D([], [], color="k", label="no value (never done)", **NEVER))
    return out


@_styled
def metrics_figures(sweep: Sweep, results: Results) -> list:
    """``sweep_metrics`` (and ``sweep_metrics_2``, ...): the metrics against the first parameter,
    a column for each combination of the others; no figure for a sweep of no parameter."""
    import matplotlib.pyplot as plt

    from .. import plots

    if not sweep.parameters:
        return []
    rows = results.rows()
    (first, values), others = sweep.parameters[0], sweep.parameters[1:]
    where = _where(values)
    combos = list(itertools.product(*(v for _, v in others)))
    figures = []
    for start in range(0, len(combos), COLUMNS):
        shown = combos[start : start + COLUMNS]
        fig, axes = plt.subplots(
            len(METRICS),
            len(shown),
            figsize=(3.2 * len(shown) + 0.8, 6.6),
            layout="constrained",
            sharex=True,
            sharey="row",
            squeeze=False,
        )
        for j, combo in enumerate(shown):
            mine = [r for r in rows if all(r["params"][p] == v for (p, _), v in zip(others, combo))]
            for i, (key, name, unit) in enumerate(METRICS):
                ax = axes[i, j]
                _panel(ax, sweep, mine, key, first, where)
                if j == 0:
                    ax.set_ylabel(f"{name} [{unit}]")
                if i == len(METRICS) - 1:
                    ax.set_xlabel(axis_label(first))
                    _categories(ax, values)
            if others:
                axes[0, j].set_title("\n".join(_setting(p, v) for (p, _), v in zip(others, combo)), fontsize=8)
        plots._legend(fig, axes.flat, extra=_fates(rows))
        figures.append(fig)
    return figures


@_styled
def heatmap(sweep: Sweep, results: Results):
    """``sweep_heatmap``: each metric over the two parameters, one panel per controller; None
    unless exactly two are swept, both over numbers."""
    import matplotlib.pyplot as plt

    from .. import plots

    if len(sweep.parameters) != 2 or not all(_numeric(v) and len(v) > 1 for _, v in sweep.parameters):
        return None
    rows = results.rows()
    (px, xs), (py, ys) = sweep.parameters
    fig, axes = plt.subplots(
        len(METRICS),
        len(sweep.controllers),
        figsize=(2.6 * len(sweep.controllers) + 1.2, 6.6),
        layout="constrained",
        squeeze=False,
    )
    for i, (key, name, unit) in enumerate(METRICS):
        grids = {}
        for c in sweep.controllers:
            grid = np.full((len(ys), len(xs)), np.nan)
            state = np.full(grid.shape, "", dtype=object)
            for r in rows:
                if r["controller"] != c:
                    continue
                cell = ys.index(r["params"][py]), xs.index(r["params"][px])
                m = r["metrics"]
                state[cell] = "✕" if m is None else "never" if m[key] is None else "" if r["status"] == "ok" else r["status"]
                if not state[cell]:  # a flight that ended early is named, not coloured among the others
                    grid[cell] = m[key]
            grids[c] = grid, state
        finite = np.concatenate([g[np.isfinite(g)] for g, _ in grids.values()])
        lo, hi = (finite.min(), finite.max()) if finite.size else (0.0, 1.0)
        for j, c in enumerate(sweep.controllers):
            ax = axes[i, j]
            grid, state = grids[c]
            ax.grid(False)
            mesh = ax.pcolormesh(np.ma.masked_invalid(grid), vmin=lo, vmax=hi if hi > lo else lo + 1e-9, cmap="viridis")
            ax.set_facecolor("0.85")  # a cell without a value shows as grey, with what it was written in it
            for (y, x), v in np.ndenumerate(grid):
                # A value where the grid is small enough to print each; a run's fate where it has none.
                text = state[y, x] or (f"{v:.3g}" if np.isfinite(v) and grid.size <= 48 else "")
                if text:
                    dark = np.isfinite(v) and mesh.norm(v) < 0.6
                    ax.text(x + 0.5, y + 0.5, text, ha="center", va="center", fontsize=6, color="w" if dark else "k")
            ax.set_xticks(np.arange(len(xs)) + 0.5, [f"{v:g}" for v in xs], fontsize=7)
            ax.set_yticks(np.arange(len(ys)) + 0.5, [f"{v:g}" for v in ys], fontsize=7)
            if i == 0:
                ax.set_title(plots.LABELS.get(c, c), fontsize=8)
            if i == len(METRICS) - 1:
                ax.set_xlabel(axis_label(px))
            if j == 0:
                ax.set_ylabel(axis_label(py))
        fig.colorbar(mesh, ax=axes[i, :], label=f"{name} [{unit}]", shrink=0.9)
    return fig


@_styled
def pareto(sweep: Sweep, results: Results):
    """``sweep_pareto``: λ max after release against done at, every run (the trade-off)."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from .. import plots

    rows = results.rows()
    fig, ax = plt.subplots(figsize=(5.5, 4.4), layout="constrained")
    lam, done = "lambda_max_after_release_m", "completion_time_s"
    shown = [r for r in rows if r["metrics"] is not None and r["metrics"][lam] is not None]
    controllers = []
    for c in sweep.controllers:
        mine = [r for r in shown if r["controller"] == c]
        color, label = plots.color(c), plots.LABELS.get(c, c)
        controllers.append(Line2D([], [], marker="o", ms=3.5, ls="none", color=color, label=label))
        for ended in (False, True):
            pts = [
                (r["metrics"][done], r["metrics"][lam])
                for r in mine
                if r["metrics"][done] is not None and (r["status"] != "ok") == ended
            ]
            if pts:
                ax.plot(*zip(*pts), marker="o", color=color, **(ENDED if ended else {"ms": 3.5, "ls": "none"}))
        never = [r["metrics"][lam] for r in mine if r["metrics"][done] is None]
        if never:  # on the right edge: done at no time
            ax.plot([1.0] * len(never), never, transform=ax.get_yaxis_transform(), color=color, **NEVER)
    ax.set_xlabel("done at [s]")
    ax.set_ylabel("λ max after release [m]")
    if shown and all(r["metrics"][lam] > 0 for r in shown):
        ax.set_yscale("log")
    plots._legend(fig, [ax], ncols=3, extra=controllers + _fates(rows))
    return fig


def summary_figures(sweep: Sweep, results: Results, out: Path) -> list[Path]:
    """The sweep's figures (see the module's text) written to ``out`` as PNG and PDF; their paths."""
    from .. import plots

    pages = metrics_figures(sweep, results)
    named = {"sweep_metrics" if i == 0 else f"sweep_metrics_{i + 1}": fig for i, fig in enumerate(pages)}
    named |= {"sweep_heatmap": heatmap(sweep, results), "sweep_pareto": pareto(sweep, results)}
    return [path for stem, fig in named.items() if fig is not None for path in plots.save(fig, out, stem)]
