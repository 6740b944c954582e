"""Figures like the paper's Fig. 2 (paths, attitude) and Fig. 3 (λ and Δ), rotor speeds and the
phase plane of the time-optimal bound.

Each figure function takes an optional ``fig`` to draw into and returns the
:class:`~matplotlib.figure.Figure` (statsmodels' convention); :func:`save` writes it as PNG and
PDF and closes it::

    fig = plots.fig3_metrics(flights, scenario)
    plots.save(fig, Path("out"), "fig3_metrics")

The style is applied inside the functions only (:func:`style`): importing this module or drawing
a figure changes neither the backend nor ``matplotlib.rcParams``. A command that writes files
with no display calls :func:`headless` first.
"""

from __future__ import annotations

import os
import sys
from itertools import cycle
from pathlib import Path

import numpy as np

#: One colour per controller, the same in every figure.
COLORS = {
    "tracking": "#d62728",
    "pid": "#ff7f0e",
    "regulation": "#1f77b4",
    "regulation-30": "#17becf",
    "recovery": "#2ca02c",
    "recovery-paper": "#9467bd",
    "recovery-optimal": "#8c564b",
    "se3": "#e377c2",
    "se3-regulation": "#bcbd22",
    "mpcc": "#393b79",
}
LABELS = {
    "tracking": "PD tracking",
    "pid": "PID tracking",
    "regulation": "maneuver regulation (29)",
    "regulation-30": "maneuver regulation (30)",
    "recovery": "MR + recovery",
    "recovery-paper": "MR + recovery (32) as printed",
    "recovery-optimal": "time-optimal recovery",
    "se3": "SE(3) tracking",
    "se3-regulation": "maneuver regulation on SE(3)",
    "mpcc": "MPCC",
}
#: Colours for controllers of one's own, given in the order they are first drawn.
_OWN_COLORS = ("#7f7f7f", "#aec7e8", "#ffbb78", "#98df8a", "#ff9896", "#c5b0d5")


def color(name: str) -> str:
    """The colour of controller ``name``: its own in :data:`COLORS`, or for a controller of
    one's own the next of :data:`_OWN_COLORS` unused by the built-ins' (then kept for it)."""
    if name not in COLORS:
        free = [c for c in _OWN_COLORS if c not in COLORS.values()] or list(_OWN_COLORS)
        COLORS[name] = free[sum(1 for k in COLORS if k not in LABELS) % len(free)]
    return COLORS[name]


#: rcParams of every figure here, set for the time a figure is drawn or saved (never globally).
STYLE = {
    "font.size": 9,
    "axes.titlesize": 9,
    "axes.labelsize": 9,
    "xtick.labelsize": 8,
    "ytick.labelsize": 8,
    "legend.fontsize": 7,
    "axes.grid": True,
    "grid.alpha": 0.3,
    # Fonts embedded as TrueType (Type 42), not Type 3, which IEEE's PDF checks refuse; SVG text
    # stays text.
    "pdf.fonttype": 42,
    "ps.fonttype": 42,
    "svg.fonttype": "none",
}
#: Dashes of the controllers, so that lines stay apart where they overlap, in grey print and for
#: readers who do not tell red from green: any two whose colours print within 0.1 of each other
#: in grey (relative luminance; tracking, regulation, both recoveries as printed and the
#: time-optimal one all print at 0.13–0.26) differ in dash. Time-optimal recovery, the headline,
#: is the solid line.
DASHES = {
    "tracking": (0, (2, 1.5)),
    "pid": (0, (5, 1.5)),
    "regulation": (0, (6, 2)),
    "regulation-30": (0, (6, 2, 1.5, 2)),
    "recovery": (0, (1, 1.2)),
    "recovery-paper": (0, (4, 1.5, 1, 1.5)),
    "se3": (0, (3, 1, 1, 1, 1, 1)),
    "se3-regulation": (0, (1, 1, 3, 1)),
    "mpcc": (0, (8, 1.5, 1, 1.5, 1, 1.5)),
}
#: Colours of the rotors in :func:`rotor_speeds` (Okabe and Ito's, told apart with colour-vision
#: deficiencies), ordered so that the opposite rotors of a hexarotor, which often turn at the same
#: speed, differ most.
ROTOR_COLORS = ("#0072b2", "#d55e00", "#009e73", "#cc79a7", "#56b4e9", "#e69f00", "#000000", "#999999")


