"""Video of flights: the logged flights replayed in a MuJoCo scene (offscreen, MUJOCO_GL=egl),
one vehicle per controller in its colour, overlaid in one view or side by side in panels with
the same camera, like the paper's video; the desired path drawn, the hold shown by the ground
turning amber, labels and the time burnt in. Encoded to MP4 by the ffmpeg that imageio-ffmpeg
ships."""

from __future__ import annotations

import functools
import os
import sys
from pathlib import Path

import numpy as np

from . import plots
from .mujoco_backend import _airframe, path_trace


def _rgba(hex_color: str, alpha: float = 1.0) -> str:
    h = hex_color.lstrip("#")
    return " ".join(f"{int(h[i : i + 2], 16) / 255:.3f}" for i in (0, 2, 4)) + f" {alpha}"


def scene(scenario, names: list[str], size: tuple[int, int] = (1280, 720), draft: bool = False) -> str:
    """MJCF of the replay scene: the path as a chain of thin capsules, one mocap body per flight;
    ``draft`` drops shadows and multisampling (about 3 times faster with software GL)."""
    segments, low = path_trace(scenario.path)
    bodies = "\n".join(
        f'    <body name="{n}" mocap="true">\n{_airframe(scenario.vehicle, _rgba(plots.COLORS.get(n, "#333333")), sites=False)}\n    </body>'
        for n in names
    )
    return f"""<mujoco model="replay">
  <visual>{'<quality shadowsize="0" offsamples="0"/>' if draft else ""}<global offwidth="{max(size[0], 1280)}" offheight="{max(size[1], 720)}"/></visual>
  <worldbody>
    <light pos="0 0 10" dir="0 0 -1" diffuse=".8 .8 .8"/>
    <geom name="ground" type="plane" size="20 20 0.01" pos="0 0 {low:.3f}" rgba=".93 .93 .93 1" contype="0" conaffinity="0"/>
{segments}
{bodies}
  </worldbody>
</mujoco>
"""


@functools.lru_cache(maxsize=256)
def _text(text: str, color: str, height: int) -> np.ndarray:
    """``text`` in ``color`` on white, ``height`` pixels tall, as an RGB array."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    width = int(0.7 * height * len(text)) + height  # cropped to the ink below
    fig = Figure(figsize=(width / 100, height / 100), dpi=100)
    canvas = FigureCanvasAgg(fig)
    fig.text(0.5 * height / width, 0.5, text, color=color, va="center", ha="left", fontsize=0.5 * height * 72 / 100)
    canvas.draw()
    image = np.asarray(canvas.buffer_rgba())[:, :, :3]
    inked = np.flatnonzero((image < 250).any(axis=(0, 2)))
    right = inked[-1] + height // 4 if inked.size else 1
    return image[:, :right].copy()


def _stamp(image: np.ndarray, label: np.ndarray, row: int, col: int = 0) -> None:
    """Pastes ``label`` onto ``image`` at (row, col), cropped to fit."""
    h = min(label.shape[0], image.shape[0] - row)
    w = min(label.shape[1], image.shape[1] - col)
    if h > 0 and w > 0:
        image[row : row + h, col : col + w] = label[:h, :w]


LAYOUTS = ("overlay", "side-by-side")


def frames(
    scenario, flights: dict, times: np.ndarray, size: tuple[int, int] = (960, 540), layout: str = "overlay", draft: bool = False
):
    """The frames of ``flights`` (controller name -> log) at ``times``, as RGB arrays of
    ``size`` (W, H): all vehicles in one view (``overlay``) or one panel per controller
    (``side-by-side``, the same camera in each), labelled, with the time and the hold shown."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout = {layout!r}: expected one of {', '.join(LAYOUTS)}")
    os.environ.setdefault("MUJOCO_GL", "egl")
    names = list(flights)
    panels = [names] if layout == "overlay" else [[n] for n in names]
    width = size[0] // len(panels) // 2 * 2
    if width < 16:
        raise ValueError(f"size = {list(size)}: {len(panels)} panels need at least 16 pixels of width each")
    try:  # MuJoCo loads the GL backend named by MUJOCO_GL on import, and makes a context here
        import mujoco

        model = mujoco.MjModel.from_xml_string(scene(scenario, names, size, draft))
        data = mujoco.MjData(model)
        renderer = mujoco.Renderer(model, size[1], width)
    except Exception as err:
        raise ValueError(
            f"no OpenGL backend for offscreen rendering (MUJOCO_GL={os.environ['MUJOCO_GL']}): "
            f"{type(err).__name__}: {err}; install libEGL (Debian: libegl1) and use MUJOCO_GL=egl, "
            "or libOSMesa with MUJOCO_GL=osmesa"
        ) from None
    camera = mujoco.MjvCamera()
    p = scenario.path.position(np.linspace(0, scenario.path.duration, 200))
    camera.lookat[:] = p.mean(axis=0)
    camera.distance = (1.2 + 0.6 * max(1.0, size[1] / width)) * np.ptp(
        p[:, :2], axis=0
    ).max() + 1.0  # the path fills a panel of any shape
    camera.elevation, camera.azimuth = -40.0, 120.0
    ground = model.geom("ground").id
    line = max(size[1] // 18, 10)
    far = np.array([0.0, 0.0, -1e4])  # where a panel's other vehicles go, out of view
    try:
        for t in times:
            poses = {}
            for n in names:
                f = flights[n]
                j = min(np.searchsorted(f["t"], t), len(f["t"]) - 1)
                poses[n] = (f["position"][j], f["attitude"][j])
            held = any(a <= t < b for a, b in scenario.hold_windows)
            model.geom_rgba[ground] = [1.0, 0.85, 0.55, 1] if held else [0.93, 0.93, 0.93, 1]
            images = []
            for k, group in enumerate(panels):
                for i, n in enumerate(names):
                    data.mocap_pos[i] = poses[n][0] if n in group else far
                    data.mocap_quat[i] = poses[n][1]
                mujoco.mj_forward(model, data)
                renderer.update_scene(data, camera)
                image = renderer.render().copy()
                for r, n in enumerate(group):
                    _stamp(image, _text(plots.LABELS.get(n, n), plots.COLORS.get(n, "#333333"), line), r * line)
                if k == 0:
                    _stamp(image, _text(f"t = {t:5.1f} s" + ("  held" if held else ""), "#000000", line), size[1] - line)
                images.append(image)
            yield np.ascontiguousarray(np.hstack(images))
    finally:
        renderer.close()


def render(
    scenario,
    flights: dict,
    out: Path,
    fps: int = 30,
    size: tuple[int, int] = (960, 540),
    duration: float | None = None,
    layout: str = "overlay",
    draft: bool = False,
) -> int:
    """Writes an MP4 of ``flights`` (controller name -> log) to ``out`` (see :func:`frames`);
    returns the frame count."""
    import imageio_ffmpeg

    t_end = min(f["t"][-1] for f in flights.values())
    if duration is not None:
        t_end = min(t_end, duration)
    times = np.arange(0.0, t_end, 1.0 / fps)
    writer = None
    for k, frame in enumerate(frames(scenario, flights, times, size, layout, draft)):
        if writer is None:
            writer = imageio_ffmpeg.write_frames(
                str(out), (frame.shape[1], frame.shape[0]), fps=fps, quality=7, macro_block_size=2
            )
            writer.send(None)
        writer.send(frame)
        if k % 30 == 0 or k == len(times) - 1:
            bar = "#" * int(30 * (k + 1) / len(times))
            print(f"\rrendering [{bar:<30}] {k + 1}/{len(times)} frames", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    if writer is not None:
        writer.close()
    return len(times)
