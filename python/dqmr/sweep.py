"""Many flights from one file: a base scenario and the fields to vary.

A sweep file::

    base = "paper"                 # a bundled scenario, or a scenario file next to this one
    controllers = ["regulation", "recovery"]   # optional: which controllers (default: the base's)
    # or one of your own: "FILE.py:NAME" (next to this file) or "module:NAME", NAME called with
    # the run's Scenario and returning an object with command(t, x) (docs/learning.md)
    seed = 7                       # for the random draws

    [[parameters]]
    path = "disturbances[0].duration"          # any scenario field, by its path
    values = [3.0, 5.0, 7.0]                   # a list ...

    [[parameters]]
    path = "vehicle.cant_deg"
    grid = { start = 15.0, stop = 30.0, num = 4 }      # ... an evenly spaced grid ...

    [[parameters]]
    path = "gains.kp"
    random = { low = 2.0, high = 6.0, count = 3 }      # ... or seeded uniform draws

``backend = "mujoco"`` (and ``integrator``) flies every run on MuJoCo; as a parameter's path,
``backend`` with ``values = ["native", "mujoco"]`` flies each run on both plants.

Every combination of the parameters' values is flown with every controller, on local threads
(MuJoCo runs on processes) or on Ray. Each finished batch of runs is written at once to
``DIR/sweep.sqlite`` (parameters, metrics, status, error, duration), each run under a key that
hashes its whole scenario, its controller and plant, and dqmr's version and build; the same
command on the same DIR runs only what is missing. The whole sweep is checked before anything flies; a flight that fails is recorded with
its error and does not stop the sweep. This sweep's runs are exported to ``sweep.csv`` (and
``sweep.parquet`` with pyarrow).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.util
import itertools
import json
import os
import pickle
import re
import signal
import sqlite3
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from . import _core, provenance
from .scenario import Scenario, base_spec, read_toml

_TOKEN = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def _parse_path(path: str) -> list[str | int]:
    parts = [m.group(1) if m.group(1) is not None else int(m.group(2)) for m in _TOKEN.finditer(path)]
    if not parts or "".join(f".{p}" if isinstance(p, str) else f"[{p}]" for p in parts).lstrip(".") != path:
        raise ValueError(f"parameters.path = {path!r}: expected a field path like 'vehicle.cant_deg' or 'disturbances[0].start'")
    return parts


def set_field(spec: dict, path: str, value) -> None:
    """Sets ``spec[path] = value``. A table the base leaves to its defaults (``[gains]`` for
    ``gains.kp``) is added; list entries must exist. The scenario itself checks the result, and
    refuses an unknown table or field."""
    parts = _parse_path(path)
    from .schema import tables as known

    node, tables = spec, known()
    for key in parts[:-1]:
        tables = tables.get(key) if isinstance(key, str) and tables is not None else None
        if isinstance(node, dict) and key not in node and tables is not None:
            node[key] = {}
        try:
            node = node[key]
        except (KeyError, IndexError, TypeError):
            raise ValueError(f"parameters.path = {path!r}: the scenario has no {key!r} there") from None
    leaf = parts[-1]
    if isinstance(leaf, int):
        if not isinstance(node, list) or leaf >= len(node):
            raise ValueError(f"parameters.path = {path!r}: index {leaf} is out of range")
    elif not isinstance(node, dict):
        raise ValueError(f"parameters.path = {path!r}: {leaf!r} is not inside a table")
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
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise ValueError(f"{field}.{key} = {v!r}: expected a finite number")
    return float(v)


#: Most values one parameter, and most runs one sweep, may ask for: more is a typing error.
MAX_VALUES = 100_000
MAX_RUNS = 1_000_000


def _count(t: dict, key: str, field: str) -> int:
    v = t[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or v != int(v) or not 1 <= v <= MAX_VALUES:
        raise ValueError(f"{field}.{key} = {v!r}: expected a whole number from 1 to {MAX_VALUES}")
    return int(v)


#: Fields of a sweep file that choose the plant rather than the scenario, with their defaults;
#: each can also be a parameter's path, to fly the same runs on both plants.
PLANT = {"backend": "native", "integrator": "RK4"}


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
        for i, p in enumerate(spec.get("parameters", [])):
            field = f"parameters[{i}]"
            if "path" not in p:
                raise ValueError(f"{field}.path = missing: expected the scenario field to vary")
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
                raise ValueError(f"{field} ({p['path']}): empty list of values")
            seen = set()
            for v in values:
                key = json.dumps(v, sort_keys=True)
                if key in seen:
                    raise ValueError(
                        f"{field} ({p['path']}): the value {v!r} is given twice; each run is flown once, so give each value once"
                    )
                seen.add(key)
            _parse_path(p["path"])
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
        for path, value in run.params.items():
            if path not in PLANT:
                set_field(spec, path, value)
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


def fly_run(spec: dict, run: Run, plant: dict | None = None) -> dict:
    """One run, in whichever process: metrics or the error, and how long it took. A controller
    of one's own is built for the run's scenario from its file or module."""
    start = time.perf_counter()
    try:
        scenario = Scenario(spec)
        own = own_controller(run.controller)
        controller = run.controller if own is None else _load(*own)(scenario)
        flight = scenario.fly(controller, **(plant or {}))
        return _result(flight, time.perf_counter() - start)
    except Exception as err:  # noqa: BLE001 - any failure is this run's result, not the sweep's end
        return _failed(err, time.perf_counter() - start)


def _result(flight: dict, seconds: float) -> dict:
    status = "error" if flight["metrics"] is None else "ok" if flight["error"] is None else "diverged"
    return {"status": status, "metrics": flight["metrics"], "error": flight["error"], "seconds": seconds}


def _failed(err: Exception, seconds: float = 0.0) -> dict:
    return {"status": "error", "metrics": None, "error": f"{type(err).__name__}: {err}", "seconds": seconds}


def _scenarios(specs: list[dict]) -> list[Scenario | dict]:
    """Each spec's scenario, or its failure as a run's result."""
    out: list[Scenario | dict] = []
    for spec in specs:
        try:
            out.append(Scenario(spec))
        except Exception as err:  # noqa: BLE001 - as in fly_run
            out.append(_failed(err))
    return out


def _fly_native(scenarios: list[Scenario | dict], runs: list[Run], threads: int) -> list[dict]:
    """Native runs in one call into the core on ``threads`` threads, metrics only."""
    flying = [i for i, s in enumerate(scenarios) if isinstance(s, Scenario)]
    # The core's batch itself: each run's provenance is the sweep's to write (see run).
    flights = _core.fly_many([scenarios[i]._core for i in flying], [runs[i].controller for i in flying], "metrics", threads)
    out = list(scenarios)
    for i, f in zip(flying, flights):
        out[i] = _result(f, f["seconds"])
    return out


def fly_batch(specs: list[dict], runs: list[Run], threads: int = 1) -> list[dict]:
    """Native runs flown together (as :func:`dqmr.fly_many` flies them), in whichever process;
    each run's metrics or error and how long it took, as :func:`fly_run` gives them."""
    return _fly_native(_scenarios(specs), runs, threads)


