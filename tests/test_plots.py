"""The figures (dqmr.plots, the compare figure) and the video frames (dqmr.render): what they
show, measured on the drawn artists and pixels, and that they leave matplotlib's state alone."""

import copy
import ctypes.util
import itertools
import os
import re
import subprocess
import sys

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure

import dqmr
from dqmr import compare, plots

if ctypes.util.find_library("EGL") is not None:  # MuJoCo picks its GL backend when imported
    os.environ.setdefault("MUJOCO_GL", "egl")

CONTROLLERS = ["tracking", "pid", "regulation", "recovery", "recovery-paper", "recovery-optimal"]


@pytest.fixture(scope="module")
def short():
    """The paper's scenario cut to 24 s: the hold (9 to 16 s) and the largest λ of every
    controller (recovery-paper's, at 22 s) are in it."""
    spec = copy.deepcopy(dqmr.Scenario.paper().spec)
    spec["duration"] = 24.0
    s = dqmr.Scenario(spec)
    return s, s.run(CONTROLLERS)


@pytest.fixture(scope="module")
def figures(short):
    s, flights = short
    bound = plots.own_bound(flights, s)
    figs = {
        "fig2_paths": plots.fig2_paths(flights, s),
        "fig3_metrics": plots.fig3_metrics(flights, s, bound=bound),
        "rotor_speeds": plots.rotor_speeds(flights, s),
        "phase_plane": plots.phase_plane(flights, s, bound=bound),
        "attitude_errors": plots.attitude_errors(flights, s),
        "backends": compare.figure({"native": flights, "mujoco": flights}, s),
    }
    for fig in figs.values():
        fig.canvas.draw()
    yield figs
    import matplotlib.pyplot as plt

    for fig in figs.values():
        plt.close(fig)


def test_figures_are_returned_and_leave_backend_and_rcparams_alone(short):
    s, flights = short
    backend = matplotlib.get_backend()
    before = copy.deepcopy(dict(matplotlib.rcParams))
    figs = [
        plots.fig2_paths(flights, s),
        plots.fig3_metrics(flights, s),
        plots.rotor_speeds(flights, s),
        plots.phase_plane(flights, s),
        compare.figure({"native": flights, "mujoco": flights}, s),
    ]
    for fig in figs:
        assert isinstance(fig, Figure) and fig.axes
        fig.canvas.draw()
    assert matplotlib.get_backend() == backend
    after = dict(matplotlib.rcParams)
    assert {k for k in before if before[k] != after[k]} == set()
    # The style is applied inside: the figures have it, rcParams do not.
    assert figs[1].axes[0].yaxis.label.get_fontsize() == plots.STYLE["axes.labelsize"] != matplotlib.rcParams["font.size"]
    assert all(ax.xaxis.get_gridlines()[0].get_visible() for ax in figs[1].axes)
    import matplotlib.pyplot as plt

    for fig in figs:
        plt.close(fig)


