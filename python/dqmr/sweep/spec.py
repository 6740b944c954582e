"""The sweep file: its parameters, the runs they make, and controllers of one's own."""

from __future__ import annotations

import hashlib
import importlib.util
import itertools
import json
import math
import pickle
import re
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .. import provenance
from ..mujoco_backend import INTEGRATORS
from ..scenario import Scenario, base_spec, read_toml

_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def _parse_path(path: str, field: str = "parameters.path") -> list[str | int]:
    parts = [m.group(1) if m.group(1) is not None else int(m.group(2)) for m in _TOKEN.finditer(path)]
    if not parts or "".join(f".{p}" if isinstance(p, str) else f"[{p}]" for p in parts).lstrip(".") != path:
        raise ValueError(f"{field} = {path!r}: expected a field path like 'vehicle.cant_deg' or 'disturbances[0].start'")
    return parts


def set_field(spec: dict, path: str, value, field: str) -> None:
    """Sets ``spec[path] = value``. A table the base leaves to its defaults (``[gains]`` for
    ``gains.kp``) is added; list entries must exist. The scenario itself checks the result, and
    refuses an unknown table or field. ``field``: where the path is given, for the errors."""
    parts = _parse_path(path, field)
    from ..schema import tables as known

    node, tables = spec, known()
    for key in parts[:-1]:
        tables = tables.get(key) if isinstance(key, str) and tables is not None else None
        if isinstance(node, dict) and key not in node and tables is not None:
            node[key] = {}
        try:
            node = node[key]
        except (KeyError, IndexError, TypeError):
            raise ValueError(f"{field} = {path!r}: the scenario has no {key!r} there") from None
    leaf = parts[-1]
    if isinstance(leaf, int):
        if not isinstance(node, list) or leaf >= len(node):
            raise ValueError(f"{field} = {path!r}: index {leaf} is out of range")
    elif not isinstance(node, dict):
        raise ValueError(f"{field} = {path!r}: {leaf!r} is not inside a table")
    node[leaf] = value


def _table(p: dict, kind: str, field: str, keys: tuple[str, ...]) -> dict:
    t = p[kind]
    if not isinstance(t, dict):
        raise ValueError(f"{field} = {t!r}: expected a table {{ {', '.join(f'{k} = ...' for k in keys)} }}")
    for k in keys:
        if k not in t:
            raise ValueError(f"{field}.{k} = missing: expected {', '.join(keys)}")
    unknown = set(t) - set(keys)
    if unknown:
        raise ValueError(f"{field}: unknown field(s) {sorted(unknown)}: expected {', '.join(keys)}")
    return t


def _number(t: dict, key: str, field: str) -> float:
    v = t[key]
    try:  # an integer past float's range overflows: not a finite number either
        finite = not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)
    except OverflowError:
        finite = False
    if not finite:
        raise ValueError(f"{field}.{key} = {v!r}: expected a finite number")
    return float(v)


#: Most values one parameter, and most runs one sweep, may ask for: more is a typing error.
MAX_VALUES = 100_000
MAX_RUNS = 1_000_000


def _count(t: dict, key: str, field: str) -> int:
    v = t[key]
    whole = (isinstance(v, int) and not isinstance(v, bool)) or (isinstance(v, float) and v.is_integer())
    if not whole or not 1 <= v <= MAX_VALUES:
        raise ValueError(f"{field}.{key} = {v!r}: expected a whole number from 1 to {MAX_VALUES}")
    return int(v)


#: Fields of a sweep file that choose the plant rather than the scenario, with their defaults;
#: each can also be a parameter's path, to fly the same runs on both plants.
PLANT = {"backend": "native", "integrator": "RK4"}