def headless() -> str | None:
    """Selects the non-interactive Agg backend, for a command that only writes files, unless a
    backend was already chosen (``MPLBACKEND``, a matplotlibrc, :func:`matplotlib.use`) or pyplot
    imported (a notebook, an application). Returns the backend chosen, None if matplotlib is
    still to pick one."""
    import matplotlib

    picked = getattr(matplotlib.rcParams, "_get_backend_or_none", lambda: None)  # None: not picked yet
    if picked() is None and "matplotlib.pyplot" not in sys.modules and not os.environ.get("MPLBACKEND"):
        matplotlib.use("Agg")
    return picked()


def style():
    """A context in which figures get this module's style (:data:`STYLE`); rcParams are restored
    on leaving it."""
    import matplotlib

    return matplotlib.rc_context(STYLE)


def _pyplot():
    import matplotlib.pyplot as plt

    return plt


#: Widths of the size presets, inches: one column and a full page of a two-column paper (IEEE's
#: 3.5 in and 7.16 in).
SIZES = {"column": 3.5, "page": 7.16}


def figure_size(size, default: tuple[float, float], height: dict[str, float]) -> tuple[float, float]:
    """The size of a figure: ``size`` None for its own ``default``; ``"column"`` or ``"page"``
    (:data:`SIZES`) for that width and the figure's ``height`` at it; or ``(width, height)`` in
    inches."""
    if size is None:
        return default
    if isinstance(size, str):
        if size not in SIZES:
            raise ValueError(f"size = {size!r}: expected one of {', '.join(map(repr, SIZES))} or (width, height) in inches")
        return SIZES[size], height[size]
    try:
        w, h = (float(v) for v in size)
    except (TypeError, ValueError):
        raise ValueError(f"size = {size!r}: expected 'column', 'page' or (width, height) in inches") from None
    if not (np.isfinite(w) and np.isfinite(h) and 1.0 <= w <= 40.0 and 1.0 <= h <= 40.0):
        raise ValueError(f"size = {size!r}: expected a width and height from 1 to 40 inches")
    return w, h


def parse_size(text: str):
    """A size from the command line (``--figure-size``): ``column``, ``page`` or ``W,H`` in
    inches, as :func:`figure_size` takes it."""
    if text in SIZES:
        return text
    parts = text.split(",")
    try:
        size = tuple(float(v) for v in parts)
    except ValueError:
        size = ()
    if len(size) != 2:
        raise ValueError(f"--figure-size {text!r}: expected column, page or W,H in inches (e.g. 3.5,2.6)")
    figure_size(size, (0, 0), {})  # the ranges, named
    return size


def _narrow(fig, below: float = 5.0) -> bool:
    """Whether ``fig`` is narrower than ``below`` inches (about a column): panels stack and
    legends take fewer columns."""
    return fig.get_figwidth() < below


def _figure(fig, figsize: tuple[float, float]):
    """``fig``, or a new pyplot figure of ``figsize``; laid out by constrained layout (which
    places the legends outside the axes) unless it has a layout engine already."""
    if fig is None:
        return _pyplot().figure(figsize=figsize, layout="constrained")
    if fig.get_layout_engine() is None:
        fig.set_layout_engine("constrained")
    return fig