def _worker_init() -> None:
    # A Ctrl-C at the terminal reaches the workers too: the sweep decides what stops.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # One flight per core: BLAS threads would only compete with the other workers.
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    # A worker dies with the sweep that started it, even if that is killed (Linux).
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)


def _cell(value):
    """A parameter's value in a flat table: as it is, or as JSON for a table or a list."""
    return json.dumps(value) if isinstance(value, (dict, list)) else value


class Results:
    """The sweep's SQLite database: one row per finished run, committed with its batch. Opened
    with a sweep's ``keys``, it shows that sweep's runs only (a DIR may hold runs of older
    sweeps, or of the same sweep before its base or dqmr changed), in the order of ``keys`` (the
    sweep's own)."""

    def __init__(self, file: Path, keys: list[str] | None = None):
        self.keys = None if keys is None else {k: i for i, k in enumerate(keys)}
        #: Runs flown by the last :func:`run` (the others were in the database already).
        self.flown = 0
        try:
            self.db = sqlite3.connect(file)
            self.db.execute(
                "CREATE TABLE IF NOT EXISTS runs (key TEXT PRIMARY KEY, controller TEXT, params TEXT, status TEXT, "
                "error TEXT, metrics TEXT, seconds REAL, provenance TEXT)"
            )
            # Databases of older sweeps have no provenance column.
            if "provenance" not in [c[1] for c in self.db.execute("PRAGMA table_info(runs)")]:
                self.db.execute("ALTER TABLE runs ADD COLUMN provenance TEXT")
            self.db.commit()
            self.db.execute("SELECT key, controller, params, status, error, metrics, seconds FROM runs LIMIT 1").fetchall()
        except sqlite3.DatabaseError as err:
            raise ValueError(
                f"{file}: not a readable sweep database ({err}); it was left as it is: move it away, or give another --out"
            ) from None

    def done(self) -> set[str]:
        return {k for (k,) in self.db.execute("SELECT key FROM runs")}

    def add(self, run: Run, result: dict, origin: dict, commit: bool = True) -> None:
        """Stores a finished run with its provenance (dqmr's version and build, the whole
        scenario, the seed, the plant); ``commit=False`` leaves it to the next commit."""
        self.db.execute(
            "INSERT OR REPLACE INTO runs (key, controller, params, status, error, metrics, seconds, provenance) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (
                run.key,
                run.controller,
                json.dumps(run.params),
                result["status"],
                result["error"],
                json.dumps(result["metrics"]),
                result["seconds"],
                json.dumps(origin),
            ),
        )
        if commit:
            self.db.commit()

    def rows(self) -> list[dict]:
        """The runs stored: of this sweep only, when the database was opened with its keys."""
        out = []
        for key, controller, params, status, error, metrics, seconds in self.db.execute(
            "SELECT key, controller, params, status, error, metrics, seconds FROM runs ORDER BY key"
        ):
            if self.keys is None or key in self.keys:
                out.append(
                    {
                        "key": key,
                        "controller": controller,
                        "params": json.loads(params),
                        "status": status,
                        "error": error,
                        "metrics": json.loads(metrics),
                        "seconds": seconds,
                    }
                )
        return out if self.keys is None else sorted(out, key=lambda r: self.keys[r["key"]])

    def table(self) -> tuple[list[str], list[list]]:
        """One flat row per run: key, controller, each parameter, status, error, seconds, metrics."""
        rows = self.rows()
        params = sorted({p for r in rows for p in r["params"]})
        metrics = sorted({m for r in rows if r["metrics"] for m in r["metrics"] if m != "error"})
        header = ["key", "controller", *params, "status", "error", "seconds", *metrics]
        body = [
            [
                r["key"],
                r["controller"],
                *(_cell(r["params"].get(p)) for p in params),
                r["status"],
                r["error"],
                r["seconds"],
                *((r["metrics"] or {}).get(k) for k in metrics),
            ]
            for r in rows
        ]
        return header, body

    def export_csv(self, file: Path) -> None:
        """The table as CSV, a swept table or list as its JSON."""
        import csv

        header, body = self.table()
        with file.open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(header)
            w.writerows([["" if v is None else v for v in row] for row in body])

    def export_parquet(self, file: Path) -> None:
        """The same table as Parquet (needs pyarrow, in the ``sweep`` extra)."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        header, body = self.table()
        pq.write_table(pa.table({h: [row[i] for row in body] for i, h in enumerate(header)}), file)


def _progress(done: int, total: int, started: float) -> None:
    elapsed = time.perf_counter() - started
    rate = done / elapsed if elapsed > 0 else 0.0
    eta = (total - done) / rate if rate > 0 else float("inf")
    bar = "#" * int(30 * done / max(total, 1))
    print(f"\r[{bar:<30}] {done}/{total}  {elapsed:6.1f} s elapsed, ETA {eta:6.1f} s", end="", file=sys.stderr, flush=True)


#: Native runs per call into the core: enough to keep every thread busy to the end of a call,
#: few enough that the progress bar and the database follow closely.
BATCH = 128
#: Native runs per Ray task: one task costs Ray about a millisecond, a flight about 60.
RAY_BATCH = 16


def _parting(param: str) -> bool:
    """Whether runs that differ in ``param`` alone may be one flight for a while, which the core
    flies once (``dqmr.fly_many``): a parameter under one of the core's ``PARTING_FIELDS``
    (the duration, the disturbances)."""
    return _parse_path(param)[0] in _core.PARTING_FIELDS


def _family(run: Run) -> tuple:
    """What runs must have in common to share the start of their flights: the controller and
    every parameter but the parting ones (:func:`_parting`)."""
    return (
        run.controller,
        json.dumps({p: v for p, v in run.params.items() if not _parting(p)}, sort_keys=True, default=str),
    )


def _by_plant(sweep: Sweep, todo: list[Run]) -> tuple[list[Run], list[Run]]:
    """The native runs of dqmr's controllers, flown in batches, and the others (MuJoCo, or a
    controller of one's own: Python, so one process each). The native runs that may share
    their start side by side, so that they fly in one batch; the others in order."""
    native = [sweep.plant_of(r)["backend"] == "native" and own_controller(r.controller) is None for r in todo]
    first: dict[tuple, int] = {}
    for i, r in enumerate(todo):
        first.setdefault(_family(r), i)
    together = sorted((r for r, n in zip(todo, native) if n), key=lambda r: first[_family(r)])
    return together, [r for r, n in zip(todo, native) if not n]


def _batches(runs: list[Run], size: int) -> list[list[Run]]:
    """``runs`` (side by side by :func:`_family`) in batches of about ``size``, a family split
    only where it alone is larger."""
    batches: list[list[Run]] = [[]]
    for _, family in itertools.groupby(runs, key=_family):
        members = list(family)
        for part in (members[i : i + size] for i in range(0, len(members), size)):
            if batches[-1] and len(batches[-1]) + len(part) > size:
                batches.append([])
            batches[-1].extend(part)
    return [b for b in batches if b]


def _local(sweep: Sweep, todo: list[Run], workers: int, stop: threading.Event):
    """Lists of (run, result) as each batch finishes: native runs in batches on ``workers``
    threads of this process, two batches at a time on the core's one pool of that many
    (``batch::shared_pool``: the next batch takes the threads that the last flights of the
    other leave idle, and flies while its results are written), the next batch's scenarios
    built while they fly; MuJoCo runs and controllers of one's own (they hold the GIL) one by
    one on a pool of ``workers`` processes. Once ``stop`` is set nothing more starts: the
    batches in flight still come (the core's flights cannot be stopped midway), the process
    pool's queued runs are cancelled."""
    native, others = _by_plant(sweep, todo)
    # Small sweeps in small batches too, so that a killed one has kept most of its runs.
    size = max(workers, min(BATCH, len(native) // (4 * workers)))
    with ThreadPoolExecutor(max_workers=2) as flier:
        pending: list = []  # (batch, its flights' future), oldest first
        for batch in _batches(native, size):
            scenarios = _scenarios([sweep.spec_of(r) for r in batch])
            if len(pending) == 2:
                runs, flying = pending.pop(0)
                yield list(zip(runs, flying.result()))
            if stop.is_set():
                break
            pending.append((batch, flier.submit(_fly_native, scenarios, batch, workers)))
        for runs, flying in pending:
            yield list(zip(runs, flying.result()))
    if others and not stop.is_set():
        with ProcessPoolExecutor(max_workers=workers, initializer=_worker_init) as pool:
            futures = {pool.submit(fly_run, sweep.spec_of(r), sweep.for_worker(r), sweep.plant_of(r)): r for r in others}
            for fut in as_completed(futures):
                yield [(futures[fut], fut.result())]
                if stop.is_set():
                    pool.shutdown(wait=False, cancel_futures=True)
                    break


def _ray(sweep: Sweep, todo: list[Run], workers: int, address: str, stop: threading.Event):
    """Lists of (run, result) as each task finishes, on Ray: a cluster at ``address`` (dqmr
    must be installed on its nodes), or ``"local"`` for one started here with ``workers`` CPUs.
    Once ``stop`` is set the tasks still out are given up."""
    try:
        import ray
    except ImportError:
        raise ValueError("--ray needs Ray (the sweep extra): pip install ray") from None
    local = address == "local"
    threads = {v: "1" for v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")}
    ray.init(
        address=None if local else address,
        num_cpus=workers if local else None,
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={"env_vars": threads},
    )
    try:
        # Native runs go in batches, one CPU each; a MuJoCo run goes alone.
        one, many = ray.remote(num_cpus=1)(fly_run), ray.remote(num_cpus=1)(fly_batch)
        native, others = _by_plant(sweep, todo)
        batches = _batches(native, RAY_BATCH)
        pending = {many.remote([sweep.spec_of(r) for r in b], b): b for b in batches}
        pending |= {one.remote(sweep.spec_of(r), sweep.for_worker(r), sweep.plant_of(r)): [r] for r in others}
        while pending and not stop.is_set():
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                runs, results = pending.pop(ref), ray.get(ref)
                yield list(zip(runs, results if isinstance(results, list) else [results]))
    finally:
        ray.shutdown()


def check(sweep: Sweep, runs: list[Run]) -> None:
    """Refuses the sweep, before anything flies, if any run's scenario is invalid. The runs that
    differ in dqmr's controller alone are checked at once, as one scenario that lists all their
    controllers; each alone only where that one is refused, to name the runs at fault."""

    def refused(spec: dict) -> ValueError | None:
        try:
            Scenario(spec)
        except ValueError as err:
            return err
        return None

    groups: dict[str, list[Run]] = {}
    for r in runs:
        key = json.dumps(r.params, sort_keys=True, default=str) if own_controller(r.controller) is None else r.key
        groups.setdefault(key, []).append(r)
    bad = []
    for group in groups.values():
        spec: dict | None = sweep.spec_of(group[0])
        if len(group) > 1 and spec["controllers"] != [group[0].controller]:
            spec = None  # a parameter sets the controllers: each run alone
        elif len(group) > 1:
            spec["controllers"] = [r.controller for r in group]
        if spec is None or refused(spec) is not None:
            bad.extend((r, err) for r in group if (err := refused(sweep.spec_of(r))) is not None)
    if bad:
        order = {r.key: i for i, r in enumerate(runs)}
        r, err = min(bad, key=lambda b: order[b[0].key])
        raise ValueError(
            f"sweep: {len(bad)} of {len(runs)} runs are not valid scenarios, nothing was flown; "
            f"the first, {r.params} with {r.controller}: {err}"
        )


@contextlib.contextmanager
def _first_interrupt_stops(stop: threading.Event):
    """While flying, the first Ctrl-C sets ``stop``: what is in flight is written, nothing more
    starts; a second one interrupts at once. Only where Ctrl-C would interrupt (the main
    thread, Python's handler in place: not a background job that ignores it)."""
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield
        return

    def first(signum, frame):
        stop.set()
        signal.signal(signal.SIGINT, signal.default_int_handler)
        print("\ninterrupted: writing the runs in flight first (Ctrl-C again: without them)", file=sys.stderr)

    signal.signal(signal.SIGINT, first)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def run(sweep: Sweep, out: Path, workers: int | None = None, progress: bool = True, ray_address: str | None = None) -> Results:
    """Flies every run not yet in ``out/sweep.sqlite`` here on ``workers`` threads (default: the
    number of cores; MuJoCo runs on as many processes), or on Ray when ``ray_address`` is given;
    returns the results."""
    out.mkdir(parents=True, exist_ok=True)
    runs = sweep.runs()
    results = Results(out / "sweep.sqlite", [r.key for r in runs])
    done = results.done()
    todo = [r for r in runs if r.key not in done]
    check(sweep, todo)
    workers = workers or os.cpu_count() or 1
    started = time.perf_counter()
    if progress:
        _progress(0, len(todo), started)
    stop = threading.Event()
    finished = 0
    try:
        with _first_interrupt_stops(stop):
            flights = _local(sweep, todo, workers, stop) if ray_address is None else _ray(sweep, todo, workers, ray_address, stop)
            for batch in flights:
                for r, result in batch:
                    results.add(r, result, provenance.of(sweep.spec_of(r), **sweep.plant_of(r)), commit=False)
                # One commit (a disk sync) per batch.
                results.db.commit()
                finished += len(batch)
                if progress:
                    _progress(finished, len(todo), started)
    finally:
        if progress:
            print(file=sys.stderr)
    if stop.is_set():
        raise KeyboardInterrupt(f"{finished} of {len(todo)} runs flown and written")
    results.flown = len(todo)
    results.export_csv(out / "sweep.csv")
    if importlib.util.find_spec("pyarrow") is not None:
        results.export_parquet(out / "sweep.parquet")
    return results


def summary_figures(sweep: Sweep, results: Results, out: Path) -> list[Path]:
    """Final Δ, λ after release and completion time against the first swept parameter, one line
    per controller; and λ against completion time across all runs (a Pareto view)."""
    import matplotlib.pyplot as plt

    from . import plots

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