def test_importing_and_plotting_keeps_the_users_backend(tmp_path):
    # In a fresh interpreter: importing dqmr.plots imports no pyplot; a backend the user chose
    # (svg here) is still the backend after plotting; headless() then changes nothing, and in
    # another fresh interpreter, with no backend chosen, it selects Agg.
    code = f"""
import copy, sys
import matplotlib
import dqmr, dqmr.plots as plots
assert "matplotlib.pyplot" not in sys.modules
matplotlib.use("svg")
spec = copy.deepcopy(dqmr.Scenario.paper().spec); spec["duration"] = 17.0
s = dqmr.Scenario(spec); flights = s.run(["regulation"])
before = dict(matplotlib.rcParams)
fig = plots.fig3_metrics(flights, s, bound=None)
written = plots.save(fig, {str(tmp_path)!r}, "f3")
assert matplotlib.get_backend() == "svg", matplotlib.get_backend()
assert dict(matplotlib.rcParams) == before
assert plots.headless() == "svg" and matplotlib.get_backend() == "svg"
assert [p.name for p in written] == ["f3.png", "f3.pdf"]
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    code = "import matplotlib, dqmr.plots as p; assert p.headless().lower() == 'agg' == matplotlib.get_backend().lower()"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr


def test_3d_paths_have_equal_units_and_a_top_view(figures, short):
    fig = figures["fig2_paths"]
    (ax3,) = [ax for ax in fig.axes if ax.name == "3d"]
    spans = np.array([np.ptp(ax3.get_xlim()), np.ptp(ax3.get_ylim()), np.ptp(ax3.get_zlim())])
    box = np.asarray(ax3.get_box_aspect())
    # The same length of box per metre on every axis.
    assert box / spans == pytest.approx(np.full(3, box[0] / spans[0]), rel=1e-9)
    _, flights = short
    every = np.concatenate([f["position"] for f in flights.values()])
    for lim, v in zip([ax3.get_xlim(), ax3.get_ylim(), ax3.get_zlim()], every.T):
        assert lim[0] <= v.min() and v.max() <= lim[1]
    # The top view: x and y, as many pixels per metre on both.
    (top,) = [ax for ax in fig.axes if ax.get_title() == "(b) top view"]
    assert top.get_xlabel() == "x [m]" and top.get_ylabel() == "y [m]"
    origin, unit = top.transData.transform([[0, 0], [1, 1]])
    px = unit - origin
    assert abs(px[0]) == pytest.approx(abs(px[1]), rel=1e-6)
    assert len(top.lines) == 1 + len(flights)


def test_lambda_axis_shows_the_largest_lambda_of_every_flight(figures, short):
    _, flights = short
    ax = figures["fig3_metrics"].axes[1]
    assert "λ" in ax.get_ylabel()
    low, high = ax.get_ylim()
    assert low == 0
    peaks = {name: np.nanmax(f["lambda"]) for name, f in flights.items()}
    assert max(peaks.values()) > 0.5  # recovery-paper's, at 22 s
    for name, peak in peaks.items():
        assert high >= peak, name
    # Every peak is drawn inside the axes: its display height is below the top of the axes.
    top_px = ax.get_window_extent().y1
    for line in ax.lines[: len(flights)]:
        y = ax.transData.transform(line.get_xydata())[:, 1]
        assert np.nanmax(y) <= top_px + 0.5


def _visible_points(ax, line):
    """Display coordinates of the points of ``line`` inside its axes (clipped points are not drawn)."""
    xy = line.get_transform().transform(np.asarray(line.get_xydata(), dtype=float))
    box = ax.get_window_extent()
    ok = np.isfinite(xy).all(axis=1) & (xy[:, 0] >= box.x0) & (xy[:, 0] <= box.x1) & (xy[:, 1] >= box.y0) & (xy[:, 1] <= box.y1)
    return xy[ok]


@pytest.mark.parametrize("name", ["fig2_paths", "fig3_metrics", "rotor_speeds", "phase_plane", "attitude_errors", "backends"])
def test_legends_hide_no_data(figures, name):
    fig = figures[name]
    renderer = fig.canvas.get_renderer()
    legends = [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]
    assert legends, name
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax in fig.axes:
            for line in ax.lines:
                xy = _visible_points(ax, line)
                inside = (xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0) & (xy[:, 1] < box.y1)
                assert not inside.any(), (name, line.get_label(), xy[inside][:3])
            if ax.name != "3d":  # and no part of the plotting area under it
                assert not box.overlaps(ax.get_window_extent(renderer)), (name, ax.get_title())


def test_rotors_are_told_apart_and_named(figures, short):
    s, flights = short
    fig = figures["rotor_speeds"]
    n = s.vehicle.n_rotors
    axes = [ax for ax in fig.axes if ax.get_title(loc="left")]
    assert len(axes) == len(flights)
    for ax, (name, f) in zip(axes, flights.items()):
        rotors = [line for line in ax.lines if re.match(r"rotor \d+ ", line.get_label())]
        assert len(rotors) == n
        looks = [(matplotlib.colors.to_hex(line.get_color()), line.get_linestyle()) for line in rotors]
        assert len(set(looks)) == n, looks
        # Counter-clockwise rotors solid, clockwise dashed.
        assert [ls for _, ls in looks] == ["-" if spin > 0 else "--" for spin in s.vehicle.spins]
        for i, line in enumerate(rotors):
            assert np.array_equal(line.get_ydata(), f["rotor_speeds"][:, i])
        assert ax.get_title(loc="left") == plots.LABELS[name]
    (legend,) = fig.legends
    texts = [t.get_text() for t in legend.get_texts()]
    for i in range(n):
        assert any(re.fullmatch(rf"rotor {i} \((c)?cw\)", t) for t in texts), (i, texts)


UNIT = re.compile(r"\[[^\]]+\]")


@pytest.mark.parametrize("name", ["fig2_paths", "fig3_metrics", "rotor_speeds", "phase_plane", "attitude_errors", "backends"])
def test_every_axis_with_tick_labels_has_a_unit(figures, name):
    fig = figures[name]
    checked = 0
    for ax in fig.axes:
        axes = [("x", ax.xaxis, ax.get_xticklabels()), ("y", ax.yaxis, ax.get_yticklabels())]
        if ax.name == "3d":
            axes.append(("z", ax.zaxis, ax.get_zticklabels()))
        for which, axis, ticks in axes:
            if any(t.get_visible() and t.get_text() for t in ticks):
                label = axis.get_label_text()
                assert UNIT.search(label), (name, ax.get_title(), which, label)
                checked += 1
    assert checked >= 2


def test_figures_go_into_the_callers_figure_and_save_writes_and_closes_them(short, tmp_path):
    import matplotlib.pyplot as plt

    s, flights = short
    # Into a figure of the caller's (not pyplot's), and save() writing and closing pyplot's.
    mine = Figure(figsize=(6, 4))
    assert plots.phase_plane(flights, s, fig=mine) is mine and len(mine.axes) == 1
    fig = plots.fig2_paths(flights, s)
    assert fig.number in plt.get_fignums()
    written = plots.save(fig, tmp_path / "new", "paths")
    assert [p.name for p in written] == ["paths.png", "paths.pdf"] and all(p.stat().st_size > 10_000 for p in written)
    assert fig.number not in plt.get_fignums()


# Video frames: MuJoCo offscreen (skipped without MuJoCo or an OpenGL backend for it).


def _frames(*args, **kwargs):
    pytest.importorskip("mujoco", reason="MuJoCo (the mujoco extra) is not installed")
    from dqmr import render

    try:
        return list(render.frames(*args, **kwargs))
    except ValueError as err:
        if "no OpenGL backend" in str(err):
            pytest.skip(f"no offscreen OpenGL here: {err}")
        raise


def _matches(image: np.ndarray, hex_color: str) -> np.ndarray:
    """Pixels of the hue of ``hex_color`` (lit or shaded: any value, some saturation)."""
    hsv = matplotlib.colors.rgb_to_hsv(image / 255.0)
    target = matplotlib.colors.rgb_to_hsv(matplotlib.colors.to_rgb(hex_color))
    hue = np.abs((hsv[..., 0] - target[0] + 0.5) % 1 - 0.5)
    return (hue < 0.05) & (hsv[..., 1] > 0.25) & (hsv[..., 2] > 0.15)


@pytest.fixture(scope="module")
def hover():
    """10 s of the paper's path without the hold: hovering until 5 s, then 5 s along it."""
    spec = copy.deepcopy(dqmr.Scenario.paper().spec)
    spec["duration"], spec["disturbances"] = 10.0, []
    s = dqmr.Scenario(spec)
    return s, s.run(["tracking", "regulation"])