def save(fig, out: str | Path, stem: str, dpi: int = 160) -> list[Path]:
    """Writes ``fig`` to ``out/stem.png`` and ``out/stem.pdf`` (``out`` made if missing), closes
    it, and returns the two paths. Each file is the figure's own size (its layout engine keeps
    everything inside), so a figure made for a column is a column wide."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{stem}.png", out / f"{stem}.pdf"]
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.image import imsave

    with style():
        # One draw a file: the PNG is rendered with the layout in the same draw (savefig with a
        # layout engine, or a tight bounding box, draws every file twice), and the PDF is drawn
        # on that layout with the engine set aside.
        canvas, engine, shown_dpi = fig.canvas, fig.get_layout_engine(), fig.dpi
        try:
            agg = FigureCanvasAgg(fig)  # the figure's canvas for now
            fig.dpi = dpi
            agg.draw()
            imsave(paths[0], np.asarray(agg.buffer_rgba()), dpi=dpi)
            fig.dpi = shown_dpi
            fig.set_layout_engine(None)
            fig.savefig(paths[1])
        finally:
            fig.dpi = shown_dpi
            fig.set_canvas(canvas)
            fig.set_layout_engine(engine)
    if "matplotlib.pyplot" in sys.modules:  # a figure of pyplot's is let go (one of the caller's stays open)
        _pyplot().close(fig)
    return paths


def _shade_holds(ax, holds):
    for i, (a, b) in enumerate(holds):
        ax.axvspan(a, b, color="0.85", zorder=0, label="vehicle held" if i == 0 else None)


def _legend(fig, axes, loc: str = "outside lower center", ncols: int | None = None, extra=(), **kw):
    """One legend for the figure, outside the axes (so it hides no data), of every labelled
    artist of ``axes`` and the artists ``extra`` (drawn nowhere else), each label once."""
    handles, labels = {}, []
    drawn = [pair for ax in axes for pair in zip(*ax.get_legend_handles_labels())]
    for h, lab in drawn + [(h, h.get_label()) for h in extra]:
        if lab not in handles:
            handles[lab] = h
            labels.append(lab)
    if not labels:
        return None
    ncols = ncols or min(len(labels), 4)
    from matplotlib.backends.backend_agg import RendererAgg

    renderer = RendererAgg(int(fig.bbox.width), int(fig.bbox.height), fig.dpi)  # to measure with
    while True:  # as many columns as the figure is wide enough for
        legend = fig.legend([handles[lab] for lab in labels], labels, loc=loc, ncols=ncols, frameon=False, **kw)
        if ncols == 1 or legend.get_window_extent(renderer).width <= 0.98 * fig.bbox.width:
            return legend
        legend.remove()
        ncols -= 1


def _euler_deg(q):
    """Roll, pitch and yaw in degrees, yaw unwrapped (a heading that turns on past ±180° keeps
    turning on the plot instead of jumping across it)."""
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    yaw = np.unwrap(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    return np.degrees(np.stack([roll, pitch, yaw], axis=1))


def line_style(name: str, lw: float) -> dict:
    """The line of controller ``name`` in every figure: its colour (:func:`color`), its dash
    (:data:`DASHES`, solid otherwise), width ``lw`` and its label."""
    return {"color": color(name), "ls": DASHES.get(name, "-"), "lw": lw, "label": LABELS.get(name, name)}


def broken(s: np.ndarray, *ys: np.ndarray, jump: float) -> tuple[np.ndarray, ...]:
    """``s`` and ``ys`` with a NaN between two samples whose ``s`` differs by more than ``jump``:
    the line breaks there (a foot point that jumps to another loop of the path is no motion along
    it, and drawn as one it would be a line through values never taken)."""
    cut = np.flatnonzero(np.abs(np.diff(s)) > jump) + 1
    return tuple(np.insert(np.asarray(a, dtype=float), cut, np.nan) for a in (s, *ys))


def _finite_max(values, default: float = 0.0) -> float:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.max()) if v.size else default


def equal_limits(points: np.ndarray, pad: float = 0.05, min_fraction: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Centre and full range per axis of a box around ``points`` (N, 3) with equal units on
    every axis: the data's range padded by ``pad``, and no axis shorter than ``min_fraction`` of
    the longest (a flat path gets a slab, not a sheet)."""
    p = np.asarray(points, dtype=float)
    p = p[np.isfinite(p).all(axis=1)]
    low, high = p.min(axis=0), p.max(axis=0)
    span = (high - low) * (1 + 2 * pad)
    longest = max(float(span.max()), 1e-3)
    return 0.5 * (low + high), np.maximum(span, min_fraction * longest)


