"""The type stubs of the compiled core (python/dqmr/_core.pyi) against the built module: every
binding has a stub with the binding's argument names, what the stub says comes back does, and
the Python at a glance (docs/python.md) passes mypy with them."""

from __future__ import annotations

import ast
import keyword
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import dqmr
from dqmr import _core

ROOT = Path(__file__).resolve().parents[1]
STUB_FILE = ROOT / "python" / "dqmr" / "_core.pyi"
STUB = ast.parse(STUB_FILE.read_text(encoding="utf-8"))

# A scenario that flies in well under a millisecond, for the calls below.
SPEC = {
    "vehicle": {"preset": "neo11-tilted", "cant_deg": 20.0},
    "path": {"shape": "circle", "radius": 1.0, "zeta": 0.5, "duration": 4.0},
    "duration": 0.05,
    "controllers": ["recovery"],
}


# --- the stub, read with ast ------------------------------------------------------------------


def _decorators(f: ast.FunctionDef) -> set[str]:
    return {ast.unparse(d) for d in f.decorator_list}


def _is_typing_only(node: ast.stmt) -> bool:
    """A TypedDict or a type alias: names for type checkers, absent from the module at run time."""
    if isinstance(node, ast.ClassDef):
        return any(ast.unparse(b) == "TypedDict" for b in node.bases)
    if isinstance(node, ast.Assign) and isinstance(node.value, ast.Call):
        return ast.unparse(node.value.func) == "TypedDict"
    return isinstance(node, ast.AnnAssign) and ast.unparse(node.annotation) == "TypeAlias"


def _name(node: ast.stmt) -> str | None:
    if isinstance(node, ast.FunctionDef | ast.ClassDef):
        return node.name
    if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
        return node.target.id
    if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name):
        return node.targets[0].id
    return None


TOP = {_name(n): n for n in STUB.body if _name(n)}
RUNTIME_NAMES = {n for n, node in TOP.items() if not n.startswith("_") and not _is_typing_only(node)}
CLASSES = {n: node for n, node in TOP.items() if isinstance(node, ast.ClassDef) and n in RUNTIME_NAMES}
ALIASES = {n: node.value for n, node in TOP.items() if isinstance(node, ast.AnnAssign) and node.value is not None}


def _typed_dict_fields(name: str) -> dict[str, ast.expr] | None:
    node = TOP.get(name)
    if node is None or not _is_typing_only(node) or isinstance(node, ast.AnnAssign):
        return None
    if isinstance(node, ast.ClassDef):
        return {s.target.id: s.annotation for s in node.body if isinstance(s, ast.AnnAssign) and isinstance(s.target, ast.Name)}
    fields = node.value.args[1]
    assert isinstance(fields, ast.Dict)
    return {ast.literal_eval(k): v for k, v in zip(fields.keys, fields.values)}


def _members(cls: ast.ClassDef) -> dict[str, ast.FunctionDef]:
    return {f.name: f for f in cls.body if isinstance(f, ast.FunctionDef)}


def _stub_params(f: ast.FunctionDef, bound: bool) -> list[tuple[str, str, str | None]]:
    """(name, kind, default source) of a stub's parameters, without self or cls."""
    a = f.args
    positional = [(p, "positional_only") for p in a.posonlyargs] + [(p, "positional_or_keyword") for p in a.args]
    defaults: list[ast.expr | None] = [None] * (len(positional) - len(a.defaults)) + list(a.defaults)
    out = [(p.arg, kind, None if d is None else ast.unparse(d)) for (p, kind), d in zip(positional, defaults)]
    if a.vararg:
        out.append((a.vararg.arg, "var_positional", None))
    out += [(p.arg, "keyword_only", None if d is None else ast.unparse(d)) for p, d in zip(a.kwonlyargs, a.kw_defaults)]
    if a.kwarg:
        out.append((a.kwarg.arg, "var_keyword", None))
    return out[1:] if bound else out