def schema() -> dict:
    """The sweep file's JSON Schema (draft 2020-12, ``dqmr schema --sweep``): the shape that
    :meth:`Sweep.from_dict` checks (tests/test_fuzz.py holds the two to each other: a file the
    schema refuses, the parser refuses, naming the field). The parser checks more than a schema
    can: that the base and each path's containers exist, that a controller of one's own loads,
    that no value or path is given twice, and the number of runs."""

    def number(meaning: str) -> dict:
        return {"type": "number", "description": meaning}

    def count(meaning: str) -> dict:
        return {"type": "integer", "minimum": 1, "maximum": MAX_VALUES, "description": meaning}

    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "dqmr sweep",
        "type": "object",
        "additionalProperties": False,
        "required": ["base"],
        "properties": {
            "base": {
                "type": "string",
                "description": "The scenario every run starts from: a bundled name or a scenario file next to the sweep file.",
            },
            "controllers": {
                "type": "array",
                "items": {"type": "string"},
                "minItems": 1,
                "uniqueItems": True,
                "description": "Each combination is flown with each: dqmr's names, or FILE.py:NAME or module:NAME for one's own "
                "(default: the base's list).",
            },
            "seed": {
                "type": "integer",
                "minimum": 0,
                "maximum": 2**64 - 1,
                "default": 0,
                "description": "Seed of the `random` parameters' draws (a scenario's own `seed` can be a parameter).",
            },
            "backend": {
                "enum": ["native", "mujoco"],
                "default": PLANT["backend"],
                "description": "The plant every run flies on, unless a parameter's path is `backend`.",
            },
            "integrator": {
                "enum": list(INTEGRATORS),
                "default": PLANT["integrator"],
                "description": "MuJoCo's integrator, for runs on MuJoCo.",
            },
            "parameters": {
                "type": "array",
                "items": {"$ref": "#/$defs/Parameter"},
                "description": "The fields varied: every combination of their values is flown.",
            },
        },
        "$defs": {
            "Parameter": {
                "type": "object",
                "additionalProperties": False,
                "required": ["path"],
                "allOf": [{"oneOf": [{"required": [k]} for k in ("values", "grid", "random")]}],
                "description": "`[[parameters]]`: one scenario field and its values, given by one of `values`, `grid`, `random`.",
                "properties": {
                    "path": {
                        "type": "string",
                        "pattern": r"^[^.\[\]]+(\.[^.\[\]]+|\[\d+\])*$",
                        "not": {"const": "controllers"},
                        "description": "The scenario field: `vehicle.cant_deg`, `disturbances[0].duration`, `backend`, `integrator`.",
                    },
                    "values": {"type": "array", "minItems": 1, "description": "The values, each once."},
                    "grid": {
                        "type": "object",
                        "additionalProperties": False,
                        "required": ["start", "stop", "num"],
                        "properties": {
                            "start": number("The first value."),
                            "stop": number("The last value."),
                            "num": count("How many."),
                        },
                        "description": "`num` evenly spaced values from `start` to `stop`, both included.",
                    },
                    "random": {
                        "type": "object",
                        "additionalProperties": False,
                        "required": ["low", "high", "count"],
                        "properties": {
                            "low": number("The lowest value."),
                            "high": number("The highest value."),
                            "count": count("How many draws."),
                        },
                        "description": "`count` uniform draws from [`low`, `high`] (`high` ≥ `low`), from the sweep's `seed`.",
                    },
                },
            }
        },
    }


@dataclass(frozen=True)
class Run:
    """One flight of a sweep."""

    key: str
    params: dict
    controller: str