def fig2_paths(flights: dict, scenario, fig=None, size=None):
    """(a) 3-D paths of every controller against the desired path (equal units on the three
    axes), (b) the same from above, and (c) attitude against its schedule (the paper's Fig. 2).
    ``size``: :func:`figure_size` (a column stacks (a) and (b) above (c)). Returns the Figure."""
    from matplotlib.ticker import MaxNLocator

    with style():
        fig = _figure(fig, figure_size(size, (13, 5.4), {"column": 7.2, "page": 3.6}))
        # A gap column after (a): constrained layout does not see the 3-D axes' z label, which
        # would run into (b). Side by side, the three need 6.5 in.
        if _narrow(fig, 6.5):
            # (a) and (b) side by side above the three attitude panels.
            grid = fig.add_gridspec(5, 3, height_ratios=[1.8, 0.4, 0.7, 0.7, 0.7], width_ratios=[1, 0.15, 1])
            ax = fig.add_subplot(grid[0, 0], projection="3d", computed_zorder=False)
            ax.set_in_layout(False)  # its padded box would take most of a narrow row from the layout
            top = fig.add_subplot(grid[0, 2])
            cells = [grid[i, :] for i in (2, 3, 4)]
        else:
            grid = fig.add_gridspec(3, 4, width_ratios=[1.25, 0.15, 1, 1.15])
            ax = fig.add_subplot(grid[:, 0], projection="3d", computed_zorder=False)  # lines drawn by zorder
            top = fig.add_subplot(grid[:, 2])
            cells = [grid[i, 3] for i in (0, 1, 2)]
        path = scenario.path
        p = path.position(np.linspace(0, path.duration, 2000))
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color="k", lw=1.0, ls="--", label="desired path", zorder=3)
        top.plot(p[:, 0], p[:, 1], color="k", lw=1.0, ls="--", label="desired path", zorder=3)  # over the flights
        points = [p]
        for name, f in flights.items():
            q = f["position"]
            style_ = line_style(name, 1.1)
            ax.plot(q[:, 0], q[:, 1], q[:, 2], **style_)
            top.plot(q[:, 0], q[:, 1], **style_)
            points.append(q)
        center, span = equal_limits(np.concatenate(points))
        ax.set_xlim(center[0] - span[0] / 2, center[0] + span[0] / 2)
        ax.set_ylim(center[1] - span[1] / 2, center[1] + span[1] / 2)
        ax.set_zlim(center[2] - span[2] / 2, center[2] + span[2] / 2)
        ax.set_box_aspect(tuple(span), zoom=0.95)
        most = 3 if _narrow(fig, 6.5) else 6
        for axis, extent in zip((ax.xaxis, ax.yaxis, ax.zaxis), span):  # fewer ticks on a short axis
            axis.set_major_locator(MaxNLocator(nbins=max(2, round(most * extent / span.max())), steps=[1, 2, 2.5, 5, 10]))
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.set_title("(a) paths")
        top.set_aspect("equal", adjustable="box")
        if _narrow(fig, 6.5):
            top.xaxis.set_major_locator(MaxNLocator(nbins=4))
        top.set_xlabel("x [m]")
        top.set_ylabel("y [m]")
        top.set_title("(b) top view")
        axes = [fig.add_subplot(cells[0])]
        axes += [fig.add_subplot(cell, sharex=axes[0]) for cell in cells[1:]]
        for name, f in flights.items():
            e = _euler_deg(f["attitude"])
            for i in range(3):
                axes[i].plot(f["t"], e[:, i], **line_style(name, 0.9))
        first = next(iter(flights.values()), None)
        for i, label in enumerate(["roll", "pitch", "yaw"]):
            if first is not None:
                ref = _euler_deg(path.attitude(first["s_desired"]))
                axes[i].plot(first["t"], ref[:, i], color="0.35", lw=0.8, ls=":", label="scheduled attitude")
            _shade_holds(axes[i], scenario.hold_windows)
            axes[i].set_ylabel(f"{label} [deg]")
            if i < 2:
                axes[i].tick_params(labelbottom=False)
        axes[0].set_title("(c) attitude")
        axes[-1].set_xlabel("time [s]")
        _legend(fig, [top, *axes], ncols=1 if _narrow(fig, 6.5) else 4 if fig.get_figwidth() < 8 else 5)
    return fig


