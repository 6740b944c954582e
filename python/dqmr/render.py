"""Video of flights: the logged flights replayed in a MuJoCo scene (offscreen, MUJOCO_GL=egl),
one vehicle per controller overlaid in its colour, the desired path drawn, the hold shown by
the ground turning amber. Encoded to MP4 by the ffmpeg that imageio-ffmpeg ships."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from . import plots
from .mujoco_backend import _airframe


def _rgba(hex_color: str, alpha: float = 1.0) -> str:
    h = hex_color.lstrip("#")
    return " ".join(f"{int(h[i:i + 2], 16) / 255:.3f}" for i in (0, 2, 4)) + f" {alpha}"


def scene(scenario, names: list[str]) -> str:
    """MJCF of the replay scene: the path as a chain of thin capsules, one mocap body per flight."""
    path = scenario.path
    p = path.position(np.linspace(0, path.duration, 400))
    segments = "\n".join(
        f'    <geom type="capsule" fromto="{a[0]:.4f} {a[1]:.4f} {a[2]:.4f} {b[0]:.4f} {b[1]:.4f} {b[2]:.4f}" '
        f'size="0.006" rgba="0 0 0 .5" contype="0" conaffinity="0"/>'
        for a, b in zip(p[:-1], p[1:]) if np.linalg.norm(b - a) > 1e-9
    )
    low = p[:, 2].min() - 1.0
    bodies = "\n".join(
        f'    <body name="{n}" mocap="true">\n{_airframe(scenario.vehicle, _rgba(plots.COLORS.get(n, "#333333")), sites=False)}\n    </body>'
        for n in names
    )
    return f"""<mujoco model="replay">
  <visual><global offwidth="1280" offheight="720"/></visual>
  <worldbody>
    <light pos="0 0 10" dir="0 0 -1" diffuse=".8 .8 .8"/>
    <geom name="ground" type="plane" size="20 20 0.01" pos="0 0 {low:.3f}" rgba=".93 .93 .93 1" contype="0" conaffinity="0"/>
{segments}
{bodies}
  </worldbody>
</mujoco>
"""


def render(scenario, flights: dict, out: Path, fps: int = 30, size: tuple[int, int] = (960, 540),
           duration: float | None = None) -> int:
    """Writes an MP4 of ``flights`` (controller name -> log) to ``out``; returns the frame count."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import imageio_ffmpeg

    names = list(flights)
    try:  # MuJoCo loads the GL backend named by MUJOCO_GL on import, and makes a context here
        import mujoco

        model = mujoco.MjModel.from_xml_string(scene(scenario, names))
        data = mujoco.MjData(model)
        renderer = mujoco.Renderer(model, size[1], size[0])
    except Exception as err:
        raise ValueError(f"no OpenGL backend for offscreen rendering (MUJOCO_GL={os.environ['MUJOCO_GL']}): "
                         f"{type(err).__name__}: {err}; install libEGL (Debian: libegl1) and use MUJOCO_GL=egl, "
                         "or libOSMesa with MUJOCO_GL=osmesa") from None
    camera = mujoco.MjvCamera()
    p = scenario.path.position(np.linspace(0, scenario.path.duration, 200))
    camera.lookat[:] = p.mean(axis=0)
    camera.distance = 2.2 * np.ptp(p[:, :2], axis=0).max() + 1.0
    camera.elevation, camera.azimuth = -40.0, 120.0
    ground = model.geom("ground").id
    t_end = min(f["t"][-1] for f in flights.values())
    if duration is not None:
        t_end = min(t_end, duration)
    times = np.arange(0.0, t_end, 1.0 / fps)
    writer = imageio_ffmpeg.write_frames(str(out), size, fps=fps, quality=7, macro_block_size=8)
    writer.send(None)
    for k, t in enumerate(times):
        for i, n in enumerate(names):
            f = flights[n]
            j = min(np.searchsorted(f["t"], t), len(f["t"]) - 1)
            data.mocap_pos[i] = f["position"][j]
            data.mocap_quat[i] = f["attitude"][j]
        held = any(a <= t < b for a, b in scenario.hold_windows)
        model.geom_rgba[ground] = [1.0, 0.85, 0.55, 1] if held else [0.93, 0.93, 0.93, 1]
        mujoco.mj_forward(model, data)
        renderer.update_scene(data, camera)
        writer.send(np.ascontiguousarray(renderer.render()))
        if k % 30 == 0 or k == len(times) - 1:
            bar = "#" * int(30 * (k + 1) / len(times))
            print(f"\rrendering [{bar:<30}] {k + 1}/{len(times)} frames", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    writer.close()
    renderer.close()
    return len(times)