def _text_params(signature: str) -> list[tuple[str, str, str | None]]:
    """(name, kind, default source) of a PyO3 ``__text_signature__``, without $self or $type."""
    parts, depth, current = [], 0, ""
    for ch in signature.strip()[1:-1]:
        depth += ch in "([{"
        depth -= ch in ")]}"
        if ch == "," and depth == 0:
            parts.append(current.strip())
            current = ""
        else:
            current += ch
    parts += [current.strip()] if current.strip() else []
    out: list[tuple[str, str, str | None]] = []
    keyword_only = False
    for part in parts:
        if part == "/":
            out = [(n, "positional_only" if k == "positional_or_keyword" else k, d) for n, k, d in out]
        elif part == "*":
            keyword_only = True
        elif part.startswith("**"):
            out.append((part[2:], "var_keyword", None))
        elif part.startswith("*"):
            out.append((part[1:], "var_positional", None))
            keyword_only = True
        elif not part.startswith("$"):
            name, _, default = part.partition("=")
            out.append((name, "keyword_only" if keyword_only else "positional_or_keyword", default or None))
    return out


def _same_default(a: str, b: str) -> bool:
    try:
        return ast.literal_eval(a) == ast.literal_eval(b)
    except ValueError:
        return a == b


def _signature_problems(where: str, runtime: list, stub: list) -> list[str]:
    """How the stub's parameters differ from the binding's. A binding's argument named by a
    Python keyword (``from``) is ``from_`` in the stub, positional-only (nothing else can pass it)."""
    renamed = [(f"{n}_" if keyword.iskeyword(n) else n, k, d) for n, k, d in runtime]
    if [n for n, *_ in renamed] != [n for n, *_ in stub]:
        return [f"{where}: parameters {[n for n, *_ in stub]} in the stub, {[n for n, *_ in runtime]} in the binding"]
    problems = []
    last_keyword_name = max((i for i, (n, *_) in enumerate(runtime) if keyword.iskeyword(n)), default=-1)
    for i, ((name, kind, default), (_, stub_kind, stub_default)) in enumerate(zip(renamed, stub)):
        if stub_kind != kind and not (
            stub_kind == "positional_only" and kind == "positional_or_keyword" and i <= last_keyword_name
        ):
            problems.append(f"{where}({name}): {stub_kind} in the stub, {kind} in the binding")
        if (default is None) != (stub_default is None):
            problems.append(f"{where}({name}): default {stub_default} in the stub, {default} in the binding")
        elif default not in (None, "...") and stub_default != "..." and not _same_default(default, stub_default):
            problems.append(f"{where}({name}): default {stub_default} in the stub, {default} in the binding")
    return problems


# --- (a) every binding has its stub -----------------------------------------------------------


def _runtime_public(obj: Any) -> set[str]:
    return {n for n in dir(obj) if not n.startswith("_")}


# Attributes every PyO3 class has, which no stub repeats (the constructor is checked apart).
_IMPLICIT = {"__doc__", "__module__", "__new__", "__dict__", "__weakref__", "__text_signature__"}


def test_every_binding_has_a_stub_and_every_stub_a_binding():
    runtime = _runtime_public(_core)
    assert not runtime - RUNTIME_NAMES, f"bindings without a stub in {STUB_FILE.name}: {sorted(runtime - RUNTIME_NAMES)}"
    assert not RUNTIME_NAMES - runtime, f"stubs of no binding (removed or renamed?): {sorted(RUNTIME_NAMES - runtime)}"
    for name, cls in CLASSES.items():
        members = set(_members(cls)) - {"__init__", "__new__"}
        attrs = {n for n in vars(getattr(_core, name)) if n not in _IMPLICIT and (not n.startswith("_") or n.endswith("__"))}
        assert not attrs - members, f"{name}: members without a stub: {sorted(attrs - members)}"
        assert not members - attrs, f"{name}: stubs of no member: {sorted(members - attrs)}"


def _runtime_kind(raw: Any) -> str:
    if isinstance(raw, staticmethod):
        return "staticmethod"
    if isinstance(raw, classmethod) or type(raw).__name__ == "classmethod_descriptor":
        return "classmethod"
    return "property" if type(raw).__name__ == "getset_descriptor" else "method"


def _stub_kind(f: ast.FunctionDef) -> str:
    decorators = _decorators(f)
    return next((k for k in ("staticmethod", "classmethod", "property") if k in decorators), "method")