@pytest.mark.parametrize("name", ["tracking", "regulation"])
def test_frames_show_the_vehicle_in_its_controllers_colour_and_its_trail(hover, name):
    from dqmr import render

    s, flights = hover
    f = flights[name]
    size = (192, 108)
    times = np.array([2.0, 9.0])
    hovering, moving = _frames(s, {name: f}, times, size, "overlay", draft=True)
    lookat, distance = render.camera_view(s, size, 1)
    radius = render.airframe_radius(s.vehicle) * render.vehicle_scale(s)
    _, _, right = render._basis()
    rows, cols = np.mgrid[: size[1], : size[0]]
    line = render._line_height(size[1])
    for image, t in zip((hovering, moving), times):
        p = f["position"][np.searchsorted(f["t"], t)]
        (c, r), edge = render.project(np.stack([p, p + radius * right]), lookat, distance, size)
        reach = np.hypot(*(edge - (c, r)))
        assert reach > 5  # the vehicle is more than a few pixels across
        disc = np.hypot(cols - c, rows - r) <= reach
        match = _matches(image, plots.COLORS[name])
        # Hub, arms and rotor discs in the colour: a third of the vehicle's disc (the hub alone
        # would be 4 %), and, hovering with no trail, hardly anything of it elsewhere but the label.
        assert match[disc].mean() > 0.2, (t, match[disc].mean())
        if t < s.t0:
            body = (rows >= line) & (rows < size[1] - line) & ~disc
            assert match[body].sum() <= 3
    # The trail: the colour where the vehicle was 2 s before, outside the vehicle itself.
    earlier = f["position"][np.searchsorted(f["t"], 7.0)]
    (c, r), (c1, r1) = render.project(np.stack([earlier, f["position"][np.searchsorted(f["t"], 9.0)]]), lookat, distance, size)
    assert np.hypot(c - c1, r - r1) > reach + 3
    window = (np.abs(cols - c) <= 2) & (np.abs(rows - r) <= 2)
    assert _matches(moving, plots.COLORS[name])[window].any()


