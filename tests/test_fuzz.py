"""Generated hostile input, as a careless or hostile user would give it: mutations of the bundled
scenarios (deleted fields, wrong types, NaN, ±inf, −0, huge and tiny values, unknown keys, deep
nesting, long and non-ASCII strings, tables as arrays, base chains), wrong arguments for the
public functions (shapes, dtypes, strings, non-finite values), mutated sweep files (held to the
sweep schema), output manifests of any content, damaged flight logs for ``evaluate``, and
controllers of one's own that return anything.

Oracle, for every case: a finished flight (or call) whose numbers are all finite, a flight that
stopped with its reason in ``error``, or one ``ValueError`` that names a field or says what was
expected. Never a panic, another exception, or a non-finite number without an error. Slow cases
are caught by the bounds the scenario states (docs/scenarios.md), not by timing here.

``make test`` runs a fixed-seed budget of about a minute. For thousands of cases::

    DQMR_FUZZ_EXAMPLES=3000 .venv/bin/python -m pytest tests/test_fuzz.py
"""

from __future__ import annotations

import copy
import functools
import json
import math
import os
import re
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import dqmr
from dqmr import evaluate, gym
from dqmr.scenario import BUNDLED, base_spec, read_toml

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = int(os.environ.get("DQMR_FUZZ_EXAMPLES", "2000"))
BUDGET = settings(max_examples=EXAMPLES, derandomize=True, deadline=None, database=None, suppress_health_check=list(HealthCheck))

#: What "names a field or says what was expected" looks like in dqmr's errors.
CLEAR = re.compile(
    r"[\w\]]+ = |expected|unknown field|missing field|invalid type|invalid length|not a|no |is not|cannot|needs|while processing '"
)