def test_the_stubs_take_the_bindings_arguments():
    problems: list[str] = []
    for name in sorted(RUNTIME_NAMES):
        obj, node = getattr(_core, name), TOP[name]
        if isinstance(node, ast.FunctionDef):
            if obj.__text_signature__ is not None:
                problems += _signature_problems(name, _text_params(obj.__text_signature__), _stub_params(node, bound=False))
        elif isinstance(node, ast.ClassDef):
            members = _members(node)
            constructor = members.get("__new__") or members.get("__init__")
            if obj.__text_signature__ is None:
                assert constructor is None, f"{name}: a constructor in the stub, none in the binding"
            else:
                assert constructor is not None, f"{name}: no __new__ or __init__ in the stub"
                problems += _signature_problems(name, _text_params(obj.__text_signature__), _stub_params(constructor, bound=True))
            for member, f in members.items():
                if member in ("__new__", "__init__"):
                    continue
                kind, stub_kind = _runtime_kind(vars(obj)[member]), _stub_kind(f)
                text = getattr(getattr(obj, member), "__text_signature__", None)
                if kind != stub_kind:
                    problems.append(f"{name}.{member}: a {stub_kind} in the stub, a {kind} in the binding")
                elif text is not None:
                    bound = kind in ("method", "classmethod")
                    problems += _signature_problems(f"{name}.{member}", _text_params(text), _stub_params(f, bound=bound))
        else:
            assert isinstance(node, ast.AnnAssign), f"{name}: expected an annotated constant in the stub"
            problems += _conformance(name, obj, node.annotation)
    assert not problems, "\n".join(problems)


def test_the_signature_checks_see_a_difference():
    def stub(source: str) -> list:
        f = ast.parse(source).body[0]
        assert isinstance(f, ast.FunctionDef)
        return _stub_params(f, bound=False)

    assert not _signature_problems("f", _text_params("(t, x, from, to)"), stub("def f(t, x, from_, /, to): ..."))
    assert _signature_problems("f", _text_params("(t, x, window=1.0)"), stub("def f(t, y, window=1.0): ..."))
    assert _signature_problems("f", _text_params("(t, x, window=1.0)"), stub("def f(t, x, window=2.0): ..."))
    assert _signature_problems("f", _text_params("(t, x, window=1.0)"), stub("def f(t, x, /, window=1.0): ..."))
    assert _signature_problems("f", _text_params("(name, **overrides)"), stub("def f(name, overrides): ..."))


# --- what comes back is what the stub says ----------------------------------------------------


def _conformance(where: str, value: Any, annotation: ast.expr) -> list[str]:
    """How ``value`` departs from the stub's ``annotation`` (TypedDicts key for key)."""
    text = ast.unparse(annotation)
    if isinstance(annotation, ast.BinOp) and isinstance(annotation.op, ast.BitOr):
        left, right = _conformance(where, value, annotation.left), _conformance(where, value, annotation.right)
        return left + right if left and right else []
    if isinstance(annotation, ast.Constant) and annotation.value is None:
        return [] if value is None else [f"{where}: {value!r} is not None"]
    if isinstance(annotation, ast.Name):
        name = annotation.id
        if name in ALIASES:
            return _conformance(where, value, ALIASES[name])
        fields = _typed_dict_fields(name)
        if fields is not None:
            if not isinstance(value, dict) or set(value) != set(fields):
                got = sorted(value) if isinstance(value, dict) else type(value).__name__
                return [f"{where}: {name} has keys {sorted(fields)}, the binding gave {got}"]
            return [p for key, ann in fields.items() for p in _conformance(f"{where}[{key!r}]", value[key], ann)]
        scalar = {"float": float, "int": int, "bool": bool, "str": str}.get(name) or getattr(_core, name, None)
        if isinstance(scalar, type):
            ok = isinstance(value, scalar) and not (scalar is int and isinstance(value, bool))
            return [] if ok else [f"{where}: {value!r:.40} ({type(value).__name__}), the stub says {text}"]
        return [] if name == "Any" else [f"{where}: no run-time check for the annotation {text}"]
    if isinstance(annotation, ast.Subscript):
        outer = ast.unparse(annotation.value)
        args = annotation.slice.elts if isinstance(annotation.slice, ast.Tuple) else [annotation.slice]
        if outer == "NDArray":
            dtype = np.dtype(getattr(np, ast.unparse(args[0]).removeprefix("np.")))
            ok = isinstance(value, np.ndarray) and value.dtype == dtype
            return [] if ok else [f"{where}: {type(value).__name__} {getattr(value, 'dtype', '')}, the stub says {text}"]
        if outer == "tuple":
            if not isinstance(value, tuple) or len(value) != len(args):
                return [f"{where}: {value!r:.60}, the stub says {text}"]
            return [p for i, (v, a) in enumerate(zip(value, args)) for p in _conformance(f"{where}[{i}]", v, a)]
        if outer == "list":
            if not isinstance(value, list):
                return [f"{where}: a {type(value).__name__}, the stub says {text}"]
            return [p for i, v in enumerate(value) for p in _conformance(f"{where}[{i}]", v, args[0])]
    return [f"{where}: no run-time check for the annotation {text}"]