def test_frames_draw_the_path_and_trails_as_shadowless_lines(hover):
    pytest.importorskip("mujoco", reason="MuJoCo (the mujoco extra) is not installed")
    import mujoco

    from dqmr import render

    s, flights = hover
    # The scene has no path geoms (the path is drawn per frame, as decor lines).
    model = mujoco.MjModel.from_xml_string(render.scene(s, list(flights), (64, 36)))
    per_vehicle = 1 + 2 * s.vehicle.n_rotors
    assert model.ngeom == 1 + len(flights) * per_vehicle
    scn = mujoco.MjvScene(model, maxgeom=100)
    lines = render._Lines(scn)
    lines.add(s.path.position(np.linspace(0, 5, 11)), render.PATH_RGBA, 1.0)
    assert scn.ngeom == 10
    for i in range(scn.ngeom):
        g = scn.geoms[i]
        assert g.type == mujoco.mjtGeom.mjGEOM_LINE and g.castshadow == 0 and g.category == mujoco.mjtCatBit.mjCAT_DECOR
        assert g.rgba[3] < 0.995  # drawn once, in the transparent pass
    with pytest.raises(ValueError, match="layout = 'grid'"):
        _frames(s, flights, np.array([1.0]), (64, 36), "grid")


def test_render_says_how_long_it_will_take(hover, tmp_path, capsys):
    pytest.importorskip("imageio_ffmpeg", reason="imageio-ffmpeg (the mujoco extra) is not installed")
    _frames(*hover, np.array([0.0]), (32, 18), draft=True)  # skips without offscreen GL
    from dqmr import render

    s, flights = hover
    n = render.render(
        s, {"regulation": flights["regulation"]}, tmp_path / "v.mp4", fps=4, size=(64, 36), duration=1.5, draft=True
    )
    assert n == 6
    err = capsys.readouterr().err
    estimate = re.search(r"rendering 6 frames of 64x36: (\d+\.\d+) s per frame, about (\d+):(\d\d) in all", err)
    assert estimate, err
    assert err.index(estimate.group(0)) < err.index("6/6 frames")  # before the end, not after
    assert 0 < float(estimate.group(1)) < 5


def test_the_figures_bound_is_the_flights_own(short):
    # From the flight's foot point and foot-point speed at its release (Python's arrays) the
    # same bound as its metrics' (the core's meter): the figures draw a state a flight was in.
    s, flights = short
    name, bound = plots.own_bound(flights, s)
    assert name == "recovery-optimal"
    assert bound["after"] == pytest.approx(flights[name]["metrics"]["catch_up_bound_s"], rel=1e-9)
    other, theirs = plots.own_bound(flights, s, "regulation")
    assert other == "regulation"
    assert theirs["after"] == pytest.approx(flights["regulation"]["metrics"]["catch_up_bound_s"], rel=1e-9)


def test_pdfs_embed_truetype_fonts_and_svgs_keep_text(short, tmp_path):
    # IEEE's PDF checks refuse Type 3 fonts: every font of a figure's PDF is TrueType (Type 42:
    # a Type0 font over a CIDFontType2, with its FontFile2 stream), and an SVG's text stays
    # <text>, not glyph paths.
    s, flights = short
    (pdf,) = [p for p in plots.save(plots.fig3_metrics(flights, s), tmp_path, "f") if p.suffix == ".pdf"]
    data = pdf.read_bytes()
    fonts = re.findall(rb"/Subtype\s*/(\w+)", data)
    assert fonts and set(fonts) <= {b"Type0", b"CIDFontType2", b"TrueType"} and b"/FontFile2" in data, fonts
    with plots.style():
        plots.phase_plane(flights, s).savefig(tmp_path / "f.svg")
    svg = (tmp_path / "f.svg").read_text()
    assert "<text" in svg and "progress along the path" in svg