def own_bound(flights: dict, scenario, name: str | None = None) -> tuple[str, dict] | None:
    """The catch-up bound (a :meth:`Scenario.catch_up_bound` dict) from the state of the flight
    ``name`` at its release (``metrics["release_time_s"]``): its foot point and foot-point
    speed, what its ``catch_up_bound_s`` starts from. ``name`` None: recovery-optimal's where it
    flew, else the first flight's that has a bound. With the name, or None where no flight has
    one."""
    names = [name] if name is not None else sorted(flights, key=lambda n: n != "recovery-optimal")
    for n in names:
        f = flights[n]
        m = f.get("metrics") or {}
        if m.get("catch_up_bound_s") is None or m.get("release_time_s") is None:
            continue
        i = int(np.searchsorted(f["t"], m["release_time_s"]))
        at = {"s_closest": f["s_closest"][i : i + 1], "velocity": f["velocity"][i : i + 1]}
        s_dot = max(float(foot_point_speed(at, scenario.path)[0]), 0.0)
        margin = (m["catch_up_bound_lo"], m["catch_up_bound_hi"]) if m.get("catch_up_bound_lo") is not None else None
        return n, scenario.catch_up_bound(float(f["t"][i]), float(f["s_closest"][i]), s_dot, margin)
    return None


def squashing(series: dict[str, np.ndarray], factor: float = 3.0) -> tuple[str | None, tuple[float, float]]:
    """The one series that would squash the rest and the range that shows the rest: the series
    whose extreme stretches the common range more than ``factor`` times the range of all the
    others (recovery as printed, 27 m ahead where the others stay within 12 m behind), or None
    and the common range."""
    ranges = {k: (float(np.nanmin(v)), float(np.nanmax(v))) for k, v in series.items() if np.isfinite(v).any()}
    if not ranges:
        return None, (0.0, 1.0)
    whole = (min(lo for lo, _ in ranges.values()), max(hi for _, hi in ranges.values()))
    best = None
    for name in ranges:
        rest = [r for k, r in ranges.items() if k != name]
        if not rest:
            break
        others = (min(lo for lo, _ in rest), max(hi for _, hi in rest))
        if whole[1] - whole[0] > factor * max(others[1] - others[0], 1e-9) and (
            best is None or others[1] - others[0] < best[1][1] - best[1][0]
        ):
            best = (name, others)
    return best if best is not None else (None, whole)


def fig3_metrics(flights: dict, scenario, fig=None, bound: tuple[str, dict] | None = None, size=None):
    """Δ(t) (top) and λ(t) (bottom), the hold windows shaded (the paper's Fig. 3), and the
    catch-up bound of one flight, from its own state at its release: ``bound`` as
    :func:`own_bound` gives it (computed when None). The λ axis is symmetric-log, linear below
    1 mm, up to above the largest λ of every flight. ``size``: :func:`figure_size`. Returns the
    Figure."""
    with style():
        fig = _figure(fig, figure_size(size, (7, 5.6), {"column": 4.6, "page": 4.4}))
        top = fig.add_subplot(2, 1, 1)
        bottom = fig.add_subplot(2, 1, 2, sharex=top)
        for name, f in flights.items():
            style_ = line_style(name, 1.1)
            top.plot(f["t"], f["delta"], **style_)
            bottom.plot(f["t"], f["lambda"], **style_)
        for ax in (top, bottom):
            _shade_holds(ax, scenario.hold_windows)
            ax.axvline(scenario.t0, color="0.5", lw=0.6, ls=":", label="motion starts")
        bound = own_bound(flights, scenario) if bound is None else bound
        if bound is not None:
            name, b = bound
            top.axvline(
                b["time"],
                color=color(name),
                lw=0.9,
                ls="-.",
                label=f"TOPP bound of {LABELS.get(name, name)}: {b['after']:.2f} s after its release",
            )
        # One flight far off the others' range (recovery as printed, 27 m ahead) is clipped, and
        # where it leaves the axes a marker and its extreme say so, instead of squashing the rest.
        clipped, (lo, hi) = squashing({name: f["delta"] for name, f in flights.items()})
        if clipped is not None:
            pad = 0.08 * (hi - lo)
            top.set_ylim(lo - pad, hi + pad)
            d, t = flights[clipped]["delta"], flights[clipped]["t"]
            k = int(np.nanargmin(d)) if np.nanmin(d) < lo else int(np.nanargmax(d))
            below = d[k] < lo
            edge = lo - 0.6 * pad if below else hi + 0.6 * pad
            label = f"{LABELS.get(clipped, clipped)}: off the axis, {'down' if below else 'up'} to {d[k]:.1f} m"
            top.plot([t[k]], [edge], marker="v" if below else "^", color=color(clipped), ms=6, ls="none", label=label)
        top.set_ylabel("delay Δ [m]")
        top.tick_params(labelbottom=False)
        bottom.set_ylabel("distance λ [m]")
        bottom.set_yscale("symlog", linthresh=1e-3, linscale=0.5)
        peak = max((_finite_max(f["lambda"]) for f in flights.values()), default=0.0)
        bottom.set_ylim(0, max(1.3 * peak, 1e-2))
        bottom.set_xlabel("time [s]")
        _legend(fig, [top, bottom], ncols=1 if _narrow(fig) else 2)
    return fig