def _calls(tmp_path: Path) -> tuple[dict[str, Any], dict[str, Callable[[], Any]]]:
    """An instance of each class, and a cheap call of each callable (qualified by its class)."""
    s = _core.Scenario.from_dict(SPEC)
    v, path = s.vehicle, s.path
    law = _core.TimeLaw(0.0, 1.0, 1.0, 4.0)
    x = _core.state_from_pose(s.initial_pose()[:3], s.initial_pose()[3:])
    ctl = _core.FlightController(s, "recovery")
    vehicle_file = tmp_path / "vehicle.toml"
    vehicle_file.write_text('preset = "neo11"\n', encoding="utf-8")
    points = [[1.0, 0.0, 0.0], [1.0, 0.1, 0.0]]
    instances = {
        "Vehicle": v,
        "Path": path,
        "TimeLaw": law,
        "Reference": _core.Reference(path, law),
        "Scenario": s,
        "FlightController": ctl,
        "Episodes": _core.Episodes(s, [0, 1], "wrench", 1),
    }
    calls: dict[str, Callable[[], Any]] = {
        "Vehicle.preset": lambda: _core.Vehicle.preset("neo11-tilted", cant_deg=10.0),
        "Vehicle.from_toml": lambda: _core.Vehicle.from_toml(vehicle_file),
        "Vehicle.from_toml_str": lambda: _core.Vehicle.from_toml_str('preset = "neo11"\n'),
        "Vehicle.from_dict": lambda: _core.Vehicle.from_dict({"preset": "neo11"}),
        "Vehicle.allocation_matrix": v.allocation_matrix,
        "Vehicle.hover_speeds": v.hover_speeds,
        "Vehicle.max_lateral_force": lambda: v.max_lateral_force(8),
        "Vehicle.lateral_force": lambda: v.lateral_force(0.0),
        "Vehicle.max_hover_tilt": lambda: v.max_hover_tilt(8),
        "Vehicle.wrench": lambda: v.wrench(v.hover_speeds()),
        "Vehicle.allocate": lambda: v.allocate([0.0, 0.0, 30.0, 0.0, 0.0, 0.0]),
        "Vehicle.is_attainable": lambda: v.is_attainable([0.0, 0.0, 30.0, 0.0, 0.0, 0.0]),
        "Vehicle.__repr__": lambda: repr(v),
        "Path.from_dict": lambda: _core.Path.from_dict(SPEC["path"]),
        "Path.from_toml_str": lambda: _core.Path.from_toml_str('shape = "circle"\nradius = 1.0\nzeta = 0.5\nduration = 4.0\n'),
        "Path.position": lambda: path.position([0.0, 1.0]),
        "Path.position_derivatives": lambda: path.position_derivatives([0.0, 1.0]),
        "Path.attitude": lambda: path.attitude([0.0, 1.0]),
        "Path.output_derivatives": lambda: path.output_derivatives([0.0, 1.0]),
        "Path.arc_length": lambda: path.arc_length([0.0, 1.0]),
        "Path.parameter_at_length": lambda: path.parameter_at_length([0.0, 1.0]),
        "Path.closest": lambda: path.closest(points),
        "Path.closest_global": lambda: path.closest_global(points),
        "TimeLaw.__new__": lambda: _core.TimeLaw(0.0, 1.0, 1.0, 4.0),
        "TimeLaw.at": lambda: law.at([0.0, 1.0]),
        "Reference.__new__": lambda: _core.Reference(path, law),
        "Reference.at": lambda: instances["Reference"].at([0.0, 1.0]),
        "Scenario.from_toml_str": lambda: _core.Scenario.from_toml_str(s.resolved_toml()),
        "Scenario.from_dict": lambda: _core.Scenario.from_dict(SPEC),
        "Scenario.resolved_toml": s.resolved_toml,
        "Scenario.s_desired": lambda: s.s_desired([0.0, 6.0]),
        "Scenario.initial_pose": s.initial_pose,
        "Scenario.fly": lambda: s.fly("recovery"),
        "FlightController.__new__": lambda: _core.FlightController(s, "recovery"),
        "FlightController.command": lambda: ctl.command(0.0, x),
        "Episodes.__new__": lambda: _core.Episodes(s, [0], "speeds", 1),
        "Episodes.reset": lambda: instances["Episodes"].reset(0, 3, s),
        "Episodes.observe": lambda: instances["Episodes"].observe(),
        "Episodes.step": lambda: instances["Episodes"].step(np.tile([0.0, 0.0, 30.0, 0.0, 0.0, 0.0], (2, 1))),
        "Episodes.__len__": lambda: len(instances["Episodes"]),
        "Episodes.states": lambda: instances["Episodes"].states(),
        "flight_metrics": lambda: _core.flight_metrics(s, [0.0, 0.1], points),
        "from_px4": lambda: _core.from_px4(points, [[1.0, 0.0, 0.0, 0.0]] * len(points), points),
        "fly_many": lambda: _core.fly_many([s, s], ["recovery", "tracking"], "metrics", 2),
        # MujocoPlant.__new__ needs MuJoCo's model and the address of mj_step (tests/test_mujoco.py).
        "bench_controller": lambda: _core.bench_controller(s, "recovery", samples=1, batch=1, flights=1),
        "path_errors": lambda: _core.path_errors(path, [0.0, 0.1], points, [0.0, 0.1]),
        "toml_key_positions": lambda: _core.toml_key_positions("a = 1\n[b]\nc = 2\n"),
        "scenario_schema": _core.scenario_schema,
        "catch_up_bound": lambda: _core.catch_up_bound(s, 1.0, 0.0, 0.0),
        "max_velocity_curve": lambda: _core.max_velocity_curve(s, 0.0, 1.0),
        "time_optimal_profile": lambda: _core.time_optimal_profile(s, 0.0, 0.0, 1.0, 0.0),
        "topp_sets": lambda: _core.topp_sets(s, 0.0, 0.0, 1.0, 0.0),
        "settling_time": lambda: _core.settling_time([0.0, 1.0, 2.0], [1.0, 0.0, 0.0], 0.5),
        "window_stats": lambda: _core.window_stats([0.0, 1.0], [1.0, 2.0], 0.0, 1.0),
        "linearize": lambda: _core.linearize(v, x),
        "linearizing_input": lambda: _core.linearizing_input(v, x, np.zeros(6)),
        "state_derivative": lambda: _core.state_derivative(v, x, np.zeros(6)),
        "z_coordinates": lambda: _core.z_coordinates(x),
        "state_from_pose": lambda: _core.state_from_pose([0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0]),
    }
    return instances, calls