def test_every_legend_entry_looks_unlike_the_others(figures):
    # Distinct in colour or dash: the desired path (black dashed) and the scheduled attitude
    # (grey dotted), PD tracking (red, solid) and PID (orange, dashed).
    for name in ("fig2_paths", "fig3_metrics", "phase_plane"):
        (legend,) = figures[name].legends
        lines = [h for h in legend.legend_handles if isinstance(h, matplotlib.lines.Line2D)]
        looks = [(matplotlib.colors.to_hex(h.get_color()), str(h.get_linestyle())) for h in lines]
        assert len(set(looks)) == len(looks), (name, looks)


def test_yaw_is_unwrapped_and_foot_point_jumps_are_breaks(short):
    # The yaw-ramp scenario turns twice round: its yaw line climbs through 720° without a step
    # (a wrapped one jumps by 360° twice).
    s = dqmr.Scenario.bundled("yaw-ramp")
    flights = s.run(["regulation"])
    fig = plots.fig2_paths(flights, s)
    yaw_axis = next(ax for ax in fig.axes if ax.get_ylabel() == "yaw [deg]")
    (line,) = [ln for ln in yaw_axis.lines if ln.get_label() == plots.LABELS["regulation"]]
    yaw = np.asarray(line.get_ydata())
    assert np.abs(np.diff(yaw)).max() < 5 and yaw.max() - yaw.min() > 700
    # On the paper's spiral, tracking cuts across a loop after the hold: in the phase plane each
    # flight's line breaks where its foot point jumps, instead of joining the two ends.
    s, flights = short
    ax = plots.phase_plane(flights, s).axes[0]
    jump = 0.01 * s.path.duration
    tracking = next(ln for ln in ax.lines if ln.get_label() == plots.LABELS["tracking"])
    x = np.asarray(tracking.get_xdata())
    assert np.isnan(x).any()  # it does jump
    for ln in ax.lines:
        if ln.get_label() in [plots.LABELS[c] for c in CONTROLLERS]:
            x = np.asarray(ln.get_xdata())
            steps = np.abs(np.diff(x))
            assert (steps[np.isfinite(steps)] <= jump).all(), ln.get_label()


def _text_boxes(fig) -> list:
    """Every visible text of a drawn figure with its box in display coordinates: tick labels of
    ticks in view, axis labels, offsets, titles, legends (texts and whole boxes) and figure texts.
    A 3-D axes gives one box per axis (ticks and label: its labels' own boxes are not
    measurable after its draw) and its title."""
    renderer = fig.canvas.get_renderer()
    texts, boxes = [], []
    for ax in fig.axes:
        if ax.name == "3d":
            boxes += [(axis, axis.get_tightbbox(renderer)) for axis in (ax.xaxis, ax.yaxis, ax.zaxis)]
            texts.append(ax.title)
            continue
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            tol = 1e-9 * (1 + hi - lo)
            texts += [t for loc, t in zip(axis.get_majorticklocs(), axis.get_majorticklabels()) if lo - tol <= loc <= hi + tol]
            texts += [axis.label, axis.get_offset_text()]
        texts += [ax.title, ax._left_title, ax._right_title]
    for legend in [*fig.legends, *(ax.get_legend() for ax in fig.axes if ax.get_legend() is not None)]:
        texts += legend.get_texts()
        boxes.append((legend, legend.get_window_extent(renderer)))
    texts += fig.texts
    return boxes + [(t, t.get_window_extent(renderer)) for t in texts if t.get_visible() and t.get_text().strip()]


def _clashes(fig) -> list:
    """Texts that leave the figure or overlap another (a legend's own texts and a 3-D axes' own
    axes, which meet at its box's corners, aside)."""
    fig.canvas.draw()
    width, height = fig.canvas.get_width_height()
    boxes = _text_boxes(fig)
    name = lambda a: a.get_text()[:30] if hasattr(a, "get_text") else type(a).__name__  # noqa: E731
    out = [("outside", name(a)) for a, b in boxes if b.x0 < -0.5 or b.y0 < -0.5 or b.x1 > width + 0.5 or b.y1 > height + 0.5]
    for (a, box_a), (b, box_b) in itertools.combinations(boxes, 2):
        mine = any(hasattr(x, "get_texts") and y in x.get_texts() for x, y in ((a, b), (b, a)))
        same_3d = not hasattr(a, "get_text") and not hasattr(b, "get_text") and getattr(a, "axes", 1) is getattr(b, "axes", 2)
        if box_a.overlaps(box_b) and not mine and not same_3d:
            out.append(("overlap", name(a), name(b)))
    return out


