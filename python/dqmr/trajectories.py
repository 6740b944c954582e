"""Paths to fly: a geometry α(s) with an attitude profile, and the schedule s = σ(t).

Every shape's parameter s is in seconds of nominal flight. Methods take a scalar or an array of
s and return arrays shaped like the input with the trailing dimensions of the quantity.

```pycon
>>> from dqmr.trajectories import Spiral
>>> p = Spiral(r=1.0, kappa=0.05, zeta=0.5, duration=40.0, attitude={"roll_amp_deg": 5, "roll_freq": 0.8})
>>> p.position(0.0).round(6).tolist()
[1.0, 0.0, 0.0]

```
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path as FilePath

import numpy as np

from . import _core
from ._arrays import floats
from .errors import ScenarioError


def _vectorized(fn, x):
    x = floats("s", x)
    out = fn(np.ascontiguousarray(x.reshape(-1)))
    return out.reshape(x.shape + out.shape[1:])


class Path:
    """A geometry with its attitude profile, built from a dict with the keys of a ``[path]``
    table (see ``docs/paths.md``)."""

    def __init__(self, spec: dict):
        self.spec = dict(spec)
        self._core = _core.Path.from_dict(self.spec)

    @classmethod
    def _wrap(cls, core: _core.Path, spec: dict) -> Path:
        path = cls.__new__(cls)
        path.spec, path._core = dict(spec), core
        return path

    @classmethod
    def from_toml(cls, file: str | FilePath) -> Path:
        """A path from a TOML file holding a ``[path]`` table (or only the path's keys)."""
        import tomllib

        data = tomllib.loads(FilePath(file).read_text())
        return cls(data.get("path", data))

    @property
    def duration(self) -> float:
        """End of the parameter range, s."""
        return self._core.duration

    @property
    def length(self) -> float:
        """Total arc length, m."""
        return self._core.length

    def position(self, s):
        """α(s), shape (..., 3)."""
        return _vectorized(self._core.position, s)

    def position_derivatives(self, s):
        """[α, α', α'', α'''] in s, shape (..., 4, 3)."""
        return _vectorized(self._core.position_derivatives, s)

    def attitude(self, s):
        """Attitude quaternion [w, x, y, z] (body to world), shape (..., 4)."""
        return _vectorized(self._core.attitude, s)

    def attitude_error_deg(self, s, attitudes):
        """The attitude-profile error, degrees, shape (N,): the angle between each of
        ``attitudes`` (N, 4 unit quaternions [w, x, y, z], body to world) and the path's
        attitude at ``s`` (N,), a flight's foot points (``s_closest``)."""
        s = np.ascontiguousarray(floats("s", s).reshape(-1))
        return self._core.attitude_error_deg(s, np.ascontiguousarray(np.atleast_2d(floats("attitudes", attitudes))))

    def output_derivatives(self, s):
        """[y_d, y_d', y_d'', y_d'''] with y_d = [vec q_r; vec q_d], shape (..., 4, 6)."""
        return _vectorized(self._core.output_derivatives, s)

    def arc_length(self, s):
        """L(s) from s = 0, m; s is clamped to [0, duration], as L⁻¹ is."""
        return _vectorized(self._core.arc_length, s)

    def parameter_at_length(self, length):
        """L⁻¹, clamped to [0, duration]."""
        return _vectorized(self._core.parameter_at_length, length)

    def closest(self, points, window: float = 1.0):
        """Foot points (s, distance) of a sequence of points (N, 3), followed continuously."""
        pts = np.atleast_2d(floats("points", points))
        return self._core.closest(pts, window)

    def closest_global(self, points):
        """Foot points (s, distance) of points (N, 3) over the whole path, each independently."""
        pts = np.atleast_2d(floats("points", points))
        return self._core.closest_global(pts)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.spec})"


def _attitude(attitude: dict | None) -> dict:
    return dict(attitude or {})


class Spiral(Path):
    """Eq. (33): r (1 + κ s) [cos(ζ s + θ_in), sin(ζ s + θ_in)] about ``center``."""

    def __init__(self, r=1.0, kappa=0.05, zeta=0.5, theta_in_deg=0.0, center=(0.0, 0.0, 0.0), duration=40.0, attitude=None):
        super().__init__(
            dict(
                shape="spiral",
                r=r,
                kappa=kappa,
                zeta=zeta,
                theta_in_deg=theta_in_deg,
                center=floats("center", center).tolist(),
                duration=duration,
                attitude=_attitude(attitude),
            )
        )


class Circle(Path):
    """A horizontal circle flown at ζ rad/s."""

    def __init__(self, radius=1.0, zeta=0.5, phase_deg=0.0, center=(0.0, 0.0, 0.0), duration=20.0, attitude=None):
        super().__init__(
            dict(
                shape="circle",
                radius=radius,
                zeta=zeta,
                phase_deg=phase_deg,
                center=floats("center", center).tolist(),
                duration=duration,
                attitude=_attitude(attitude),
            )
        )


