"""Scenarios: a whole experiment in one TOML file, flown by the Rust core.

```pycon
>>> import dqmr
>>> s = dqmr.Scenario.paper()
>>> s.controllers
['tracking', 'pid', 'regulation', 'recovery', 'recovery-paper', 'recovery-optimal', 'mpcc']

```
"""

from __future__ import annotations

import copy
import re
import time
from collections.abc import Callable, Iterable, Sequence
from importlib import resources
from pathlib import Path

import numpy as np
import tomllib

from . import _core, provenance
from ._arrays import floats
from .errors import DqmrError, ScenarioError, file_argument, no_such_file
from .trajectories import Path as TrajectoryPath
from .trajectories import TimeLaw, read_waypoints
from .vehicles import Vehicle

#: Scenarios shipped with the package, by name.
BUNDLED = (
    "paper",
    "paper-rotors",
    "paper-quadrotor",
    "paper-wind",
    "circle-heading",
    "helix-heading",
    "lemniscate-heading",
    "yaw-ramp",
    "spiral-heading",
)


#: Keys that say what kind of thing a table is: a table naming another one replaces the base's.
_KIND_KEYS = ("shape", "preset", "kind")


def _kind(table: dict) -> tuple | None:
    """What kind of thing a table is: its ``shape``, ``preset`` or ``kind``, or a vehicle of
    ``rotors``; None if it does not say."""
    for key in _KIND_KEYS:
        if key in table:
            return key, table[key]
    return ("rotors",) if "rotors" in table else None


def _merged(base: dict, over: dict, replace: frozenset[str] = frozenset(), prefix: str = "") -> dict:
    """``over`` on top of ``base``: tables merge key by key, except that a table of another kind
    (``shape = "circle"`` over the spiral's ``[path]``, ``rotors`` over a preset) or one named
    in ``replace`` (dotted) replaces the base's; anything else (lists included) replaces."""
    out = copy.deepcopy(base)
    for key, value in over.items():
        old, name = out.get(key), f"{prefix}{key}"
        mergeable = isinstance(old, dict) and isinstance(value, dict) and name not in replace
        if mergeable and _kind(value) not in (None, _kind(old)):
            mergeable = False
        out[key] = _merged(old, value, replace, f"{name}.") if mergeable else copy.deepcopy(value)
    return out


def _table_file(spec: dict, key: str, folder: Path) -> Path | None:
    """``key = "file.toml"``: the table ``key`` read from that file (holding ``[key]`` or only
    the table's keys); the file, or None if the table is in ``spec`` itself."""
    name = spec.get(key)
    if not isinstance(name, str):
        return None
    file = folder / name
    if not file.is_file():
        raise no_such_file(file, f"{key} = {name!r}: no such file (expected a [{key}] table or a TOML file in {folder})")
    table = read_toml(file)
    spec[key] = table.get(key, table) if isinstance(table.get(key), dict) else table
    return file


#: A file a scenario came from, and the table it holds (``""``: a whole scenario).
Source = tuple[Path, str]


def _files_of(spec: dict, folder: Path) -> list[Source]:
    """Reads ``spec``'s vehicle or path files and its waypoint CSV in place, relative to
    ``folder``; returns the table files read."""
    sources = [(f, key) for key in ("vehicle", "path") if (f := _table_file(spec, key, folder)) is not None]
    path = spec.get("path")
    if isinstance(path, dict) and isinstance(path.get("waypoints"), str):
        path["waypoints"] = read_waypoints(folder / path["waypoints"])
    return sources


def read_toml(file: str | Path) -> dict:
    """A TOML file as a dict; an error names the file: ScenarioError for its text (syntax, not
    UTF-8, nested too deep), FileNotFoundError if there is none."""
    with Path(file).open("rb") as f:
        try:
            return tomllib.load(f)
        except tomllib.TOMLDecodeError as err:
            raise ScenarioError(f"{file}: {err}") from None
        except UnicodeDecodeError as err:
            raise ScenarioError(f"{file}: not UTF-8 text ({err})") from None
        except RecursionError:
            raise ScenarioError(f"{file}: arrays or tables nested too deep to read") from None