def _mentions_typed_dict(annotation: ast.expr | None) -> bool:
    return annotation is not None and any(isinstance(n, ast.Name) and _typed_dict_fields(n.id) for n in ast.walk(annotation))


def test_what_the_bindings_return_is_what_the_stubs_say(tmp_path):
    instances, calls = _calls(tmp_path)
    stubbed: dict[str, ast.FunctionDef] = {n: f for n, f in TOP.items() if isinstance(f, ast.FunctionDef)}
    for name, cls in CLASSES.items():
        stubbed |= {f"{name}.{m}": f for m, f in _members(cls).items()}
    unknown = set(calls) - set(stubbed)
    assert not unknown, f"calls of no stub: {sorted(unknown)}"
    # Above all the dicts: a key added or renamed in the binding must be in its TypedDict.
    uncalled = [n for n, f in stubbed.items() if _mentions_typed_dict(f.returns) and n not in calls]
    assert not uncalled, f"give these a call in _calls, to check their dict against the stub: {uncalled}"
    problems: list[str] = []
    for name, call in calls.items():
        f = stubbed[name]
        if "property" not in _decorators(f):
            assert f.returns is not None, f"{name}: no return annotation in the stub"
            problems += _conformance(f"{name}()", call(), f.returns)
    for name, cls in CLASSES.items():
        for member, f in _members(cls).items():
            if "property" in _decorators(f):
                assert name in instances, f"{name}: give _calls an instance, to check its properties"
                assert f.returns is not None
                problems += _conformance(f"{name}.{member}", getattr(instances[name], member), f.returns)
    assert not problems, "\n".join(problems)


