"""Scenarios: a whole experiment in one TOML file, flown by the Rust core.

>>> import dqmr
>>> s = dqmr.Scenario.paper()
>>> s.controllers
['tracking', 'pid', 'regulation', 'recovery', 'recovery-paper']
"""

from __future__ import annotations

import time
import tomllib
from importlib import resources
from pathlib import Path
from typing import Callable, Iterable

from . import _core
from .trajectories import Path as TrajectoryPath
from .vehicles import Vehicle

#: Scenarios shipped with the package, by name.
BUNDLED = ("paper",)


class Scenario:
    """A validated experiment. ``spec`` keeps the parsed file as a dict, for variations."""

    def __init__(self, spec: dict):
        self.spec = spec
        self._core = _core.Scenario.from_dict(spec)

    @classmethod
    def from_toml(cls, file: str | Path) -> "Scenario":
        """A scenario from a TOML file."""
        with open(file, "rb") as f:
            try:
                spec = tomllib.load(f)
            except tomllib.TOMLDecodeError as err:
                raise ValueError(f"{file}: {err}") from None
        return cls(spec)

    @classmethod
    def bundled(cls, name: str) -> "Scenario":
        """One of the scenarios shipped with dqmr (see ``BUNDLED``)."""
        if name not in BUNDLED:
            raise ValueError(f"scenario = {name!r}: expected one of {', '.join(BUNDLED)}")
        with resources.as_file(resources.files("dqmr") / "scenarios" / f"{name}.toml") as p:
            return cls.from_toml(p)

    @classmethod
    def paper(cls) -> "Scenario":
        """The paper's experiment: spiral, 7 s forced stop from t = 9 s."""
        return cls.bundled("paper")

    @property
    def name(self) -> str:
        return self.spec.get("name", "scenario")

    @property
    def controllers(self) -> list[str]:
        return self._core.controllers

    @property
    def mu_max(self) -> float | None:
        """μ_max in use (given, or derived from the rotor limits)."""
        return self._core.mu_max

    @property
    def duration(self) -> float:
        return self._core.duration

    @property
    def t0(self) -> float:
        return self._core.t0

    @property
    def nominal_end_time(self) -> float:
        return self._core.nominal_end_time

    @property
    def hold_windows(self) -> list[tuple[float, float]]:
        return self._core.hold_windows

    @property
    def path(self) -> TrajectoryPath:
        return TrajectoryPath._wrap(self._core.path, self.spec["path"])

    @property
    def vehicle(self) -> Vehicle:
        return self._core.vehicle

    def fly(self, controller: str, backend: str = "native") -> dict:
        """One flight: numpy arrays of the log (t, position, attitude, ..., lambda, delta),
        ``metrics`` and ``error`` (None, or why it stopped early; the log then ends there).
        ``backend``: "native" (the Rust simulator) or "mujoco" (docs/mujoco.md)."""
        if backend == "native":
            return self._core.fly(controller)
        if backend == "mujoco":
            from . import mujoco_backend

            return mujoco_backend.fly(self, controller)
        raise ValueError(f"backend = {backend!r}: expected 'native' or 'mujoco'")

    def run(self, controllers: Iterable[str] | None = None,
            progress: Callable[[str, int, int, float | None], None] | None = None,
            backend: str = "native") -> dict[str, dict]:
        """Flies every controller (or those given), in order; ``progress(name, i, n, seconds)``
        is called before each flight (seconds None) and after it."""
        names = list(controllers) if controllers is not None else self.controllers
        out = {}
        for i, name in enumerate(names):
            if progress:
                progress(name, i, len(names), None)
            start = time.perf_counter()
            out[name] = self.fly(name, backend)
            if progress:
                progress(name, i, len(names), time.perf_counter() - start)
        return out