#: Longest chain of ``base`` files (a scenario on a scenario on ...).
MAX_BASE_DEPTH = 16


def load_spec(file: str | Path) -> dict:
    """The dict of a scenario file. A file with ``base = NAME`` (a bundled scenario, or a file
    next to it) holds only what differs from that base; a chain of bases ends within
    ``MAX_BASE_DEPTH`` files and never comes back to a file of its own."""
    return _load(Path(file), ())[0]


def _load(file: Path, chain: tuple[Path, ...]) -> tuple[dict, list[Source]]:
    """The merged spec of ``file`` and the files it came from: ``file``, the table files it
    names, then its bases'."""
    if file.resolve() in chain:
        names = [p.name for p in (*chain, file.resolve())]
        raise ScenarioError(f"{file}: base files form a cycle: {' -> '.join(names)}")
    chain = (*chain, file.resolve())
    if len(chain) > MAX_BASE_DEPTH:
        raise ScenarioError(f"{file}: more than {MAX_BASE_DEPTH} base files in a chain")
    spec = read_toml(file)
    sources = [(file, ""), *_files_of(spec, file.parent)]
    base = spec.pop("base", None)
    replace = spec.pop("replace", [])
    if not (isinstance(replace, list) and all(isinstance(r, str) for r in replace)):
        raise ScenarioError(f'{file}: replace = {replace!r}: expected a list of table names, e.g. ["vehicle", "path.attitude"]')
    if base is None:
        if replace:
            raise ScenarioError(f"{file}: replace = {replace!r}: expected a base to replace tables of (base = ...)")
        return spec, sources
    if not isinstance(base, str):
        raise ScenarioError(f"{file}: base = {base!r}: expected a bundled scenario ({', '.join(BUNDLED)}) or a file name")
    # An entry that names no table of this file replaces nothing: a misspelt one would merge
    # the base's table in, the opposite of what it asks.
    tables = sorted(_table_names(spec))
    for name in replace:
        if name not in tables:
            raise ScenarioError(
                f"{file}: replace = {name!r}: expected a table this file sets, to replace the base's with "
                f"(it sets {', '.join(tables) or 'none'})"
            )
    base_file = _base_file(base, file.parent)
    merged, files = _load(base_file, chain)
    return _merged(merged, spec, frozenset(replace)), [*sources, *files]


def _table_names(spec: dict, prefix: str = "") -> set[str]:
    """The dotted names of the tables in ``spec``, nested ones included."""
    names = set()
    for key, value in spec.items():
        if isinstance(value, dict):
            names |= {f"{prefix}{key}", *_table_names(value, f"{prefix}{key}.")}
    return names


def _base_file(name: str, folder: Path) -> Path:
    if name in BUNDLED:
        return Path(str(resources.files("dqmr") / "scenarios" / f"{name}.toml"))
    try:
        found = (folder / name).is_file()
    except OSError as err:  # a name no file system takes (too long)
        shown = repr(name[:40]) + ("..." if len(name) > 40 else "")
        raise ValueError(f"base = {shown}: expected a bundled scenario or a file name ({err.strerror})") from None
    if not found:
        raise no_such_file(folder / name, f"base = {name!r}: no such file, nor a bundled scenario ({', '.join(BUNDLED)})")
    return folder / name


def base_spec(name: str, folder: Path) -> dict:
    """The spec of a bundled scenario by name, or of the file ``folder / name``."""
    return _load(_base_file(name, folder), ())[0]


#: The field an error is about: ``gains.kd[0] = -1: ...``, ``disturbances[1]: ...`` or serde's
#: ``... in `gains.kp```.
_FIELD = re.compile(r"^(?:scenario TOML: )?([A-Za-z_][\w-]*(?:\[\d+\])*(?:\.[A-Za-z_][\w-]*(?:\[\d+\])*)*)(?: = |: )")
_IN = re.compile(r"in `([^`]+)`")


