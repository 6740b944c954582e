"""The scenario file's format: its JSON Schema and the reference page made from it.

The core derives the schema from the types it reads a scenario into (``dqmr::schema``); this
module adds what only the file loader reads (``base``, ``replace``, a vehicle or path in its own
file, waypoints from CSV) and writes ``docs/scenario-reference.md``. ``dqmr schema`` prints the
JSON Schema, for editors (e.g. Taplo's ``#:schema`` comment, or VS Code's Even Better TOML).

```pycon
>>> s = scenario_schema()
>>> s["required"]
['vehicle', 'path']
>>> s["$defs"]["RatesSpec"]["properties"]["control_hz"]["default"]
500.0

```
"""

from __future__ import annotations

import copy
import functools
import json

from . import _core

#: What the loader (:func:`dqmr.scenario.load_spec`) reads besides the core's keys.
_LOADER_KEYS = {
    "base": {
        "type": "string",
        "description": "A bundled scenario's name or a TOML file next to this one: this file holds only what differs from it.",
    },
    "replace": {
        "type": "array",
        "items": {"type": "string"},
        "description": "Tables (dotted, e.g. `path.attitude`) taken whole from this file instead of merged into the base's.",
    },
}

_FILE = {"type": "string", "description": "A TOML file holding this table, relative to the scenario file."}


def scenario_schema() -> dict:
    """The JSON Schema (draft 2020-12) of a scenario file as :func:`dqmr.scenario.load_spec`
    reads it: the core's, plus ``base``, ``replace``, ``vehicle`` or ``path`` as a file name and
    ``path.waypoints`` as a CSV file name."""
    schema = json.loads(_core.scenario_schema())
    schema["title"] = "dqmr scenario"
    schema["properties"].update(copy.deepcopy(_LOADER_KEYS))
    for table in ("vehicle", "path"):
        prop = schema["properties"][table]
        schema["properties"][table] = {"description": prop.pop("description", ""), "oneOf": [prop, _FILE]}
    for alternative in schema["$defs"]["PathSpec"]["oneOf"]:
        if "waypoints" in alternative["properties"]:
            rows = alternative["properties"]["waypoints"]
            csv = {"type": "string", "description": "A CSV file of these rows (a header line is skipped)."}
            alternative["properties"]["waypoints"] = {"description": rows.pop("description", ""), "oneOf": [rows, csv]}
    return schema


def _resolve(schema: dict, node: dict) -> dict:
    ref = node.get("$ref")
    if ref is None:
        return node
    return {**schema["$defs"][ref.rsplit("/", 1)[1]], **{k: v for k, v in node.items() if k != "$ref"}}


def _type(schema: dict, node: dict) -> str:
    node = _resolve(schema, node)
    if "const" in node:
        return json.dumps(node["const"])
    if "enum" in node:
        return " or ".join(json.dumps(v) for v in node["enum"])
    for alternatives in ("oneOf", "anyOf"):
        if alternatives in node:
            return " or ".join(dict.fromkeys(_type(schema, n) for n in node[alternatives]))
    kind = node.get("type", "")
    if kind == "array":
        items = _type(schema, node.get("items", {}))
        n = node.get("minItems")
        count = f"{n} " if n is not None and n == node.get("maxItems") else ""
        return f"[{count}{items}]"
    if kind == "object":
        return "table"
    return {"number": "float", "integer": "int", "string": "string", "boolean": "bool"}.get(kind, kind or "any")


def _range(node: dict) -> str:
    bounds = []
    for key, sign in (("minimum", "≥"), ("exclusiveMinimum", ">"), ("maximum", "≤"), ("exclusiveMaximum", "<")):
        if key in node:
            bounds.append(f"{sign} {node[key]:g}")
    return ", ".join(bounds)


def _default(node: dict) -> str:
    if "default" not in node:
        return ""
    d = node["default"]
    return "`" + (json.dumps(d, ensure_ascii=False) if not isinstance(d, dict) else "table") + "`"


def _is_table(schema: dict, node: dict) -> bool:
    """Whether ``node`` is a table of keys (listed in a section of its own)."""
    target = _resolve(schema, node.get("oneOf", [node])[0])
    return target.get("type") == "object" or "oneOf" in target and "title" in target["oneOf"][0]