@dataclass
class Sweep:
    """A parsed sweep file."""

    base: dict
    controllers: list[str]
    parameters: list[tuple[str, list]]
    #: The plant every run flies on unless a parameter varies it (see ``PLANT``).
    plant: dict = field(default_factory=lambda: dict(PLANT))
    #: The sweep file's folder: controllers of one's own are found from there.
    folder: Path = Path(".")

    @classmethod
    def from_toml(cls, file: str | Path) -> Sweep:
        return cls.from_dict(read_toml(file), Path(file).parent)

    @classmethod
    def from_dict(cls, spec: dict, folder: Path = Path(".")) -> Sweep:
        fields = {"base", "controllers", "seed", "parameters", *PLANT}
        unknown = set(spec) - fields
        if unknown:
            raise ValueError(f"sweep: unknown field(s) {sorted(unknown)}: expected {', '.join(sorted(fields))}")
        base_name = spec.get("base")
        if not isinstance(base_name, str):
            raise ValueError(
                f"sweep.base = {'missing' if base_name is None else repr(base_name)}: "
                "expected a bundled scenario name or a scenario file"
            )
        if not isinstance(spec.get("parameters", []), list):
            raise ValueError("sweep.parameters: expected a list of [[parameters]] tables")
        base = Scenario(base_spec(base_name, folder))
        seed = spec.get("seed", 0)
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed < 2**64:
            raise ValueError(f"sweep.seed = {seed!r}: expected an integer from 0 to 2^64 - 1")
        rng = np.random.default_rng(seed)
        parameters = []
        swept: dict[str, int] = {}
        for i, p in enumerate(spec.get("parameters", [])):
            field = f"parameters[{i}]"
            if not isinstance(p, dict):
                raise ValueError(f"{field} = {p!r}: expected a [[parameters]] table with path and values, grid or random")
            if "path" not in p:
                raise ValueError(f"{field}.path = missing: expected the scenario field to vary")
            if not isinstance(p["path"], str):
                raise ValueError(f"{field}.path = {p['path']!r}: expected a field path like 'vehicle.cant_deg'")
            unknown = set(p) - {"path", "values", "grid", "random"}
            if unknown:
                raise ValueError(f"{field}: unknown field(s) {sorted(unknown)}: expected path and one of values, grid, random")
            if p["path"] in swept:
                raise ValueError(
                    f"{field}.path = {p['path']!r}: already swept by parameters[{swept[p['path']]}]; give its values once"
                )
            if p["path"] == "controllers":
                raise ValueError(
                    f"{field}.path = 'controllers': expected a scenario field; the sweep's own `controllers` chooses them"
                )
            swept[p["path"]] = i
            kinds = [k for k in ("values", "grid", "random") if k in p]
            if len(kinds) != 1:
                raise ValueError(f"{field}: expected exactly one of values, grid, random (got {kinds or 'none'})")
            if "values" in p:
                if not isinstance(p["values"], list):
                    raise ValueError(f"{field}.values = {p['values']!r}: expected a list of values")
                values = list(p["values"])
            elif "grid" in p:
                g = _table(p, "grid", f"{field}.grid", ("start", "stop", "num"))
                values = np.linspace(
                    _number(g, "start", f"{field}.grid"), _number(g, "stop", f"{field}.grid"), _count(g, "num", f"{field}.grid")
                ).tolist()
            else:
                r = _table(p, "random", f"{field}.random", ("low", "high", "count"))
                low, high = _number(r, "low", f"{field}.random"), _number(r, "high", f"{field}.random")
                if not low <= high:
                    raise ValueError(f"{field}.random.high = {high!r}: expected at least low = {low!r}")
                values = rng.uniform(low, high, _count(r, "count", f"{field}.random")).tolist()
            if not values:
                raise ValueError(f"{field}.values = []: expected at least one value of {p['path']}")
            seen = set()
            for v in values:
                key = json.dumps(v, sort_keys=True)
                if key in seen:
                    raise ValueError(
                        f"{field} ({p['path']}): the value {v!r} is given twice: expected each value once (each run is flown once)"
                    )
                seen.add(key)
            _parse_path(p["path"], f"{field}.path")
            parameters.append((p["path"], values))
        controllers = spec.get("controllers", base.controllers)
        if not isinstance(controllers, list) or not all(isinstance(c, str) for c in controllers) or not controllers:
            raise ValueError(
                f'sweep.controllers = {controllers!r}: expected a list of controller names, e.g. ["regulation", "recovery"]'
            )
        for i, c in enumerate(controllers):
            _check_own(c, folder, i)
        if len(set(controllers)) != len(controllers):
            raise ValueError(f"sweep.controllers = {controllers!r}: a controller is given twice")
        plant = {k: spec.get(k, default) for k, default in PLANT.items()}
        if plant["backend"] not in ("native", "mujoco"):
            raise ValueError(f"sweep.backend = {plant['backend']!r}: expected 'native' or 'mujoco'")
        if plant["integrator"] not in INTEGRATORS:
            raise ValueError(f"sweep.integrator = {plant['integrator']!r}: expected one of {', '.join(INTEGRATORS)}")
        total = len(controllers) * int(np.prod([len(v) for _, v in parameters]))
        if total > MAX_RUNS:
            raise ValueError(
                f"sweep: {total} runs (every combination of the parameters × {len(controllers)} controllers): "
                f"expected at most {MAX_RUNS}"
            )
        sweep = cls(base.spec, controllers, parameters, plant, folder)
        # Fail early on paths whose containers do not exist (values are checked per run).
        sweep.spec_of(Run("", {p: v[0] for p, v in parameters}, controllers[0]))
        return sweep

    def controller_source(self, controller: str) -> str | None:
        """For a controller of one's own, the SHA-1 of the file that defines it (a run is flown
        again when it changes); None for dqmr's."""
        own = own_controller(self.loadable(controller))
        if own is None:
            return None
        if own[0].endswith(".py"):
            return hashlib.sha1(Path(own[0]).read_bytes()).hexdigest()
        module = importlib.util.find_spec(own[0])
        origin = module.origin if module is not None else None
        return hashlib.sha1(Path(origin).read_bytes()).hexdigest() if origin else None

    def loadable(self, controller: str) -> str:
        """A controller as a worker finds it: one of one's own with its file made absolute
        (workers may run elsewhere); dqmr's as it is."""
        own = own_controller(controller)
        return controller if own is None else ":".join(_anchored(own, self.folder))

    def for_worker(self, run: Run) -> Run:
        """``run`` with its controller as a worker finds it (:meth:`loadable`)."""
        return replace(run, controller=self.loadable(run.controller))

    def runs(self) -> list[Run]:
        """Every combination × every controller. A run's key hashes everything its result
        depends on: the whole scenario it flies (the base and every file it inherits merged
        in), the controller (and the file of one of one's own), the plant, and dqmr's version
        and build; so a database never serves a result of another scenario or of other code."""
        paths = [p for p, _ in self.parameters]
        sources = {c: self.controller_source(c) for c in self.controllers}
        out = []
        for combo in itertools.product(*(v for _, v in self.parameters)):
            params = dict(zip(paths, combo))
            for c in self.controllers:
                run = Run("", params, c)
                what = [
                    self.spec_of(run),
                    c,
                    sources[c],
                    self.plant_of(run),
                    provenance.version(),
                    provenance.build(),
                ]
                out.append(Run(hashlib.sha1(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16], params, c))
        return out

    def spec_of(self, run: Run) -> dict:
        """The scenario of ``run``."""
        # A deep copy through pickle: three times as fast as copy.deepcopy on a scenario, and a
        # sweep takes three of each run's (its key, the flight, its provenance).
        spec = pickle.loads(pickle.dumps(self.base))
        if own_controller(run.controller) is None:
            spec["controllers"] = [run.controller]
        for i, (path, value) in enumerate(run.params.items()):  # in the order of the sweep's [[parameters]]
            if path not in PLANT:
                set_field(spec, path, value, f"parameters[{i}].path")
        return spec

    def plant_of(self, run: Run) -> dict:
        """The plant of ``run``: backend and MuJoCo integrator."""
        return {k: run.params.get(k, v) for k, v in self.plant.items()}