def located(message: str, files: list[Source]) -> str:
    """``message`` (about a field) prefixed with ``file:line:column`` where that field is set:
    in the scenario file, in the vehicle or path file it names, or in the base file it inherits
    it from (then said so)."""
    message = " ".join(message.split())
    top = files[0][0]
    m = _FIELD.match(message) or _IN.search(message)
    if m is None:
        return f"{top}: {message}"
    parts = re.findall(r"[^.\[]+|\[\d+\]", m.group(1))
    positions = [_positions(f, table) for f, table in files]
    for n in range(len(parts), 0, -1):
        field = "".join(p if p.startswith("[") or i == 0 else f".{p}" for i, p in enumerate(parts[:n]))
        for i, (f, table) in enumerate(files):
            at = positions[i].get(field)
            if at is not None:
                origin = "" if i == 0 else f" ({table} file of {top})" if table else f" (inherited by {top})"
                return f"{f}:{at[0]}:{at[1]}: {message}{origin}"
    return f"{top}: {message}"


def _positions(file: Path, table: str = "") -> dict[str, tuple[int, int]]:
    """Where each key of ``file`` is, by its path in the scenario (``table.key`` for a file that
    holds only the keys of ``table``)."""
    try:
        keys = _core.toml_key_positions(file.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    prefix = lambda p: p if not table or p == table or p.startswith((f"{table}.", f"{table}[")) else f"{table}.{p}"  # noqa: E731
    return {prefix(p): (line, col) for p, line, col in keys}


class Scenario:
    """A validated experiment. ``spec`` keeps the parsed file as a dict, for variations."""

    def __init__(self, spec: dict):
        self.spec = spec
        self._core = _core.Scenario.from_dict(spec)

    @classmethod
    def from_toml(cls, file: str | Path) -> Scenario:
        """A scenario from a TOML file (see :func:`load_spec` for ``base``). An error about a
        field starts with ``file:line:column`` where the field is set, its class kept
        (:class:`~dqmr.ScenarioError`, :class:`~dqmr.InfeasibleError`)."""
        spec, files = _load(file_argument("file", file, "a scenario file"), ())
        try:
            return cls(spec)
        except ValueError as err:
            raise (type(err) if isinstance(err, DqmrError) else ValueError)(located(str(err), files)) from None

    @classmethod
    def load(cls, source: str | Path) -> Scenario:
        """A bundled scenario by name, or a scenario file."""
        if str(source) in BUNDLED:
            return cls.bundled(str(source))
        file_argument("scenario", source, "a scenario file, or a bundled name")
        if not Path(source).is_file():
            raise no_such_file(source, f"scenario: no such file, nor a bundled scenario (one of {', '.join(BUNDLED)})")
        return cls.from_toml(source)

    @classmethod
    def bundled(cls, name: str) -> Scenario:
        """One of the scenarios shipped with dqmr (see ``BUNDLED``)."""
        if name not in BUNDLED:
            raise ScenarioError(f"scenario = {name!r}: expected one of {', '.join(BUNDLED)}")
        return cls.from_toml(_base_file(name, Path(".")))

    @classmethod
    def paper(cls) -> Scenario:
        """The paper's experiment: spiral, 7 s forced stop from t = 9 s."""
        return cls.bundled("paper")

    @property
    def name(self) -> str:
        """The scenario's ``name`` (``"scenario"`` where the file gives none)."""
        return self.spec.get("name", "scenario")

    @property
    def resolved(self) -> dict:
        """The scenario with every default written out (``duration`` included): what flies."""
        return tomllib.loads(self.resolved_toml())

    def resolved_toml(self) -> str:
        """:attr:`resolved` as TOML text, a scenario file of its own."""
        return self._core.resolved_toml()

    @property
    def controllers(self) -> list[str]:
        """The controllers the scenario flies, in order."""
        return self._core.controllers

    @property
    def mu_max(self) -> float | None:
        """μ_max in use (given, or derived from the rotor limits)."""
        return self._core.mu_max

    @property
    def duration(self) -> float:
        """How long a flight lasts, s (given, or the schedule's end and every hold plus 10 s to arrive)."""
        return self._core.duration

    @property
    def gravity(self) -> float:
        """m/s²."""
        return self._core.gravity

    @property
    def physics_dt(self) -> float:
        """Physics step, s."""
        return self._core.physics_dt

    @property
    def control_dt(self) -> float:
        """Control period, s."""
        return self._core.control_dt

    @property
    def time_law(self) -> TimeLaw:
        """The schedule σ(t): ``time_law.at(t)`` gives ``[σ, σ', σ'']``, with which
        :attr:`path`'s ``position_derivatives(σ)`` rebuild the desired trajectory at ``t``."""
        return TimeLaw._wrap(self._core.time_law)

    @property
    def t0(self) -> float:
        """When the schedule starts along the path, s (``[timing] t0``): the vehicle hovers before it."""
        return self._core.t0

    @property
    def nominal_end_time(self) -> float:
        """When the schedule reaches the path's end, s."""
        return self._core.nominal_end_time

    @property
    def hold_windows(self) -> list[tuple[float, float]]:
        """The holds' ``(start, end)`` times, s, in order."""
        return self._core.hold_windows

    @property
    def last_hold(self) -> tuple[float, float] | None:
        """The hold that ends last, ``(start, end)`` s: the one a flight is released from; None
        without a hold."""
        return self._core.last_hold

    @property
    def after_release(self) -> float:
        """From when the metrics count "after the release", s: the last hold's end, or ``t0``
        where nothing is held."""
        return self._core.after_release

    def s_desired(self, t):
        """The schedule σ(t), the path parameter asked for at time(s) ``t`` (a float for a
        float, an array for an array)."""
        out = self._core.s_desired(np.atleast_1d(floats("t", t)))
        return float(out[0]) if np.ndim(t) == 0 else out

    @property
    def path(self) -> TrajectoryPath:
        """The path: its geometry and attitude profile (:class:`dqmr.Path`)."""
        return TrajectoryPath._wrap(self._core.path, self.spec["path"])

    @property
    def vehicle(self) -> Vehicle:
        """The vehicle that flies it (:class:`dqmr.Vehicle`)."""
        return self._core.vehicle

    def controller(self, name: str):
        """The Rust controller ``name`` of this scenario, for a plant of your own:
        ``command(t, x)`` once per control step, in time order (it keeps τ* and ρ between
        calls), gives a dict of rotor ``speeds`` (rad/s), ``mu``, ``tau``, ``tau_star``,
        ``rho``, ``saturated`` and the wrenches."""
        return _core.FlightController(self._core, name)

    # The TOPP bound (docs/topp.md). ``margin``: rotor range (lo, hi) as fractions of ω_max²;
    # None takes the scenario's ``[topp] margin`` (default (0.05, 0.9)).

    def catch_up_bound(self, t: float, s: float, s_dot: float, margin: tuple[float, float] | None = None) -> dict:
        """The earliest time a vehicle at path parameter ``s`` with speed ``s_dot`` at time ``t``
        (on or behind the schedule) can be on the schedule with the schedule's speed, if it
        followed the path's pose exactly within the rotor ``margin`` (in the scenario's steady
        wind): ``time``, ``after`` (= time − t, converged in the grid: docs/topp.md), the
        ``[topp]`` grid's own ``grid_after``, the meeting's ``s`` and ``s_dot``,
        ``schedule_feasible``, and the grid's time-optimal ``profile`` (dict of arrays ``s``,
        ``s_dot``, ``s_ddot`` per interval, ``t`` from ``t``, and ``duration``)."""
        return _core.catch_up_bound(self._core, t, s, s_dot, margin)

    @property
    def topp_margin(self) -> tuple[float, float]:
        """The rotor range (lo, hi) of the TOPP bound, fractions of ω_max² (``[topp] margin``)."""
        return self._core.topp_margin

    def hold_bound(self, margin: tuple[float, float] | None = None) -> dict | None:
        """The catch-up bound (see :meth:`catch_up_bound`) of the schedule's own vehicle held where
        the last hold began and at rest when it ends; None without a hold."""
        if self.last_hold is None:
            return None
        start, release = self.last_hold
        return self.catch_up_bound(release, self.s_desired(start), 0.0, margin)

    def max_velocity_curve(self, s0: float = 0.0, s1: float | None = None, margin: tuple[float, float] | None = None) -> dict:
        """The largest ``s_dot`` at which the rotors can hold the path's pose, on the TOPP grid
        between ``s0`` and ``s1`` (default: the path's end): arrays ``s`` and ``s_dot_max``
        (1e4 where nothing limits the speed)."""
        return _core.max_velocity_curve(self._core, s0, self.path.duration if s1 is None else s1, margin)

    def time_optimal_profile(
        self, s0: float, s_dot0: float, s1: float, s_dot1: float, margin: tuple[float, float] | None = None
    ) -> dict:
        """The time-optimal profile from (s0, s_dot0) to (s1, s_dot1): arrays ``s``, ``s_dot``,
        ``s_ddot`` (per interval), ``t``, and ``duration``; :class:`~dqmr.InfeasibleError` if none exists."""
        return _core.time_optimal_profile(self._core, s0, s_dot0, s1, s_dot1, margin)

    def topp_sets(self, s0: float, s_dot0: float, s1: float, s_dot1: float, margin: tuple[float, float] | None = None) -> dict:
        """TOPP-RA's sets of s_dot² on the grid: ``controllable`` to s_dot1 at s1, ``reachable``
        from s_dot0 at s0, each (N, 2) [lo, hi] with NaN where empty, and ``s``."""
        return _core.topp_sets(self._core, s0, s_dot0, s1, s_dot1, margin)

    def fly(self, controller, backend: str = "native", integrator: str = "RK4") -> dict:
        """One flight: numpy arrays of the log (t, position, attitude, ..., lambda, delta),
        ``metrics`` and ``error`` (None, or why it stopped early; the log then ends there).
        ``controller``: a name (:attr:`controllers`), or a controller of one's own, any object
        with ``command(t, x)`` called once per control step in time order with the state
        estimate ``x`` (``[q_r, q_d, ω, v]``, noise included), returning rotor speeds (rad/s,
        clamped to the rotor limits), or a dict with one of ``speeds``, ``wrench`` (``[f; τ]``,
        N and N m, body frame, allocated within the limits) or ``mu`` (the paper's linearizing
        input in the world frame's outputs); named by its ``name`` attribute or its class. An
        exception it raises stops the flight with the message, the log kept.
        ``backend``: "native" (the Rust simulator) or "mujoco" (docs/mujoco.md), stepped by
        MuJoCo's ``integrator``. ``provenance``: dqmr's version and build, this scenario, the
        seed and the plant (:mod:`dqmr.provenance`)."""
        if backend == "native":
            flight = {**self._core.fly(controller), "backend": "native"}
        elif backend == "mujoco":
            from . import mujoco_backend

            flight = mujoco_backend.fly(self, controller, integrator)
        else:
            raise ScenarioError(f"backend = {backend!r}: expected 'native' or 'mujoco'")
        flight["provenance"] = provenance.of(self.resolved, backend, integrator)
        return flight

    def check(self, controllers: Iterable | None = None, backend: str = "native", integrator: str = "RK4") -> list:
        """The controllers a :meth:`run` would fly (names built, objects of one's own checked
        for ``command``), and the plant built, so that what would fail does so before the first
        flight; a ValueError naming what is wrong (:class:`~dqmr.ScenarioError`, or
        :class:`~dqmr.InfeasibleError` for a vehicle a controller cannot fly)."""
        if isinstance(controllers, (str, bytes)) or (controllers is not None and not isinstance(controllers, Iterable)):
            raise ScenarioError(
                f"controllers = {controllers!r}: expected a list of controller names or objects with command(t, x) "
                f"(one controller: [{controllers!r}])"
            )
        names = list(controllers) if controllers is not None else self.controllers
        for name in names:
            if isinstance(name, str):
                self.controller(name)
            elif not callable(getattr(name, "command", None)):
                raise ScenarioError(f"controllers: {name!r}: expected a controller name or an object with command(t, x)")
            elif not isinstance(getattr(name, "name", ""), str):
                raise ScenarioError(f"controllers: {name!r}: name = {name.name!r}: expected a str")
        if backend == "mujoco":
            from . import mujoco_backend

            mujoco_backend.Plant.of(self, integrator)
        elif backend != "native":
            raise ScenarioError(f"backend = {backend!r}: expected 'native' or 'mujoco'")
        return names

    def run(
        self,
        controllers: Iterable | None = None,
        progress: Callable[[str, int, int, float | None], None] | None = None,
        backend: str = "native",
        integrator: str = "RK4",
    ) -> dict[str, dict]:
        """Flies every controller (or those given: names, or objects of one's own as in
        :meth:`fly`), in order, keyed by name; ``progress(name, i, n, seconds)`` is called before
        each flight (seconds None) and after it."""
        controllers = self.check(controllers, backend, integrator)
        out = {}
        for i, controller in enumerate(controllers):
            name = controller if isinstance(controller, str) else getattr(controller, "name", type(controller).__name__)
            if name in out:
                raise ScenarioError(
                    f"controllers: {name!r} twice: expected distinct names (give each of your own a name attribute)"
                )
            if progress:
                progress(name, i, len(controllers), None)
            start = time.perf_counter()
            out[name] = self.fly(controller, backend, integrator)
            if progress:
                progress(name, i, len(controllers), time.perf_counter() - start)
        return out


def fly_many(
    scenarios: Sequence[Scenario], controllers: str | Sequence[str], keep: str | int = "metrics", threads: int | None = None
) -> list[dict]:
    """Flies ``controllers[i]`` on ``scenarios[i]`` for every i (or the one controller named on
    every scenario), natively, in one call on ``threads`` threads (default: one per core) with
    the GIL released (a pool the core keeps per thread count: calls at once from several threads
    share its threads); one dict per flight, in order, each the numbers :meth:`Scenario.fly` gives
    for the same flight. ``keep``: "metrics" (``controller``, ``error``, ``metrics``; measured as
    the flight flies, with no log and memory that does not grow with the flight's duration),
    "full" (the whole log as in :meth:`Scenario.fly`), or an integer n (every n-th row of it;
    the metrics still see every row). With "metrics", flights of one controller whose scenarios
    differ only in when their disturbances act or in their duration (a sweep of hold lengths)
    fly the start they share once, each then on its own (``flight::shared_until`` in the core;
    the same numbers). ``seconds``: what the flight and its measurement took (a shared start
    counted in each flight that shares it). ``metrics`` is None where a flight could not start,
    ``error`` says why."""
    if isinstance(scenarios, Scenario) or not isinstance(scenarios, Sequence) or isinstance(scenarios, (str, bytes)):
        raise ScenarioError(f"scenarios = {scenarios!r}: expected a list of dqmr.Scenario (one scenario: [scenario])")
    bad = next((i for i, s in enumerate(scenarios) if not isinstance(s, Scenario)), None)
    if bad is not None:
        raise ScenarioError(f"scenarios[{bad}] = {scenarios[bad]!r}: expected a dqmr.Scenario")
    if not isinstance(controllers, (str, Sequence)) or isinstance(controllers, bytes):
        raise ScenarioError(f"controllers = {controllers!r}: expected a controller name, or a list of one per scenario")
    names = [controllers] * len(scenarios) if isinstance(controllers, str) else list(controllers)
    if threads is not None and (not isinstance(threads, int) or isinstance(threads, bool) or threads < 1):
        raise ScenarioError(f"threads = {threads!r}: expected a number of threads >= 1, or None for one per core")
    flights = _core.fly_many([s._core for s in scenarios], names, keep, threads or 0)
    origins = {id(s): provenance.of(s.resolved) for s in scenarios}
    for f, s in zip(flights, scenarios):
        f["backend"] = "native"
        f["provenance"] = origins[id(s)]
    return flights