@functools.cache
def tables() -> dict:
    """The format's tables, nested: ``{"vehicle": {}, "path": {"attitude": {}}, "gains": {}, ...}``
    (a sweep adds one its base leaves to its defaults)."""
    schema = scenario_schema()

    def inner(node: dict) -> dict:
        target = _resolve(schema, node.get("oneOf", [node])[0])
        props = {k: v for alt in target.get("oneOf", [target]) for k, v in alt.get("properties", {}).items()}
        return {k: inner(v) for k, v in props.items() if _is_table(schema, v)}

    return inner(schema)


def _alternatives(schema: dict, node: dict) -> list[dict]:
    """``node`` resolved, or each of its alternatives (``oneOf``, ``anyOf``) resolved."""
    node = _resolve(schema, node)
    subs = node.get("oneOf") or node.get("anyOf")
    return [a for n in subs for a in _alternatives(schema, n)] if subs else [node]


def unit(parts: list[str | int]) -> str:
    """The unit of the scenario field at ``parts``, a field path split at its dots and indices
    (``["disturbances", 0, "duration"]``): ``"s"``; ``""`` where the field has none, is no field, or
    its alternatives (the kinds of a disturbance) give it different ones.

    ```pycon
    >>> unit(["disturbances", 0, "duration"]), unit(["disturbances", 0, "velocity", 1]), unit(["seed"])
    ('s', 'm/s', '')

    ```
    """
    return _unit(tuple(parts))


@functools.cache  # a figure asks for each axis; the schema is parsed once
def _unit(parts: tuple[str | int, ...]) -> str:
    schema = scenario_schema()
    nodes = [(schema, "")]
    for part in parts:
        step = []
        for node, _ in nodes:
            for n in _alternatives(schema, node):
                if isinstance(part, int) and "items" in n:
                    child, inherited = n["items"], n.get("unit", "")  # an entry of a vector has its unit
                elif isinstance(part, str) and part in n.get("properties", {}):
                    child, inherited = n["properties"][part], ""
                else:
                    continue
                step.append((child, child.get("unit") or _resolve(schema, child).get("unit") or inherited))
        nodes = step
    units = {u for _, u in nodes}
    return units.pop() if len(units) == 1 else ""


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _rows(schema: dict, table: dict, required: set[str]) -> list[str]:
    lines = ["| key | type | unit | default | range | meaning |", "|---|---|---|---|---|---|"]
    for key, node in table.get("properties", {}).items():
        target = _resolve(schema, node)
        if _is_table(schema, node):
            name = "path.attitude" if key == "attitude" else key
            lines.append(f"| `{key}` | {_cell(_type(schema, node))} | | | | [`[{name}]`](#{name.replace('.', '')}) |")
            continue
        meaning = node.get("description") or target.get("description", "")
        default = _default(node) or ("**required**" if key in required else "")
        unit = node.get("unit") or target.get("unit", "")
        lines.append(f"| `{key}` | {_cell(_type(schema, node))} | {unit} | {default} | {_range(target)} | {_cell(meaning)} |")
    return lines


