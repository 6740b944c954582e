"""The ``dqmr`` command."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ._core import Vehicle
from .vehicles import PRESETS, summary


def _vehicle(spec: str, cant_deg: float | None) -> Vehicle:
    if spec in PRESETS:
        return Vehicle.preset(spec, **({} if cant_deg is None else {"cant_deg": cant_deg}))
    if cant_deg is not None:
        raise ValueError("--cant-deg applies to presets only; put cant_deg in the vehicle file")
    return Vehicle.from_toml(spec)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dqmr", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="fly the demo (pose hold of the tilted hexarotor) and write its log and figure")
    demo.add_argument("--out", type=Path, default=Path("out/demo"), help="output folder (default: out/demo)")
    demo.add_argument("--duration", type=float, default=6.0, help="seconds of flight (default: 6)")
    veh = sub.add_parser("vehicle", help="print a vehicle's actuation summary as JSON")
    veh.add_argument("spec", help=f"a preset ({', '.join(PRESETS)}) or a vehicle TOML file")
    veh.add_argument("--cant-deg", type=float, default=None, help="cant angle for neo11-tilted")
    args = parser.parse_args(argv)

    try:
        if args.command == "demo":
            from . import demo as demo_mod

            result = demo_mod.run(args.out, args.duration)
            print(json.dumps(result, indent=2))
            print(f"wrote {result['csv']} and {result['figure']}")
            return 0 if result["error"] is None else 1
        if args.command == "vehicle":
            print(json.dumps(summary(_vehicle(args.spec, args.cant_deg)), indent=2))
            return 0
    except (ValueError, OSError) as err:
        print(f"dqmr: error: {err}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())