SCALARS = st.one_of(
    st.sampled_from(
        [
            math.nan,
            math.inf,
            -math.inf,
            -0.0,
            0.0,
            1e308,
            -1e308,
            5e-324,
            1e-300,
            1e300,
            -1.0,
            2**63,
            2**64 + 1,
            -(2**63),
            True,
            "",
            "x" * 10_000,
            "ü—∂\u202e",
            [],
            {},
            [1.0, 2.0],
            {"a": 1},
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.text(max_size=40),
    st.lists(st.floats(), max_size=7),
)


def _short(name: str) -> dict:
    """A bundled scenario cut to 7 s with a hold and a push inside it, so a case flies fast."""
    spec = base_spec(name, Path("."))
    spec["duration"] = 7.0
    spec["disturbances"] = [
        {"kind": "hold", "start": 5.5, "duration": 0.5},
        {"kind": "pulse", "start": 6.2, "duration": 0.2, "force": [2.0, 0.0, 0.0]},
    ]
    spec.setdefault("timing", {})["t0"] = 1.0
    return spec


BASES = {name: _short(name) for name in BUNDLED}


def _paths(node, prefix=()):
    """Every key path into a spec (tables and arrays), leaves and containers."""
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        yield (*prefix, k)
        yield from _paths(v, (*prefix, k))


def _parent(spec, path):
    node = spec
    for k in path[:-1]:
        node = node[k]
    return node


@st.composite
def mutated_scenarios(draw):
    """A bundled scenario with one to three mutations, and the controller to fly."""
    spec = copy.deepcopy(BASES[draw(st.sampled_from(sorted(BASES)))])
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(spec))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, key = _parent(spec, path), path[-1]
        kind = draw(st.sampled_from(["scale"] * 4 + ["replace"] * 3 + ["delete", "unknown", "as_array", "deep"]))
        value = parent[key]
        if kind == "scale" and isinstance(value, (int, float)) and not isinstance(value, bool):
            # Valid-looking extremes, which fly: the physics at its edges.
            parent[key] = value * draw(st.sampled_from([0.0, -1.0, 1e-9, 1e-3, 0.3, 0.9, 1.1, 3.0, 1e3, 1e9]))
        elif kind in ("scale", "replace"):
            parent[key] = draw(SCALARS)
        elif kind == "delete":
            del parent[key]
        elif kind == "unknown" and isinstance(parent, dict):
            parent[draw(st.text(min_size=1, max_size=12))] = draw(SCALARS)
        elif kind == "as_array" and isinstance(parent[key], dict):
            parent[key] = list(parent[key].values())
        elif kind == "deep":
            deep = 1.0
            for _ in range(draw(st.integers(10, 200))):
                deep = [deep] if draw(st.booleans()) else {"a": deep}
            parent[key] = deep
    controllers = spec.get("controllers")
    names = [c for c in controllers if isinstance(c, str)] if isinstance(controllers, list) else []
    name = draw(st.sampled_from(names or ["tracking"]) | st.sampled_from(["recovery-optimal", "pid", "lqr"]))
    return spec, name


def _finite(value, where="") -> None:
    """Every number in a result (arrays, dicts, tuples) is finite; None stands for "no value"."""
    if value is None or isinstance(value, (str, bool)):
        return
    if isinstance(value, dict):
        for k, v in value.items():
            _finite(v, f"{where}.{k}")
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _finite(v, f"{where}[{i}]")
    elif isinstance(value, np.ndarray):
        if value.dtype.kind == "f":
            assert np.isfinite(value).all(), f"{where}: non-finite entries"
    elif isinstance(value, (int, float, np.floating, np.integer)):
        assert math.isfinite(value), f"{where} = {value}"


def _clear(err: BaseException) -> None:
    """One ValueError (or, for a Python argument of the wrong type, a TypeError) that says what
    it wanted; never a panic or an internal error."""
    said = str(err) + " " + " ".join(getattr(err, "__notes__", []))
    assert type(err).__name__ != "PanicException", said
    assert isinstance(err, (ValueError, TypeError)), f"{type(err).__name__}: {said}"
    assert said.strip() and CLEAR.search(said), f"unclear: {said[:300]}"


#: The bundled sweeps and one with every kind of key, as the mutations' starting points.
SWEEP_FILES = {f.name: read_toml(f) for f in sorted((ROOT / "scenarios").glob("sweep_*.toml"))}
SWEEP_FILES["every-key"] = {
    "base": "paper",
    "controllers": ["tracking", "recovery-optimal"],
    "seed": 3,
    "backend": "native",
    "integrator": "RK4",
    "parameters": [
        {"path": "disturbances[0].duration", "grid": {"start": 1.0, "stop": 4.0, "num": 3}},
        {"path": "gains.kp", "random": {"low": 2.0, "high": 6.0, "count": 2}},
        {"path": "vehicle.cant_deg", "values": [15.0, 20.0]},
    ],
}


@st.composite
def mutated_sweeps(draw):
    """A sweep file with one mutation (so that whatever is wrong with it is in one place)."""
    doc = copy.deepcopy(SWEEP_FILES[draw(st.sampled_from(sorted(SWEEP_FILES)))])
    path = draw(st.sampled_from(list(_paths(doc))))
    parent, key = _parent(doc, path), path[-1]
    kind = draw(st.sampled_from(["scale", "replace", "replace", "delete", "unknown", "as_array"]))
    value = parent[key]
    if kind == "scale" and isinstance(value, (int, float)) and not isinstance(value, bool):
        parent[key] = value * draw(st.sampled_from([0.0, -1.0, 0.5, 1.1, 1e9]))
    elif kind in ("scale", "replace"):
        parent[key] = draw(SCALARS | st.sampled_from(["controllers", "a..b", "[0]", "mujoco", "values"]))
    elif kind == "delete":
        del parent[key]
    elif kind == "unknown" and isinstance(parent, dict):
        parent[draw(st.text(min_size=1, max_size=12))] = draw(SCALARS)
    elif kind == "as_array" and isinstance(value, dict):
        parent[key] = list(value.values())
    return doc


def _field(path) -> str:
    """A schema error's place as dqmr's errors name it: ``sweep.seed``, ``parameters[0].grid.num``."""
    parts = list(path)
    text = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in parts).lstrip(".")
    return text if parts[:1] == ["parameters"] and len(parts) > 1 else f"sweep.{text}".rstrip(".")