def own_controller(controller: str) -> tuple[str, str] | None:
    """``("FILE.py" or "module", NAME)`` for a controller of one's own, ``"FILE.py:NAME"`` or
    ``"module:NAME"``; None for one of dqmr's, named without a colon."""
    where, colon, name = controller.rpartition(":")
    return (where, name) if colon else None


def _anchored(own: tuple[str, str], folder: Path) -> tuple[str, str]:
    """A controller of one's own with its file, if it is one, found from ``folder``."""
    where, name = own
    return (str((folder / where).resolve()) if where.endswith(".py") else where), name


def _check_own(controller: str, folder: Path, i: int) -> None:
    """Refuses a controller of one's own whose file or module, or the name in it, does not load."""
    own = own_controller(controller)
    if own is None:
        return
    try:
        _load(*_anchored(own, folder))
    except Exception as err:  # noqa: BLE001 - whatever the import raises is the field's error
        raise ValueError(
            f"sweep.controllers[{i}] = {controller!r}: expected FILE.py:NAME or module:NAME, NAME a callable "
            f"taking the Scenario ({type(err).__name__}: {err})"
        ) from None


def _load(where: str, name: str):
    """NAME from a Python file or an importable module."""
    if where.endswith(".py"):
        spec = importlib.util.spec_from_file_location(Path(where).stem, where)
        if spec is None or spec.loader is None:
            raise ImportError(f"cannot import {where}")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    else:
        module = importlib.import_module(where)
    made = getattr(module, name)
    if not callable(made):
        raise TypeError(f"{name} is not callable")
    return made