@pytest.fixture(scope="module")
def wide():
    """The paper's spiral ten times wider (30 m across), 24 s of PD tracking and regulation."""
    spec = copy.deepcopy(dqmr.Scenario.paper().spec)
    spec["duration"] = 24.0
    spec["path"]["r"] = 10.0
    s = dqmr.Scenario(spec)
    return s, s.run(["tracking", "regulation"])


@pytest.mark.slow
@pytest.mark.parametrize("size", [None, "column", "page", (6.0, 7.5)])
@pytest.mark.parametrize("name", ["fig2_paths", "fig3_metrics", "rotor_speeds", "phase_plane", "attitude_errors"])
def test_no_text_leaves_the_figure_or_overlaps_another_at_each_size(short, wide, name, size):
    # As a reviewer looks: at each preset and on a path ten times wider, every label, tick label,
    # title and legend inside the figure and clear of every other; the figure the size asked.
    for s, flights in (short, wide):
        fig = getattr(plots, name)(flights, s, size=size)
        try:
            assert _clashes(fig) == [], (name, size)
            if size is not None:
                width = plots.SIZES[size] if isinstance(size, str) else size[0]
                assert fig.get_figwidth() == pytest.approx(width)
        finally:
            import matplotlib.pyplot as plt

            plt.close(fig)


def test_sizes_are_named_and_checked(short):
    s, flights = short
    assert plots.parse_size("column") == "column" and plots.parse_size("3.5,2.6") == (3.5, 2.6)
    for bad, message in (
        ("colum", "expected column, page or W,H"),
        ("3,x", "expected column, page or W,H"),
        ("0.5,2", "from 1 to 40 inches"),
    ):
        with pytest.raises(ValueError, match=message):
            plots.parse_size(bad)
    with pytest.raises(ValueError, match=r"size = 'wide': expected one of 'column', 'page'"):
        plots.fig3_metrics(flights, s, size="wide")


def test_one_flight_that_would_squash_the_delay_axis_is_clipped_and_says_so(figures, short):
    # Recovery as printed runs 27 m ahead where every other flight stays within 8 m: the Δ axis
    # shows every other flight whole, and a marker in the legend gives the clipped one's extreme.
    _, flights = short
    ax = figures["fig3_metrics"].axes[0]
    low, high = ax.get_ylim()
    lows = {name: float(np.nanmin(f["delta"])) for name, f in flights.items()}
    assert lows["recovery-paper"] < low
    for name, f in flights.items():
        if name != "recovery-paper":
            assert low <= lows[name] and float(np.nanmax(f["delta"])) <= high, name
    texts = [t.get_text() for t in figures["fig3_metrics"].legends[0].get_texts()]
    assert f"{plots.LABELS['recovery-paper']}: off the axis, down to {lows['recovery-paper']:.1f} m" in texts
    # Flights of like ranges are drawn whole.
    assert plots.squashing({"a": np.array([0.0, 5.0]), "b": np.array([-1.0, 4.0])}) == (None, (-1.0, 5.0))


def _grey(colour) -> float:
    """Relative luminance (WCAG): the grey a colour prints as."""
    linear = [c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4 for c in matplotlib.colors.to_rgb(colour)]
    return 0.2126 * linear[0] + 0.7152 * linear[1] + 0.0722 * linear[2]


def test_controllers_stay_apart_in_grey_print():
    # Two built-in controllers whose colours print within 0.1 of each other in grey differ in
    # dash; every one differs from every other in colour or dash (so also for readers who do
    # not tell red from green, which tracking and recovery are).
    styles = {name: plots.line_style(name, 1.0) for name in plots.LABELS}
    for a, b in itertools.combinations(styles, 2):
        if abs(_grey(styles[a]["color"]) - _grey(styles[b]["color"])) < 0.1:
            assert styles[a]["ls"] != styles[b]["ls"], (a, b)
    assert styles["tracking"]["ls"] != styles["recovery"]["ls"]
    assert styles["recovery-optimal"]["ls"] == "-"
