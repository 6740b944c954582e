"""The scenario format: the JSON Schema against the core's validation (a second reader of the same
files), the reference page against the schema, defaults against the paper's scenario, and the
loader's composition (base, replace, files) against the merged result written out by hand."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import jsonschema
import numpy as np
import pytest

import dqmr
from dqmr import _core, schema
from dqmr.scenario import BUNDLED, load_spec

ROOT = Path(__file__).resolve().parents[1]
SCHEMA = schema.scenario_schema()
VALIDATOR = jsonschema.Draft202012Validator(SCHEMA)


def test_the_reference_page_is_the_schema():
    # docs/scenario-reference.md is generated; regenerate with `dqmr schema --markdown`.
    page = (ROOT / "docs" / "scenario-reference.md").read_text(encoding="utf-8")
    assert page == schema.reference(), (
        "docs/scenario-reference.md is stale: run `dqmr schema --markdown > docs/scenario-reference.md`"
    )


def test_the_schema_is_valid_json_schema_and_the_cli_prints_it():
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    out = subprocess.run([sys.executable, "-m", "dqmr", "schema"], capture_output=True, text=True, check=True).stdout
    import json

    assert json.loads(out) == SCHEMA


@pytest.mark.parametrize("name", BUNDLED)
def test_every_bundled_scenario_follows_the_schema(name):
    VALIDATOR.validate(load_spec(ROOT / "scenarios" / f"{name}.toml"))


def _leaves(node, defs, path=""):
    """(dotted key, schema) of every key with a default, through tables."""
    if "$ref" in node:
        node = {**defs[node["$ref"].rsplit("/", 1)[1]], **node}
    for key, sub in node.get("properties", {}).items():
        target = defs[sub["$ref"].rsplit("/", 1)[1]] if "$ref" in sub else sub
        if target.get("type") == "object" and "properties" in target:
            yield from _leaves(target, defs, f"{path}{key}.")
        elif "default" in sub:
            yield f"{path}{key}", sub["default"]


def test_every_default_the_schema_states_is_the_one_the_core_flies():
    # The smallest scenario, resolved by the core, against each default of the schema; with the
    # one table that is off unless written, [estimator], written empty so that its defaults show.
    smallest = {"vehicle": {"preset": "neo11-tilted"}, "path": {"shape": "circle", "radius": 2.0, "zeta": 0.5, "duration": 20.0}}
    assert "estimator" not in dqmr.Scenario(smallest).resolved
    resolved = dqmr.Scenario({**smallest, "estimator": {}}).resolved
    checked = 0
    for key, default in _leaves(SCHEMA, SCHEMA["$defs"]):
        value = resolved
        for part in key.split("."):
            value = value[part]
        assert value == default, key
        checked += 1
    assert checked >= 40
    # And they are the paper's scenario's, wherever that file sets a value the defaults cover.
    paper = dqmr.Scenario.paper().spec
    for table in ("timing", "rates", "gains", "regulation", "pid"):
        for key, value in paper[table].items():
            assert resolved[table][key] == value, f"{table}.{key}"
    # The paper's file flies the field's baseline beside the default controllers, which are the
    # paper's own and recovery-optimal.
    assert paper["controllers"] == [*resolved["controllers"], "mpcc"]


def test_the_default_duration_leaves_every_hold_and_ten_seconds_after_the_schedule():
    spec = {
        "vehicle": {"preset": "neo11-tilted"},
        "path": {"shape": "circle", "radius": 2.0, "zeta": 0.5, "duration": 20.0},
        "disturbances": [{"kind": "hold", "start": 9.0, "duration": 3.0}, {"kind": "hold", "start": 15.0, "duration": 2.0}],
    }
    s = dqmr.Scenario(spec)
    assert s.duration == pytest.approx(s.nominal_end_time + 5.0 + 10.0)
    # t0 = 5, and the 2 s ramps at constant σ'' up and down cost 1 s each: 5 + 1 + 20 + 1.
    assert s.nominal_end_time == pytest.approx(27.0)


@pytest.mark.parametrize(
    "change, field",
    [
        ({"rates": {"physics_hz": "fast"}}, "physics_hz"),
        ({"rates": {"physics_hz": 1000.0, "control": 500.0}}, "control"),
        ({"gains": {"kp": [1.0, 2.0]}}, "kp"),
        ({"path": {"shape": "circle", "radius": 2.0, "zeta": 0.5, "duration": 20.0, "r": 1.0}}, "r"),
        ({"path": {"shape": "circle", "zeta": 0.5, "duration": 20.0}}, "radius"),
        ({"disturbances": [{"kind": "hold", "start": 1.0}]}, "duration"),
        ({"disturbances": [{"kind": "breeze", "start": 1.0}]}, "breeze"),
        ({"vehicle": {"preset": "neo12"}}, "preset"),
        ({"controllers": ["tracking", "mpc"]}, "controllers"),
        ({"vehicle": {"preset": "neo11-tilted", "inertia": "rotor"}}, "inertia"),
        ({"colour": "red"}, "colour"),
    ],
)
def test_what_the_schema_refuses_the_core_refuses(change, field):
    spec = {"vehicle": {"preset": "neo11-tilted"}, "path": {"shape": "circle", "radius": 2.0, "zeta": 0.5, "duration": 20.0}}
    spec.update(change)
    assert list(VALIDATOR.iter_errors(spec)), change
    with pytest.raises(ValueError, match=field):
        dqmr.Scenario(spec)


def test_the_smallest_scenario_flies(tmp_path):
    f = tmp_path / "mine.toml"
    f.write_text(
        '[vehicle]\npreset = "neo11-tilted"\n[path]\nshape = "circle"\nradius = 2.0\nzeta = 0.5\nduration = 12.0\n'
        '[[disturbances]]\nkind = "hold"\nstart = 7.0\nduration = 2.0\n'
    )
    s = dqmr.Scenario.from_toml(f)
    flight = s.fly("regulation")
    assert flight["error"] is None
    assert flight["t"][-1] == pytest.approx(s.duration, abs=2e-3)
    assert flight["metrics"]["completion_time_s"] is not None


# Composition: a scenario on a base, with tables switched whole, a vehicle and a path in their
# own files, waypoints from CSV.


def test_a_vehicle_switched_from_a_preset_to_rotors_is_replaced_not_merged(tmp_path):
    rotors = dqmr.Vehicle.preset("neo11-tilted", cant_deg=20.0)
    rows = "".join(
        f'[[vehicle.rotors]]\nposition = {p.tolist()}\naxis = {a.tolist()}\nspin = "{"ccw" if s > 0 else "cw"}"\n'
        for p, a, s in zip(rotors.rotor_positions, rotors.rotor_axes, rotors.spins)
    )
    k_f, k_m, tau = (c[0] for c in rotors.rotor_constants)
    w_min, w_max = (c[0] for c in rotors.speed_limits)
    f = tmp_path / "rotors.toml"
    f.write_text(
        f'base = "paper"\n[vehicle]\nmass = {rotors.mass}\ninertia = {np.diag(rotors.inertia).tolist()}\nk_f = {k_f}\nk_m = {k_m}\n'
        f"w_min = {w_min}\nw_max = {w_max}\ntau_up = {tau}\ntau_down = {tau}\ndrag = {rotors.rotor_drag[0]}\n" + rows
    )
    s = dqmr.Scenario.from_toml(f)
    assert "preset" not in s.spec["vehicle"] and "cant_deg" not in s.spec["vehicle"]
    # The same airframe written out rotor by rotor: the same allocation matrix.
    np.testing.assert_allclose(
        s.vehicle.allocation_matrix(), dqmr.Scenario.paper().vehicle.allocation_matrix(), rtol=1e-12, atol=1e-15
    )


def test_another_preset_replaces_the_base_vehicle_and_replace_takes_a_table_whole(tmp_path):
    f = tmp_path / "neo.toml"
    f.write_text('base = "paper"\n[vehicle]\npreset = "neo11"\n')
    assert load_spec(f)["vehicle"] == {"preset": "neo11"}
    g = tmp_path / "level.toml"
    g.write_text('base = "paper"\nreplace = ["path.attitude"]\n[path.attitude]\nyaw_deg = 30.0\n')
    spec = load_spec(g)
    assert spec["path"]["attitude"] == {"yaw_deg": 30.0}
    assert spec["path"]["shape"] == "spiral"  # the rest of [path] still merges
    h = tmp_path / "merged.toml"
    h.write_text('base = "paper"\n[path.attitude]\nyaw_deg = 30.0\n')
    assert load_spec(h)["path"]["attitude"]["roll_amp_deg"] == 5.0


def test_replace_without_a_base_and_a_bad_replace_are_refused(tmp_path):
    f = tmp_path / "a.toml"
    f.write_text('replace = ["vehicle"]\n[vehicle]\npreset = "neo11"\n')
    with pytest.raises(ValueError, match="expected a base"):
        load_spec(f)
    f.write_text('base = "paper"\nreplace = "vehicle"\n')
    with pytest.raises(ValueError, match="replace = 'vehicle': expected a list"):
        load_spec(f)
    # A misspelt table replaces nothing, and would merge the base's table in: refused, naming
    # the tables the file does set.
    f.write_text('base = "paper"\nreplace = ["path.atitude"]\n[path.attitude]\nyaw_deg = 30.0\n')
    with pytest.raises(
        dqmr.ScenarioError, match=r"replace = 'path.atitude': expected a table this file sets.*\(it sets path, path.attitude\)"
    ):
        load_spec(f)


def test_a_vehicle_and_a_path_in_their_own_files(tmp_path):
    (tmp_path / "hex.toml").write_text('preset = "neo11-tilted"\ncant_deg = 25.0\n')
    (tmp_path / "loop.toml").write_text('[path]\nshape = "circle"\nradius = 1.5\nzeta = 0.4\nduration = 15.0\n')
    f = tmp_path / "s.toml"
    f.write_text('vehicle = "hex.toml"\npath = "loop.toml"\n')
    s = dqmr.Scenario.from_toml(f)
    inline = dqmr.Scenario(
        {
            "vehicle": {"preset": "neo11-tilted", "cant_deg": 25.0},
            "path": {"shape": "circle", "radius": 1.5, "zeta": 0.4, "duration": 15.0},
        }
    )
    np.testing.assert_array_equal(s.vehicle.allocation_matrix(), inline.vehicle.allocation_matrix())
    t = np.linspace(0.0, 15.0, 31)
    np.testing.assert_array_equal(s.path.position(t), inline.path.position(t))
    # An error about a key of the vehicle file points into that file.
    (tmp_path / "hex.toml").write_text('preset = "neo11-tilted"\nmass = -3.0\n')
    with pytest.raises(
        ValueError, match=r"hex.toml:2:1: vehicle.mass = -3: expected a finite number > 0 \(vehicle file of .*s.toml\)"
    ):
        dqmr.Scenario.from_toml(f)
    f.write_text('vehicle = "missing.toml"\npath = "loop.toml"\n')
    with pytest.raises(
        FileNotFoundError, match="vehicle = 'missing.toml': no such file \\(expected a \\[vehicle\\] table or a TOML file"
    ) as err:
        dqmr.Scenario.from_toml(f)
    assert err.value.filename == str(tmp_path / "missing.toml")


def test_waypoints_from_a_csv_file(tmp_path):
    rows = [[0.0, 0.0, 0.0, 1.0, 0.0], [2.0, 1.0, 0.5, 1.0, 10.0], [4.0, 2.0, 0.0, 1.2, 20.0], [6.0, 3.0, -0.5, 1.0, 30.0]]
    (tmp_path / "wp.csv").write_text("t,x,y,z,yaw_deg\n" + "".join(",".join(map(str, r)) + "\n" for r in rows))
    f = tmp_path / "s.toml"
    f.write_text(
        '[vehicle]\npreset = "neo11-tilted"\n[path]\nshape = "spline"\nwaypoints = "wp.csv"\n[path.attitude]\nyaw = "waypoints"\n'
    )
    from_csv = dqmr.Scenario.from_toml(f)
    inline = dqmr.Scenario(
        {"vehicle": {"preset": "neo11-tilted"}, "path": {"shape": "spline", "waypoints": rows, "attitude": {"yaw": "waypoints"}}}
    )
    s = np.linspace(0.0, 6.0, 25)
    np.testing.assert_array_equal(from_csv.path.position(s), inline.path.position(s))
    np.testing.assert_array_equal(from_csv.path.attitude(s), inline.path.attitude(s))
    (tmp_path / "wp.csv").write_text("t,x,y,z\n0,0,0,1\n1,1,x,1\n")
    with pytest.raises(ValueError, match="wp.csv:3: '1,1,x,1': expected numbers in the columns t, x, y, z"):
        dqmr.Scenario.from_toml(f)
    (tmp_path / "wp.csv").write_bytes("t,x,y,z\n0,0,0,1\n1,1,0,1 # près\n".encode("latin-1"))
    with pytest.raises(
        dqmr.ScenarioError, match=r"wp.csv: not UTF-8 text \(.*byte 0xe8 in position 28.*\): expected a CSV file of waypoints"
    ):
        dqmr.Scenario.from_toml(f)


def test_paper_rotors_flies_rotors_inertia_and_the_presets_a_rigid_body(tmp_path):
    paper, rotors = dqmr.Scenario.paper(), dqmr.Scenario.bundled("paper-rotors")
    np.testing.assert_allclose(np.diag(rotors.vehicle.inertia), [0.0609, 0.0688, 0.1489])
    j = np.linalg.eigvalsh(paper.vehicle.inertia)
    assert j[0] + j[1] >= j[2] * (1 - 1e-12)  # the triangle inequality of principal moments
    assert np.diag(paper.vehicle.inertia)[2] == pytest.approx(0.0609 + 0.0688)
    spec = copy.deepcopy(paper.spec)
    spec["vehicle"]["inertia"] = [0.0609, 0.0688, 0.0609 + 0.0688]
    np.testing.assert_array_equal(dqmr.Scenario(spec).vehicle.inertia, paper.vehicle.inertia)


def _bounded_fields(schema: dict) -> list[tuple[list[str], str, dict]]:
    """Every number or integer field of the schema with a bound: its path, type and bounds."""
    defs = schema["$defs"]

    def resolve(node):
        while "$ref" in node:
            node = defs[node["$ref"].split("/")[-1]]
        return node

    out = []

    def walk(node, path):
        for key, prop in resolve(node).get("properties", {}).items():
            p = resolve(prop)
            keys = ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum")
            bounds = {k: prop.get(k, p.get(k)) for k in keys if k in prop or k in p}
            if bounds and p.get("type") in ("number", "integer"):
                out.append(([*path, key], p["type"], bounds))
            if "properties" in p:
                walk(p, [*path, key])

    walk(schema, [])
    return out


#: Fields whose bound in the schema is the absolute one, with a tighter one that depends on
#: another field (the message says which): a flight of at least one control period, a control
#: rate that divides the physics rate.
CONTEXTUAL = {"duration": "at least one control period", "rates.control_hz": "a divisor of physics_hz"}


def test_every_bound_of_the_schema_is_the_loaders_from_both_sides():
    # At an inclusive bound, or just inside an exclusive one, the scenario loads; just outside,
    # it is refused naming the field. Every controller that reads a table is listed, so that
    # each table is validated.
    from dqmr.scenario import _merged

    fields = _bounded_fields(json.loads(_core.scenario_schema()))
    assert len(fields) > 40
    base = _merged(
        dqmr.Scenario.paper().spec,
        {"duration": 12.0, "controllers": ["tracking", "regulation", "recovery-optimal"], "disturbances": []},
        frozenset({"disturbances"}),
    )

    def outcome(path, value):
        over = value
        for key in reversed(path):
            over = {key: over}
        try:
            dqmr.Scenario(_merged(base, over))
            return "ok"
        except ValueError as err:
            return str(err)

    for path, kind, bounds in fields:
        name = ".".join(path)
        for bound, v in bounds.items():
            step = 1 if kind == "integer" else max(abs(v) * 1e-6, 1e-9)
            inside = {"minimum": v, "exclusiveMinimum": v + step, "maximum": v, "exclusiveMaximum": v - step}[bound]
            outside = {"minimum": v - step, "exclusiveMinimum": v, "maximum": v + step, "exclusiveMaximum": v}[bound]
            accepted, refused = outcome(path, inside), outcome(path, outside)
            if name in CONTEXTUAL and accepted != "ok":
                assert CONTEXTUAL[name] in accepted, (name, accepted)
            else:
                assert accepted == "ok" or name not in accepted, (name, bound, inside, accepted)
            # The loader's words (a vehicle's constant is named on the rotor it applies to,
            # vehicle.rotors[0].k_f), or serde's for a value outside the type (a negative seed).
            named = (f"{name} = ", f"in `{name}`", f"{path[0]}.rotors[0].{path[-1]} = ")
            assert refused != "ok" and any(n in refused for n in named), (name, bound, outside, refused)


SWEEPS = sorted((ROOT / "scenarios").glob("sweep_*.toml"))


def test_the_sweep_reference_page_is_the_sweep_schema_and_the_cli_prints_both():
    from dqmr.sweep.spec import schema as sweep_schema

    page = (ROOT / "docs" / "sweep-reference.md").read_text(encoding="utf-8")
    assert page == schema.sweep_reference(), (
        "docs/sweep-reference.md is stale: run `dqmr schema --sweep --markdown > docs/sweep-reference.md`"
    )
    jsonschema.Draft202012Validator.check_schema(sweep_schema())
    run = [sys.executable, "-m", "dqmr", "schema", "--sweep"]
    assert json.loads(subprocess.run(run, capture_output=True, text=True, check=True).stdout) == sweep_schema()
    assert subprocess.run([*run, "--markdown"], capture_output=True, text=True, check=True).stdout == page


@pytest.mark.parametrize("file", SWEEPS, ids=lambda f: f.name)
def test_every_bundled_sweep_follows_the_schema_and_its_comment_counts_its_flights(file):
    # Each bundled sweep says in its comment how many flights it is: its runs are that many.
    import re

    from dqmr import sweep
    from dqmr.scenario import read_toml
    from dqmr.sweep.spec import schema as sweep_schema

    jsonschema.Draft202012Validator(sweep_schema()).validate(read_toml(file))
    (said,) = re.findall(r"= ([\d,]+) flights", file.read_text())
    assert len(sweep.Sweep.from_toml(file).runs()) == int(said.replace(",", ""))