@pytest.mark.slow
@settings(BUDGET, max_examples=max(EXAMPLES // 4, 1))
@given(mutated_sweeps())
def test_the_sweep_parser_and_the_sweep_schema_agree(doc):
    # `dqmr schema --sweep` is what editors check a sweep file with: a file it refuses, the parser
    # refuses, naming the field (or the table holding it); a file the parser takes, it takes too.
    from dqmr import sweep
    from dqmr.sweep.spec import schema

    errors = list(jsonschema.Draft202012Validator(schema()).iter_errors(doc))
    try:
        sweep.Sweep.from_dict(doc, ROOT / "scenarios")
    except FileNotFoundError as err:  # a base that is neither a file nor a bundled name
        assert "base = " in str(err) and not errors, str(err)
        event("no such base")
        return
    except Exception as err:  # noqa: BLE001 - the oracle judges every exception
        _clear(err)
        if errors:
            named = {_field(e.absolute_path) for e in errors} | {_field(list(e.absolute_path)[:-1]) for e in errors}
            assert any(f in str(err) for f in named), (str(err)[:300], sorted(named))
        event("refused by both" if errors else "refused by the parser alone")
        return
    assert not errors, [e.message[:120] for e in errors]
    event("taken by both")


JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)
#: File names as a damaged or hostile manifest may give them: outside the folder, in a subfolder,
#: absolute, empty, with a NUL, the manifest itself, or a file the folder holds.
NAMES = st.sampled_from(
    ["../victim.txt", "sub/inner.png", "sub", "/tmp", "", ".", "..", "a\x00b", "manifest.json", "kept.png", "link.png"]
) | st.text(max_size=12)


@pytest.mark.slow
@settings(BUDGET, max_examples=max(EXAMPLES // 4, 1))
@given(
    st.one_of(
        JSON,
        st.text(max_size=30),
        st.fixed_dictionaries({"files": st.dictionaries(NAMES, JSON, max_size=4)}),
        # Every file the folder holds listed, and more: the folder may be prepared.
        st.dictionaries(NAMES, JSON, max_size=4).map(lambda d: {"files": {"kept.png": {}, "link.png": {}, "sub": {}, **d}}),
    )
)
def test_a_manifest_of_any_content_touches_nothing_outside_its_folder(doc):
    # An output folder holding a plain file, a subfolder, and a link to a file outside; beside it a
    # file of the user's. Whatever its manifest says, preparing the folder deletes only plain files
    # the manifest lists by name in the folder itself, or refuses, naming the manifest or --out.
    import tempfile

    from dqmr import report

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        victim, out = root / "victim.txt", root / "out"
        (out / "sub").mkdir(parents=True)
        victim.write_text("keep")
        (out / "sub" / "inner.png").write_text("keep")
        (out / "kept.png").write_text("x")
        (out / "link.png").symlink_to(victim)
        text = doc if isinstance(doc, str) else json.dumps(doc)
        (out / "manifest.json").write_text(text)
        before = {p.relative_to(root) for p in root.rglob("*")}
        try:
            report.prepare(out)
        except Exception as err:  # noqa: BLE001 - the oracle judges every exception
            _clear(err)
            assert "manifest.json" in str(err) or "--out" in str(err), str(err)
            assert {p.relative_to(root) for p in root.rglob("*")} == before  # refused before deleting anything
            event("refused")
        else:
            listed = set(doc["files"])
            gone = {p for p in before if not (root / p).exists() and not (root / p).is_symlink()}
            assert gone <= {Path("out") / n for n in listed} | {Path("out/manifest.json")}, gone
            assert (out / "link.png").is_symlink() or "link.png" in listed
            event("prepared")
        assert victim.read_text() == "keep" and (out / "sub" / "inner.png").read_text() == "keep"


@functools.cache
def _log() -> tuple[object, list[str], np.ndarray]:
    """A short flight of PD tracking as a CSV table of t, x, y, z, qw..qz, vx..vz at 50 Hz."""
    scenario = dqmr.Scenario(BASES["paper"])
    f = scenario.fly("tracking")
    rows = slice(None, None, 10)
    table = np.column_stack([f["t"][rows], f["position"][rows], f["attitude"][rows], f["velocity"][rows]])
    return scenario, ["t", "x", "y", "z", "qw", "qx", "qy", "qz", "vx", "vy", "vz"], table


CELLS = st.sampled_from(["nan", "inf", "-inf", "1e308", "-1e308", "abc", "", "0", "1e-320", "ü", '"', "1,2"])


@st.composite
def damaged_logs(draw) -> bytes:
    """The CSV log with one or two kinds of damage: columns dropped, renamed or added, cells
    replaced, rows cut, reordered or repeated, or bytes that are not a table at all."""
    _, header, table = _log()
    header, cells = list(header), [[repr(float(v)) for v in row] for row in table]
    for _ in range(draw(st.integers(1, 2))):
        kind = draw(st.sampled_from(["drop", "rename", "add", "cell", "cell", "cut", "reverse", "repeat", "bytes"]))
        if kind == "bytes":
            return draw(st.binary(max_size=200) | st.sampled_from([b"", b"t,x,y,z\n", b"\xff\xfe\x00t,x\n1,2\n"]))
        if kind in ("drop", "rename") and header:
            i = draw(st.integers(0, len(header) - 1))
            if kind == "drop":
                del header[i]
                cells = [row[:i] + row[i + 1 :] for row in cells]
            else:
                header[i] = draw(st.sampled_from(["T", "t", "x", " x", "controller", "t_s", ""]))
        elif kind == "add":
            header.append(draw(st.sampled_from(["controller", "p_world_x_m", "extra", "t"])))
            value = draw(CELLS)
            cells = [[*row, value] for row in cells]
        elif kind == "cell" and cells and header:
            r, c = draw(st.integers(0, len(cells) - 1)), draw(st.integers(0, len(header) - 1))
            cells[r][c] = draw(CELLS)
        elif kind == "cut":
            cells = cells[: draw(st.sampled_from([0, 1, 2, 5]))]
        elif kind == "reverse":
            cells = cells[::-1]
        elif kind == "repeat" and cells:
            r = draw(st.integers(0, len(cells) - 1))
            cells.insert(r, list(cells[r]))
    return ("\n".join(",".join(row) for row in [header, *cells]) + "\n").encode()


@pytest.mark.slow
@settings(BUDGET, max_examples=max(EXAMPLES // 8, 1))
@given(damaged_logs())
def test_a_damaged_flight_log_scores_finite_numbers_or_names_the_file(data):
    # dqmr evaluate on a log as it may come from elsewhere: finite metrics (or None where the log
    # cannot tell), or one ValueError that names the file and says what was expected.
    import tempfile

    scenario, _, _ = _log()
    with tempfile.TemporaryDirectory() as tmp:
        file = Path(tmp) / "flight.csv"
        file.write_bytes(data)
        try:
            result = evaluate.evaluate(file, scenario)
        except Exception as err:  # noqa: BLE001 - the oracle judges every exception
            _clear(err)
            assert str(file) in str(err), str(err)[:300]
            event(f"refused: {str(err)[len(str(file)) + 2 :][:30]}")
            return
    _finite({k: v for k, v in result["metrics"].items() if k != "error"}, "metrics")
    for key in ("lambda", "delta"):
        _finite(result[key], key)
    event("scored")


#: Log columns that must be finite in every row the flight kept (μ, τ*, ρ are NaN where a
#: controller has none: the PID has no μ, tracking no τ*).
STATE_COLUMNS = (
    "t",
    "position",
    "velocity",
    "attitude",
    "omega",
    "rotor_speeds",
    "rotor_commands",
    "lambda",
    "delta",
    "s_closest",
)


def _judged(fly) -> dict | None:
    """``fly()`` under the oracle: refused with a clear error (None), or a flight, stopped (if it
    stopped) with its reason, whose every kept number is finite."""
    try:
        flight = fly()
    except Exception as err:  # noqa: BLE001 - the oracle judges every exception
        _clear(err)
        event(f"refused: {str(err)[:40]}")
        return None
    event("flew" if flight["error"] is None else f"stopped: {flight['error'].split(':')[0][:30]}")
    for key in STATE_COLUMNS:
        _finite(flight[key], key)
    _finite({k: v for k, v in flight["metrics"].items() if k != "error"}, "metrics")
    assert flight["error"] is None or flight["error"].strip()
    return flight


@pytest.mark.slow
@BUDGET
@given(mutated_scenarios())
def test_a_mutated_scenario_flies_finite_numbers_or_names_the_field(case):
    spec, name = case
    flight = _judged(lambda: dqmr.Scenario(spec).fly(name))
    assert flight is None or flight["metrics"]["error"] == flight["error"]


def _arrays():
    """Array-likes of every wrong kind: shapes, dtypes, strings, non-finite entries."""
    shapes = st.sampled_from([(), (0,), (1,), (3,), (4,), (6,), (14,), (2, 3), (5, 3), (3, 5), (2, 14), (14, 1)])
    floats = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([0.0, 1.0, -1.0, 0.5])
    numeric = st.tuples(shapes, st.lists(floats, min_size=70, max_size=70)).map(lambda sv: np.resize(np.array(sv[1]), sv[0]))
    return (
        numeric.flatmap(lambda a: st.sampled_from(_retyped(a)))
        | SCALARS
        | st.sampled_from([None, ["a"] * 14, np.array(["x"] * 3), np.zeros((3, 0))])
    )


def _retyped(a: np.ndarray) -> list:
    """``a`` as other dtypes and layouts (the casts overflow on purpose: no warnings for that)."""
    with np.errstate(over="ignore", invalid="ignore"):
        return [a, a.astype(np.float32), a.astype(complex), np.nan_to_num(a).astype(np.int64), a.tolist(), a.T]


VEHICLE = dqmr.Vehicle.preset("neo11-tilted")
PATH = dqmr.Spiral()
PAPER = dqmr.Scenario.paper()
ENV = gym.PathFollowEnv("paper")


def _gym_step(action):
    ENV.reset(seed=0)
    return ENV.step(action)[:4]  # observation, reward, terminated, truncated


#: Every public call that takes arrays, with two generated arguments a and b.
CALLS = {
    "linearize": lambda a, b: dqmr.linearize(VEHICLE, a),
    "linearizing_input": lambda a, b: dqmr.linearizing_input(VEHICLE, a, b),
    "state_derivative": lambda a, b: dqmr.state_derivative(VEHICLE, a, b),
    "z_coordinates": lambda a, b: dqmr.z_coordinates(a),
    "state_from_pose": lambda a, b: dqmr.state_from_pose(a, b),
    "path_errors": lambda a, b: dqmr.path_errors(PATH, a, b, a),
    "settling_time": lambda a, b: dqmr.settling_time(a, b, 0.1),
    "window_stats": lambda a, b: dqmr.window_stats(a, b, 0.0, 1.0),
    "position": lambda a, b: PATH.position(a),
    "arc_length": lambda a, b: PATH.arc_length(a),
    "closest": lambda a, b: PATH.closest(a),
    "closest_global": lambda a, b: PATH.closest_global(a),
    "command": lambda a, b: PAPER.controller("regulation").command(0.0, a),
    "command_at": lambda a, b: PAPER.controller("recovery-optimal").command(a, b),
    "s_desired": lambda a, b: PAPER.s_desired(a),
    "hover_speeds": lambda a, b: VEHICLE.hover_speeds(a),
    "catch_up_bound": lambda a, b: PAPER.catch_up_bound(16.0, a, b),
    "spiral": lambda a, b: dqmr.Spiral(r=a, kappa=b).length,
    "segment": lambda a, b: dqmr.Segment(a, b, speed=1.0).length,
    "preset": lambda a, b: dqmr.Vehicle.preset("neo11-tilted", cant_deg=a, mass=b).hover_speeds(),
    "flight_metrics": lambda a, b: dqmr.flight_metrics(PAPER, a, b, b, None, None),
    "fly_many": lambda a, b: dqmr.fly_many(a, "tracking"),
    "from_px4": lambda a, b: evaluate.from_px4(a, b, a),
    "resample_attitude": lambda a, b: evaluate.resample_attitude(a, b, a),
    "gym_step": lambda a, b: _gym_step(a),
}


@pytest.mark.slow
@BUDGET
@given(st.sampled_from(sorted(CALLS)), _arrays(), _arrays())
def test_a_public_call_returns_finite_numbers_or_names_the_argument(name, a, b):
    try:
        out = CALLS[name](a, b)
    except Exception as err:  # noqa: BLE001 - the oracle judges every exception
        _clear(err)
        return
    _finite(out, name)


def test_the_oracle_rejects_what_it_should():
    # The checks themselves, on known bad outcomes: a non-finite number, an unclear error, an
    # exception of another kind.
    with pytest.raises(AssertionError):
        _finite({"a": [1.0, np.array([0.0, np.nan])]})
    with pytest.raises(AssertionError):
        _clear(ValueError("something went wrong"))
    with pytest.raises(AssertionError):
        _clear(KeyError("duration"))
    _clear(ValueError("duration = -1: expected a finite number > 0"))


#: What a controller of one's own may return, well or badly: speeds of any length, dtype and
#: layout, non-finite or huge numbers, dicts with wrong keys or values, anything else.
OUTPUTS = st.one_of(
    SCALARS,
    st.builds(
        np.full,
        st.integers(0, 9),
        st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from([0.0, 400.0, 1e200, -5.0]),
    ),
    st.builds(
        lambda dtype: (np.ones(6) * 400).astype(dtype), st.sampled_from([np.int64, np.float32, np.complex128, object, bool])
    ),
    st.just(np.full((6, 2), 400.0)[:, 0]),  # a strided view, not contiguous
    st.dictionaries(
        st.sampled_from(["speeds", "wrench", "mu", "thrust", 1]),
        SCALARS | st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=8),
        max_size=3,
    ),
    st.just("raise"),
)


@pytest.mark.slow
@settings(BUDGET, max_examples=max(EXAMPLES // 8, 1))
@given(OUTPUTS, st.sampled_from([0, 1, 50]), st.one_of(st.none(), st.none(), st.none(), st.text(max_size=8), SCALARS))
def test_a_controller_of_ones_own_that_misbehaves_stops_its_flight_with_the_reason(output, good_steps, name):
    # PD tracking, called from Python for the first steps, then whatever the draw returns: the
    # flight goes on, or stops with the reason and keeps its log; every number kept is finite.
    scenario = dqmr.Scenario(BASES["paper"])
    rust = scenario.controller("tracking")

    class Own:
        calls = 0

        def command(self, t, x):
            self.calls += 1
            if self.calls <= good_steps:
                return rust.command(t, x)["speeds"]
            if isinstance(output, str) and output == "raise":
                raise RuntimeError("the controller gave up")
            return output

    own = Own()
    if name is not None:
        own.name = name
    _judged(lambda: scenario.fly(own))