def foot_point_speed(flight: dict, path) -> np.ndarray:
    """ṡ of a flight's foot point, ``v·α'/|α'|²`` at ``s_closest``: the rate at which the vehicle
    moves along the path (no differencing of the foot point, which jumps where a flight cuts
    across loops)."""
    tangent = path.position_derivatives(flight["s_closest"])[:, 1]
    return np.einsum("ij,ij->i", flight["velocity"], tangent) / np.einsum("ij,ij->i", tangent, tangent)


def phase_plane(flights: dict, scenario, fig=None, bound: tuple[str, dict] | None = None, size=None):
    """The (s, ṡ) plane of the time-optimal bound (docs/topp.md): the maximum-velocity curve,
    the schedule, the time-optimal catch-up of one flight from its own state at its release
    (``bound`` as :func:`own_bound` gives it; computed when None) and each flight's foot-point
    speed after its release. ``size``: :func:`figure_size`. Returns the Figure."""
    with style():
        fig = _figure(fig, figure_size(size, (7, 4.8), {"column": 4.2, "page": 3.8}))
        ax = fig.add_subplot()
        mvc = scenario.max_velocity_curve()
        ax.plot(mvc["s"], np.minimum(mvc["s_dot_max"], 10.0), color="k", lw=1.0, label="maximum-velocity curve")
        first = next(iter(flights.values()), None)
        fastest = [1.0]
        if first is not None:
            ds = np.gradient(first["s_desired"], first["t"])
            ax.plot(first["s_desired"], ds, color="0.4", lw=1.0, ls="--", label="schedule")
            fastest.append(_finite_max(ds, 1.0))
        bound = own_bound(flights, scenario) if bound is None else bound
        if bound is not None:
            name, b = bound
            label = f"time-optimal catch-up of {LABELS.get(name, name)} ({b['after']:.2f} s)"
            ax.plot(b["profile"]["s"], b["profile"]["s_dot"], color="k", lw=1.6, ls="-.", label=label)
            fastest.append(_finite_max(b["profile"]["s_dot"], 1.0))
        for name, f in flights.items():
            release = (f.get("metrics") or {}).get("release_time_s")
            keep = f["t"] >= (scenario.after_release if release is None else release)
            # A jump of the foot point is a break: 1% of the path in one control step is far more
            # than any flight moves along it (0.01 s of path at 500 Hz and 5 times the schedule).
            s, s_dot = broken(f["s_closest"][keep], foot_point_speed(f, scenario.path)[keep], jump=0.01 * scenario.path.duration)
            ax.plot(s, s_dot, alpha=0.9, **line_style(name, 0.9))
        # Up to the fastest of the bound and the schedule: a flight that cuts across the path can
        # move its foot point far faster, and would flatten the rest.
        ax.set_ylim(0, 1.5 * max(fastest))
        ax.set_xlim(0, scenario.path.duration)
        ax.set_xlabel("s, path parameter [s of the nominal schedule]")
        ax.set_ylabel("ṡ, progress along the path [s/s]")
        _legend(fig, [ax], ncols=1 if _narrow(fig) else 3)
    return fig