class Helix(Path):
    """A circle climbing at ``climb`` m/s."""

    def __init__(self, radius=1.0, zeta=0.5, climb=0.1, phase_deg=0.0, center=(0.0, 0.0, 0.0), duration=20.0, attitude=None):
        super().__init__(
            dict(
                shape="helix",
                radius=radius,
                zeta=zeta,
                climb=climb,
                phase_deg=phase_deg,
                center=floats("center", center).tolist(),
                duration=duration,
                attitude=_attitude(attitude),
            )
        )


class Lemniscate(Path):
    """A figure eight (Gerono): a [sin ζs, sin ζs cos ζs] about ``center``."""

    def __init__(self, a=1.0, zeta=0.5, center=(0.0, 0.0, 0.0), duration=25.0, attitude=None):
        super().__init__(
            dict(
                shape="lemniscate",
                a=a,
                zeta=zeta,
                center=floats("center", center).tolist(),
                duration=duration,
                attitude=_attitude(attitude),
            )
        )


class Segment(Path):
    """A straight line from ``start`` to ``end`` at ``speed`` m/s."""

    def __init__(self, start, end, speed=0.5, attitude=None):
        super().__init__(
            dict(
                shape="segment",
                start=floats("start", start).tolist(),
                end=floats("end", end).tolist(),
                speed=speed,
                attitude=_attitude(attitude),
            )
        )


class Spline(Path):
    """A C² cubic spline through waypoints at the given times, with optional yaw (degrees);
    ``attitude={"yaw": "waypoints"}`` flies the splined yaw."""

    def __init__(self, times: Sequence[float], points, yaw_deg: Sequence[float] | None = None, attitude=None):
        t = floats("times", times).reshape(-1, 1)
        p = floats("points", points).reshape(len(t), 3)
        cols = [t, p] if yaw_deg is None else [t, p, floats("yaw_deg", yaw_deg).reshape(-1, 1)]
        rows = np.hstack(cols).tolist()
        super().__init__(dict(shape="spline", waypoints=rows, attitude=_attitude(attitude)))

    @classmethod
    def from_csv(cls, file: str | FilePath, attitude=None) -> Spline:
        """Waypoints from a CSV file (see :func:`read_waypoints`)."""
        rows = np.array(read_waypoints(file))
        return cls(rows[:, 0], rows[:, 1:4], rows[:, 4] if rows.shape[1] == 5 else None, attitude)


def read_waypoints(file: str | FilePath) -> list[list[float]]:
    """The rows ``[t, x, y, z(, yaw_deg)]`` of a CSV file whose header names the columns t, x, y,
    z and optionally yaw_deg (s, m, deg); an error names the file and line (ScenarioError, or
    FileNotFoundError)."""
    try:
        with open(file, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            names = reader.fieldnames or []
            missing = {"t", "x", "y", "z"} - set(names)
            if missing:
                raise ScenarioError(f"{file}: waypoint CSV needs columns t, x, y, z (missing {sorted(missing)})")
            keys = ["t", "x", "y", "z", *(["yaw_deg"] if "yaw_deg" in names else [])]
            rows = []
            for r in reader:
                try:
                    rows.append([float(r[k]) for k in keys])
                except (TypeError, ValueError):
                    values = ",".join(str(r[k]) for k in keys)
                    raise ScenarioError(
                        f"{file}:{reader.line_num}: {values!r}: expected numbers in the columns {', '.join(keys)}"
                    ) from None
    except UnicodeDecodeError as err:
        raise ScenarioError(f"{file}: not UTF-8 text ({err}): expected a CSV file of waypoints") from None
    if not rows:
        raise ScenarioError(f"{file}: no waypoints (expected rows under the header t, x, y, z)")
    return rows


class TimeLaw:
    """s = σ(t): hover until ``t0``, ramp for ``ramp`` s to ``speed``, cruise, ramp down, hold."""

    def __init__(self, t0: float, ramp: float, speed: float, s_end: float):
        self._core = _core.TimeLaw(t0, ramp, speed, s_end)

    @classmethod
    def _wrap(cls, core) -> TimeLaw:
        law = cls.__new__(cls)
        law._core = core
        return law

    @property
    def end_time(self) -> float:
        """When the schedule reaches the path's end (σ = its duration), s."""
        return self._core.end_time

    def at(self, t):
        """[σ, σ', σ''], shape (..., 3)."""
        return _vectorized(self._core.at, t)


class Reference:
    """A path flown on a time law: the desired trajectory in the linear coordinates."""

    def __init__(self, path: Path, time_law: TimeLaw):
        self.path = path
        self.time_law = time_law
        self._core = _core.Reference(path._core, time_law._core)

    def at(self, tau) -> dict:
        """dict of s (N), z = [y_d; ẏ_d] (N, 12), mu = ÿ_d (N, 6), jerk (N, 6)."""
        return self._core.at(np.atleast_1d(floats("tau", tau)))