def reference() -> str:
    """The reference page of the scenario format (docs/scenario-reference.md), from
    :func:`scenario_schema`: every key with its type, unit, default, range and meaning."""
    schema = scenario_schema()
    top = schema["properties"]
    out = [
        "# Scenario file reference",
        "",
        "<!-- Generated by `dqmr schema --markdown` from the schema the core validates against; "
        "tests/test_schema.py fails when this page and the schema disagree. -->",
        "",
        "A scenario is one TOML file. Only `[vehicle]` and `[path]` are required; every other key has the "
        "value of the paper's experiment (*Dual Quaternion Delay Compensating Maneuver Regulation for "
        "Fully Actuated UAVs*, sec. 5) as set in the bundled `paper` scenario. `dqmr schema` prints this as a "
        "JSON Schema for editors. The smallest scenario:",
        "",
        "```toml",
        "[vehicle]",
        'preset = "neo11-tilted"',
        "",
        "[path]",
        'shape = "circle"',
        "radius = 2.0",
        "zeta = 0.5",
        "duration = 25.0",
        "",
        "[[disturbances]]",
        'kind = "hold"',
        "start = 9.0",
        "duration = 3.0",
        "```",
        "",
        "Units: SI, angles in degrees where the key ends in `_deg`. The path parameter s is in seconds of "
        "nominal flight. The world frame has z up (gravity along −z); the body frame is fixed to the airframe "
        "at its centre of mass, z up when the vehicle is level.",
        "",
        "## Top level",
        "",
    ]
    out += [line for line in _rows(schema, schema, set(schema["required"]))]
    sections = [(name, node) for name, node in top.items() if "$ref" in node or "oneOf" in node]
    for name, node in sections:
        if name in ("vehicle", "path"):
            node = node["oneOf"][0]
        target = _resolve(schema, node)
        if name == "disturbances" or "items" in target:
            continue
        out += ["", f"## `[{name}]`", "", _cell(target.get("description", "")), ""]
        if "oneOf" in target:
            for alt in target["oneOf"]:
                out += [f'### `shape = "{alt["title"]}"`', "", _cell(alt.get("description", "")), ""]
                out += [r for r in _rows(schema, alt, set(alt.get("required", []))) if not r.startswith("| `shape`")]
                out.append("")
            inner = schema["$defs"]["AttitudeSpec"]
            out += ["### `[path.attitude]`", "", _cell(inner["description"]), ""] + _rows(schema, inner, set())
        else:
            out += _rows(schema, target, set(target.get("required", [])))
            for key, sub in target.get("properties", {}).items():
                sub_target = _resolve(schema, sub.get("items", sub))
                if sub_target.get("type") == "object" and "properties" in sub_target:
                    out += ["", f"### `[[{name}.{key}]]`", "", _cell(sub_target.get("description", "")), ""]
                    out += _rows(schema, sub_target, set(sub_target.get("required", [])))
    kinds = schema["$defs"]["Disturbance"]
    out += ["", "## `[[disturbances]]`", "", _cell(kinds["description"]) + " Each entry names its `kind`.", ""]
    for alt in kinds["oneOf"]:
        kind = alt["properties"]["kind"]["const"]
        out += [f'### `kind = "{kind}"`', "", _cell(alt.get("description", "")), ""]
        out += [r for r in _rows(schema, alt, set(alt.get("required", []))) if not r.startswith("| `kind`")]
        out.append("")
    out += ["## Controllers", "", "| name | what it is |", "|---|---|"]
    for alt in schema["$defs"]["ControllerKind"]["oneOf"]:
        out.append(f"| `{alt['const']}` | {_cell(alt.get('description', ''))} |")
    return "\n".join(out).rstrip() + "\n"


def sweep_reference() -> str:
    """The reference page of the sweep file (docs/sweep-reference.md), from
    :func:`dqmr.sweep.spec.schema`: every key with its type, default, range and meaning."""
    from .sweep.spec import schema as sweep_schema

    schema = sweep_schema()
    parameter = schema["$defs"]["Parameter"]
    out = [
        "# Sweep file reference",
        "",
        "<!-- Generated by `dqmr schema --sweep --markdown` from the schema of dqmr.sweep.spec; "
        "tests/test_schema.py fails when this page and the schema disagree. -->",
        "",
        "A sweep is one TOML file (docs/sweeps.md): a base scenario, the controllers, and the scenario fields "
        "to vary. `dqmr schema --sweep` prints this as a JSON Schema for editors; `dqmr sweep` checks the same "
        "and more (that the base and each path's tables exist, that a controller of one's own loads, that no "
        "value is given twice, at most 1,000,000 runs).",
        "",
        "## Top level",
        "",
        *_rows(schema, schema, set(schema["required"])),
    ]
    for name, node, required in [
        ("[[parameters]]", parameter, set(parameter["required"])),
        ("grid", parameter["properties"]["grid"], set(parameter["properties"]["grid"]["required"])),
        ("random", parameter["properties"]["random"], set(parameter["properties"]["random"]["required"])),
    ]:
        out += ["", f"## `{name}`", "", node["description"], "", *_rows(schema, node, required)]
    return "\n".join(out) + "\n"