def attitude_errors(flights: dict, scenario, fig=None, size=None):
    """The attitude-profile error of every flight over time: the angle between its attitude and
    the path's at its foot point (``attitude_error_max_deg`` and ``_rms_deg`` sum it up from t0),
    the holds shaded: what a vehicle whose attitude is its force direction (a quadrotor) cannot
    keep at zero while it accelerates. ``size``: :func:`figure_size`. Returns the Figure."""
    with style():
        fig = _figure(fig, figure_size(size, (7, 3.2), {"column": 3.6, "page": 2.8}))
        ax = fig.add_subplot(1, 1, 1)
        for name, f in flights.items():
            ax.plot(f["t"], scenario.path.attitude_error_deg(f["s_closest"], f["attitude"]), **line_style(name, 1.1))
        _shade_holds(ax, scenario.hold_windows)
        ax.axvline(scenario.t0, color="0.5", lw=0.6, ls=":", label="motion starts")
        ax.set_ylim(bottom=0)
        ax.set_ylabel("attitude error [deg]")
        ax.set_xlabel("time [s]")
        _legend(fig, [ax], ncols=2)
    return fig


def rotor_styles(vehicle) -> list[dict]:
    """Line style of each rotor in :func:`rotor_speeds`: its own colour, solid for a
    counter-clockwise rotor and dashed for a clockwise one (dotted and dash-dotted from the
    ninth rotor on), so no two rotors look alike; labelled with the rotor's index."""
    styles = []
    for i, (color, s) in enumerate(zip(cycle(ROTOR_COLORS), vehicle.spins)):
        ls = ("-", (0, (3, 2.5))) if i < len(ROTOR_COLORS) else (":", "-.")  # dashes open: a solid rotor under shows
        styles.append({"color": color, "ls": ls[0] if s > 0 else ls[1], "label": f"rotor {i} ({'ccw' if s > 0 else 'cw'})"})
    return styles


def rotor_speeds(flights: dict, scenario, fig=None, size=None):
    """Rotor speeds of every controller (one panel each, one line style per rotor) with the
    rotor limits. ``size``: :func:`figure_size` (at a column, the legend goes below). Returns
    the Figure."""
    with style():
        n = max(len(flights), 1)
        fig = _figure(fig, figure_size(size, (7.6, 1.7 * n + 0.9), {"column": 1.15 * n + 1.3, "page": 1.1 * n + 0.7}))
        w_min, w_max = scenario.vehicle.speed_limits
        styles = rotor_styles(scenario.vehicle)
        axes = [fig.add_subplot(n, 1, 1)]
        axes += [fig.add_subplot(n, 1, k + 1, sharex=axes[0], sharey=axes[0]) for k in range(1, n)]
        for ax, (name, f) in zip(axes, flights.items()):
            for i, st in enumerate(styles):
                ax.plot(f["t"], f["rotor_speeds"][:, i], lw=0.8, **st)
            ax.axhline(w_max.max(), color="k", lw=0.8, ls=(0, (1, 1)), label="rotor speed limits")
            ax.axhline(w_min.min(), color="k", lw=0.8, ls=(0, (1, 1)))
            _shade_holds(ax, scenario.hold_windows)
            ax.set_title(LABELS.get(name, name), loc="left", color=color(name))
            ax.set_ylabel("ω [rad/s]")
            if ax is not axes[-1]:
                ax.tick_params(labelbottom=False)
        axes[-1].set_xlabel("time [s]")
        if _narrow(fig):
            _legend(fig, axes, ncols=3)
        else:
            _legend(fig, axes, loc="outside right upper", ncols=1)
    return fig