def test_the_return_checks_see_a_difference():
    flight = _core.Scenario.from_dict(SPEC).fly("recovery")
    assert _conformance("fly", {**flight, "extra": 1}, ast.Name("Flight"))
    assert _conformance("fly", {**flight, "t": list(flight["t"])}, ast.Name("Flight"))
    assert _conformance("x", np.zeros(3, dtype=np.int64), ast.parse("NDArray[np.float64]", mode="eval").body)
    assert _conformance("x", True, ast.Name("int"))
    assert not _conformance("x", None, ast.parse("float | None", mode="eval").body)


# --- (b) docs/python.md's Python under mypy --------------------------------------------------

# The page's placeholders: a log's times, positions and scheduled path parameters.
PRELUDE = """\
import numpy as np
from numpy.typing import NDArray

t: NDArray[np.float64] = np.linspace(0.0, 40.0, 100)
positions: NDArray[np.float64] = np.zeros((100, 3))
s_desired: NDArray[np.float64] = np.linspace(0.0, 40.0, 100)
"""

# That the stubs are in force: what mypy must say of these lines (dqmr not found, or found
# without py.typed, or found as Any, would say otherwise).
PROBE = """\
import dqmr
from dqmr import _core

reveal_type(dqmr.Vehicle.preset("neo11"))
reveal_type(_core.Scenario.from_toml_str("").fly("recovery")["lambda"])
_core.Scenario.from_toml_str("").fly("recovery")["lamda"]
"""
PROBE_SAYS = {
    4: 'note: Revealed type is "dqmr._core.Vehicle"',
    5: "numpy.dtype[numpy.float64]]",
    6: 'error: TypedDict "Flight" has no key "lamda"',
}

# --strict, except for calls of dqmr's Python functions not annotated yet (Spiral, Path.position).
MYPY_FLAGS = ["--strict", "--untyped-calls-exclude=dqmr", "--warn-unreachable", "--no-color-output", "--no-error-summary"]


def glance_python() -> tuple[str, int]:
    """The ```python block of docs/python.md ("Python at a glance"), and the line it starts on."""
    page = (ROOT / "docs" / "python.md").read_text(encoding="utf-8")
    block = re.search(r"^```python\n(.*?)^```", page, re.S | re.M)
    assert block, "docs/python.md: no ```python block"
    return block.group(1), page[: block.start(1)].count("\n") + 1


@pytest.mark.slow
def test_the_python_at_a_glance_passes_mypy(tmp_path, request):
    pytest.importorskip("mypy", reason="mypy is not installed (pip install mypy; the test extra)")
    code, first_line = glance_python()
    (tmp_path / "glance.py").write_text(PRELUDE + code, encoding="utf-8")
    (tmp_path / "probe.py").write_text(PROBE, encoding="utf-8")
    (tmp_path / "mypy.ini").write_text("[mypy]\n", encoding="utf-8")  # no config from elsewhere
    cache = request.config.cache.mkdir("mypy") if getattr(request.config, "cache", None) else tmp_path / "cache"
    cmd = [sys.executable, "-m", "mypy", *MYPY_FLAGS, "--config-file", "mypy.ini", "--cache-dir", str(cache)]
    cmd += ["--python-executable", sys.executable, "glance.py", "probe.py"]
    run = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=120)
    lines = [line for line in run.stdout.splitlines() if line.strip()]
    assert run.returncode in (0, 1) and not run.stderr.strip(), f"mypy did not run:\n{run.stdout}\n{run.stderr}"
    offset = first_line - 1 - PRELUDE.count("\n")

    def in_page(line: str) -> str:
        m = re.match(r"glance\.py:(\d+):(.*)", line)
        return f"docs/python.md:{int(m.group(1)) + offset}:{m.group(2)}" if m else line

    page = [in_page(line) for line in lines if line.startswith("glance.py")]
    assert not page, "mypy on docs/python.md's Python (" + " ".join(MYPY_FLAGS) + "):\n" + "\n".join(page)
    probe = [line for line in lines if line.startswith("probe.py")]
    for n, says in PROBE_SAYS.items():
        assert any(line.startswith(f"probe.py:{n}:") and says in line for line in probe), f"expected {says!r}:\n" + "\n".join(
            probe
        )
    assert [line for line in probe if ": error:" in line] == [line for line in probe if line.startswith("probe.py:6: error:")]


def test_the_package_is_marked_typed():
    assert (Path(dqmr.__file__).parent / "py.typed").is_file()
    assert (Path(dqmr.__file__).parent / "_core.pyi").is_file()
