"""The ``dqmr`` command: fly scenarios, reproduce the paper, inspect vehicles."""

from __future__ import annotations

import argparse
import collections
import json
import sys
from pathlib import Path

from . import provenance
from ._core import Vehicle
from .mujoco_backend import INTEGRATORS
from .vehicles import PRESETS, summary


def _vehicle(spec: str, cant_deg: float | None, **overrides) -> Vehicle:
    if spec in PRESETS:
        return Vehicle.preset(spec, **overrides, **({} if cant_deg is None else {"cant_deg": cant_deg}))
    if cant_deg is not None:
        raise ValueError("--cant-deg applies to presets only; put cant_deg in the vehicle file")
    return Vehicle.from_toml(spec)


def _progress(name: str, i: int, n: int, seconds: float | None) -> None:
    if seconds is None:
        print(f"[{i + 1}/{n}] flying {name} ...", end="", flush=True, file=sys.stderr)
    else:
        print(f" {seconds:.2f} s", file=sys.stderr)


def _scenario(source: str):
    from .scenario import Scenario

    return Scenario.load(source)


def _fly(scenario, args) -> int:
    from . import logs, report, viewers

    controllers = scenario.check(args.controllers, args.backend, args.integrator)
    if args.mcap is None and args.mcap_every != 1:
        raise ValueError(f"--mcap-every {args.mcap_every}: applies to --mcap FILE, which is not given")
    if args.mcap is not None:
        if args.mcap_every < 1:
            raise ValueError(f"--mcap-every {args.mcap_every}: expected a whole number of log rows >= 1")
        viewers.check(args.mcap_every)
    logs.every(args.log_rate, scenario.control_dt)  # refused before anything flies
    report.prepare(args.out)
    if scenario.mu_max is not None:
        print(f"{scenario.name}: μ_max = {scenario.mu_max:.4g}", file=sys.stderr)
    flights = scenario.run(controllers, progress=_progress, backend=args.backend, integrator=args.integrator)
    written = report.write(flights, scenario, args.out, args.format, args.log_rate, args.figure_size)
    if args.mcap is not None:
        mcap = viewers.write_mcap(flights, scenario, args.mcap, args.mcap_every)
        if mcap.resolve().parent == args.out.resolve():  # listed, so that the next run into --out replaces it
            written = [*written[:-1], mcap]
            written.append(report.write_manifest(args.out, written, scenario))
    print(report.table(flights))
    print(f"\nwrote {len(written)} files to {args.out}/ (listed in manifest.json)")
    if args.mcap is not None:
        print(f"wrote {args.mcap} (Foxglove, PlotJuggler: docs/viewers.md)")
    return 0 if all(f["error"] is None for f in flights.values()) else 1


def cmd_run(args) -> int:
    """Flies a scenario and writes its metrics, logs and figures."""
    return _fly(_scenario(args.scenario), args)


def cmd_paper(args) -> int:
    """The paper's experiment: the bundled ``paper`` scenario."""
    return _fly(_scenario("paper"), args)


def cmd_bound(args) -> int:
    """Prints the TOPP bound from the state at the last release of the schedule's own vehicle
    (held at the schedule's point where the hold began, at rest) and each flight's from its own,
    and draws the phase plane with one flight's own (recovery-optimal's where it flew)."""
    from . import plots, report

    scenario, out = _scenario(args.scenario), args.out
    if scenario.last_hold is None:
        raise ValueError(f'{scenario.name}: no hold, so no delay to recover from (add a [[disturbances]] kind = "hold")')
    controllers = scenario.check(args.controllers)
    report.prepare(out)
    start, release = scenario.last_hold
    nominal = scenario.hold_bound()
    margin = list(scenario.topp_margin)
    print(
        f"{scenario.name}: held at s = {scenario.s_desired(start):.3f} from {start:g} s to {release:g} s; rotor margin {margin}"
    )
    print(f"TOPP bound: on schedule {nominal['after']:.3f} s after release (t = {nominal['time']:.3f} s, s = {nominal['s']:.3f})")
    flights = scenario.run(controllers, progress=_progress)
    print(f"\n{'controller':16} {'bound from its state':>20} {'back on schedule':>17} {'ratio':>6}")
    rows = {}
    for name, f in flights.items():
        m = f["metrics"]
        back, bound = m["delta_recovery_time_s"], m["catch_up_bound_s"]
        ratio = back / bound if back is not None and bound else None
        rows[name] = {"catch_up_bound_s": bound, "delta_recovery_time_s": back, "ratio": ratio}
        print(
            f"{name:16} {'-' if bound is None else f'{bound:.3f} s':>20} {'never' if back is None else f'{back:.3f} s':>17} "
            f"{'-' if ratio is None else f'{ratio:.2f}':>6}"
        )
    summary = {
        "scenario": scenario.name,
        "hold_s": [start, release],
        "margin": margin,
        "bound_after_release_s": nominal["after"],
        "meeting_s": nominal["s"],
        "controllers": rows,
    }
    (out / "bound.json").write_text(json.dumps(summary, indent=2) + "\n")
    written = [out / "bound.json", *plots.save(plots.phase_plane(flights, scenario, size=args.figure_size), out, "phase_plane")]
    report.write_manifest(out, written, scenario)
    print(f"\nwrote {', '.join(p.name for p in written)} to {out}/ (listed in manifest.json)")
    return 0


def cmd_sweep(args) -> int:
    """Flies every combination of a sweep file, resumable, results in SQLite."""
    from . import sweep

    sw = sweep.Sweep.from_toml(args.sweep)
    results = sweep.run(sw, args.out, args.workers, ray_address=args.ray)
    rows = results.rows()
    failed = [r for r in rows if r["status"] != "ok"]
    kinds = collections.Counter(r["status"] for r in failed)
    sweep.summary_figures(sw, results, args.out)
    tables = "sweep.csv" + (" and sweep.parquet" if (args.out / "sweep.parquet").exists() else "")
    print(
        f"{len(rows)} runs in {args.out}/sweep.sqlite ({results.flown} flown now, {len(rows) - results.flown} "
        f"already there; {len(failed)} failed{': ' + ', '.join(f'{n} {k}' for k, n in sorted(kinds.items())) if failed else ''}), "
        f"tables in {args.out}/: {tables}"
    )
    for r in failed[:10]:
        print(f"  {r['status']}: {r['controller']} {r['params']}: {r['error']}")
    if len(failed) > 10:
        print(f"  ... and {len(failed) - 10} more failed runs: their status and error are in {args.out}/sweep.csv")
    return 0


def cmd_compare(args) -> int:
    """Flies a scenario on both plants and reports how far apart the flights are."""
    from . import compare, report

    scenario = _scenario(args.scenario)
    controllers = scenario.check(args.controllers, "mujoco", args.integrator)
    report.prepare(args.out)
    flights, diffs = compare.run(scenario, controllers, args.integrator, progress=_progress)
    written = compare.write(flights, diffs, scenario, args.out)
    report.write_manifest(args.out, written, scenario)
    print(compare.table(diffs))
    print(f"\nwrote {len(written)} files to {args.out}/ (listed in manifest.json)")
    return 0 if all(e is None for d in diffs.values() for e in d["errors"]) else 1


def cmd_bench(args) -> int:
    """Times the controllers and whole flights on this machine."""
    from . import bench

    scenario = _scenario(args.scenario)
    rows = bench.run(scenario, args.controllers, samples=args.samples)
    # The first controller asked for, else the usual one where the scenario flies it (a
    # quadrotor's flies neither), else its first.
    pick = lambda usual: (args.controllers or ([usual] if usual in scenario.controllers else scenario.controllers))[0]  # noqa: E731
    try:
        mj = bench.mujoco_steps(scenario, pick("recovery"), flights=min(args.samples, 3))
    except ValueError as err:  # a scenario MuJoCo cannot fly still gets its native figures
        mj = str(err)
    own = bench.python_controller_cost(scenario, pick("tracking"), flights=min(args.samples, 3))
    # RotorPy's example for 5 s at the default 15 samples, a third of a second per sample.
    rate = 1.0 / scenario.control_dt
    rotorpy = bench.rotorpy_real_time_factor(rate, seconds=5.0 * min(args.samples, 15) / 15)
    print(bench.table(rows, rate, mj, own, rotorpy))
    return 0


def cmd_render(args) -> int:
    """Writes an MP4 of a scenario's flights."""
    from . import render

    scenario = _scenario(args.scenario)
    render.check(args.layout)
    controllers = scenario.check(args.controllers, args.backend, args.integrator)
    flights = scenario.run(controllers, progress=_progress, backend=args.backend, integrator=args.integrator)
    frames = render.render(
        scenario,
        flights,
        args.out,
        fps=args.fps,
        size=tuple(args.size),
        duration=args.until,
        layout=args.layout,
        draft=args.draft,
        trail=args.trail,
        scale=args.scale,
    )
    print(f"wrote {args.out} ({frames} frames at {args.fps} fps)")
    return 0


def cmd_export_mjcf(args) -> int:
    """Writes a vehicle's MuJoCo model, or a scenario's."""
    from .mujoco_backend import mjcf

    if (args.spec is None) == (args.scenario is None):
        raise ValueError("export-mjcf: give a vehicle (preset or file) or --scenario, not both")
    if args.scenario is not None:
        s = _scenario(args.scenario)
        args.out.write_text(mjcf(s.vehicle, s.gravity, s.physics_dt, path=s.path))
    else:
        if args.inertia is not None and args.spec not in PRESETS:
            raise ValueError("--inertia applies to presets only; put inertia in the vehicle file")
        overrides = {"inertia": args.inertia} if args.inertia is not None else {}
        args.out.write_text(mjcf(_vehicle(args.spec, args.cant_deg, **overrides)))
    print(f"wrote {args.out}")
    return 0


def cmd_vehicle(args) -> int:
    """Prints a vehicle's actuation summary as JSON."""
    print(json.dumps(summary(_vehicle(args.spec, args.cant_deg)), indent=2))
    return 0


def cmd_evaluate(args) -> int:
    """Scores a flight log (PX4 ULog, CSV, Parquet) against a scenario with the paper's metrics."""
    from . import evaluate, report

    scenario = _scenario(args.scenario)
    result = evaluate.evaluate(args.log, scenario, args.start, args.controller, args.frame, args.origin)
    if args.log.resolve().parent == args.out.resolve():
        raise ValueError(
            f"--out {args.out}: holds the log being evaluated ({args.log.name}), which a run there replaces: choose another folder"
        )
    report.prepare(args.out)  # after reading: a log that cannot be read leaves --out as it was
    written = evaluate.write(result, scenario, args.out)
    print(evaluate.table(result))
    print(f"\nwrote {len(written)} files to {args.out}/ (listed in manifest.json)")
    return 0


def cmd_schema(args) -> int:
    """Prints the scenario format's JSON Schema, or its reference page; with --sweep, the sweep file's."""
    from . import schema
    from .sweep.spec import schema as sweep_schema

    if args.markdown:
        sys.stdout.write(schema.sweep_reference() if args.sweep else schema.reference())
    else:
        sys.stdout.write(
            json.dumps(sweep_schema() if args.sweep else schema.scenario_schema(), indent=2, ensure_ascii=False) + "\n"
        )
    return 0


def _log_rate(text: str) -> float | None:
    if text == "full":
        return None
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected rows a second (e.g. 100) or full") from None


def _figure_size(text: str):
    from .plots import parse_size

    try:
        return parse_size(text)
    except ValueError as err:
        raise argparse.ArgumentTypeError(str(err)) from None


def _figure_options(parser) -> None:
    parser.add_argument(
        "--figure-size",
        type=_figure_size,
        metavar="column|page|W,H",
        default=None,
        help="the figures one column (3.5 in) or a page (7.16 in) wide, or W,H inches (default: each figure's own size)",
    )


def _out_options(parser) -> None:
    from .logs import LOG_RATE_HZ

    _figure_options(parser)
    parser.add_argument(
        "--format",
        choices=["parquet", "csv"],
        default="parquet",
        help="the logs: one flights.parquet for all controllers (default), or one CSV per controller",
    )
    parser.add_argument(
        "--log-rate",
        type=_log_rate,
        metavar="HZ|full",
        default=LOG_RATE_HZ,
        help=f"log rows a second (default: {LOG_RATE_HZ:g}; 'full': every control step); metrics and figures always use the full-rate flight",
    )
    parser.add_argument(
        "--mcap",
        type=Path,
        metavar="FILE",
        default=None,
        help="also write the flights to one MCAP file for Foxglove and PlotJuggler (the viewers extra; docs/viewers.md)",
    )
    parser.add_argument(
        "--mcap-every",
        type=int,
        metavar="N",
        default=1,
        help="with --mcap, every N-th log row only (default: 1, all; 10 is ten times faster and smaller)",
    )


def _backend_options(parser, help_text: str) -> None:
    parser.add_argument("--backend", choices=["native", "mujoco"], default="native", help=help_text)
    parser.add_argument(
        "--integrator",
        choices=INTEGRATORS,
        default="RK4",
        help="MuJoCo's integrator with --backend mujoco (default: RK4, as native)",
    )


def parser() -> argparse.ArgumentParser:
    """The ``dqmr`` command line: every command and option (the docs' CLI reference is made of
    it)."""
    parser = argparse.ArgumentParser(prog="dqmr", description=__doc__)
    parser.add_argument("--version", action="version", version=f"dqmr {provenance.version()} (build {provenance.build()})")
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="fly a scenario file and write its metrics, logs and figures")
    run.add_argument("scenario", help="scenario file or bundled name (e.g. paper)")
    run.add_argument("--out", type=Path, required=True, help="output folder")
    run.add_argument("--controllers", nargs="+", help="fly only these (default: the scenario's list)")
    _backend_options(run, "the plant (default: native)")
    _out_options(run)
    paper = sub.add_parser("paper", help="reproduce the paper's experiment (the bundled scenario)")
    paper.add_argument("--out", type=Path, default=Path("out/paper"), help="output folder (default: out/paper)")
    paper.add_argument("--controllers", nargs="+", help="fly only these")
    _backend_options(paper, "the plant (default: native)")
    _out_options(paper)
    bd = sub.add_parser(
        "bound",
        help="the time-optimal catch-up bound after a scenario's last hold, and the phase plane with each controller's flight",
    )
    bd.add_argument("scenario", help="scenario file or bundled name")
    bd.add_argument("--out", type=Path, required=True, help="output folder (bound.json, phase_plane.png/pdf)")
    bd.add_argument("--controllers", nargs="+", help="fly these (default: the scenario's list)")
    _figure_options(bd)
    sw = sub.add_parser("sweep", help="fly every combination of a sweep file, resumable, results in SQLite")
    sw.add_argument("sweep", type=Path, help="sweep TOML file (every key: docs/sweep-reference.md, or dqmr schema --sweep)")
    sw.add_argument("--out", type=Path, required=True, help="output folder (sweep.sqlite, sweep.csv, figures)")
    sw.add_argument("--workers", type=int, default=None, help="threads, or processes for MuJoCo runs (default: one per core)")
    sw.add_argument(
        "--ray",
        metavar="ADDRESS",
        default=None,
        help="run on a Ray cluster at ADDRESS, or 'local' to start one here (needs the sweep extra)",
    )
    cmp_ = sub.add_parser(
        "compare", help="fly a scenario on both plants, native and MuJoCo, and report how far apart the flights are"
    )
    cmp_.add_argument("scenario", nargs="?", default="paper", help="scenario file or bundled name (default: paper)")
    cmp_.add_argument("--out", type=Path, required=True, help="output folder (compare.json, backends.png/pdf)")
    cmp_.add_argument("--controllers", nargs="+", help="compare only these")
    cmp_.add_argument("--integrator", choices=INTEGRATORS, default="RK4", help="MuJoCo's integrator (default: RK4)")
    bench = sub.add_parser("bench", help="time the controllers and whole flights on this machine")
    bench.add_argument("--scenario", default="paper", help="scenario file or bundled name (default: paper)")
    bench.add_argument("--controllers", nargs="+", help="time only these")
    bench.add_argument("--samples", type=int, default=15, help="timed samples per figure, medians taken (default: 15)")
    rd = sub.add_parser(
        "render", help="write an MP4 of a scenario's flights, overlaid or side by side (MuJoCo offscreen, MUJOCO_GL=egl)"
    )
    rd.add_argument("scenario", nargs="?", default="paper", help="scenario file or bundled name (default: paper)")
    rd.add_argument("--out", type=Path, required=True, help="the .mp4 to write")
    rd.add_argument("--controllers", nargs="+", help="render only these")
    _backend_options(rd, "which plant flies them")
    rd.add_argument("--fps", type=int, default=30)
    rd.add_argument("--size", type=int, nargs=2, default=[960, 540], metavar=("W", "H"), help="frame size in pixels")
    rd.add_argument("--until", type=float, default=None, help="render only the first UNTIL seconds")
    rd.add_argument(
        "--layout",
        choices=["overlay", "side-by-side"],
        default="overlay",
        help="all vehicles in one view, or one panel per controller (default: overlay)",
    )
    rd.add_argument("--draft", action="store_true", help="no shadows or multisampling: about 3 times faster with software GL")
    rd.add_argument(
        "--trail", type=float, default=5.0, help="seconds of flown path drawn behind each vehicle (default: 5; 0: none)"
    )
    rd.add_argument(
        "--scale", type=float, default=None, help="draw the vehicles this many times their size (default: as needed to be seen)"
    )
    mj = sub.add_parser("export-mjcf", help="write a vehicle's MuJoCo model (open it with python -m mujoco.viewer)")
    mj.add_argument("spec", nargs="?", default=None, help=f"a preset ({', '.join(PRESETS)}) or a vehicle TOML file")
    mj.add_argument(
        "--scenario",
        default=None,
        help="instead, a scenario file or bundled name: its vehicle, gravity and physics step, its path drawn, the vehicle at its start",
    )
    mj.add_argument("--out", type=Path, required=True, help="the .xml file to write")
    mj.add_argument("--cant-deg", type=float, default=None, help="cant angle for neo11-tilted")
    mj.add_argument("--inertia", type=float, nargs=3, default=None, help="principal moments, kg m² (MuJoCo needs A + B >= C)")
    veh = sub.add_parser("vehicle", help="print a vehicle's actuation summary as JSON")
    veh.add_argument("spec", help=f"a preset ({', '.join(PRESETS)}) or a vehicle TOML file")
    veh.add_argument("--cant-deg", type=float, default=None, help="cant angle for neo11-tilted")
    sc = sub.add_parser(
        "schema", help="print the scenario file's JSON Schema (for editors), or its reference page; --sweep: the sweep file's"
    )
    sc.add_argument("--markdown", action="store_true", help="the reference page (docs/scenario-reference.md) instead")
    sc.add_argument("--sweep", action="store_true", help="the sweep file's (docs/sweep-reference.md) instead")
    ev = sub.add_parser(
        "evaluate",
        help="score a flight log (PX4 .ulg, .csv, .parquet) against a scenario: λ, Δ and the rest (docs/flight-logs.md)",
    )
    ev.add_argument(
        "log", type=Path, help="the log: a PX4 ULog (.ulg), or a table (.csv, .parquet) such as dqmr's flights.parquet"
    )
    ev.add_argument("--scenario", required=True, help="the scenario flown: a file or a bundled name")
    ev.add_argument("--out", type=Path, required=True, help="output folder (metrics.json, figures)")
    ev.add_argument(
        "--start",
        type=float,
        default=None,
        help="log time (s) at which the scenario's clock is 0 (default: detected; 0 for dqmr's logs)",
    )
    ev.add_argument("--controller", default=None, help="the flight to score in a flights.parquet of several controllers")
    ev.add_argument(
        "--frame",
        choices=["enu", "ned"],
        default=None,
        help="a table's frames: enu (dqmr's, default) or ned (PX4's NED/FRD); a .ulg is ned",
    )
    ev.add_argument(
        "--origin",
        type=float,
        nargs=3,
        default=None,
        metavar=("X", "Y", "Z"),
        help="ENU metres added to the log's positions (a local frame whose origin is not the scenario's)",
    )
    parser.add_argument("--debug", action="store_true", help="on an error, show the Python traceback too")
    for name, command in sub.choices.items():
        command.set_defaults(func=globals()[f"cmd_{name.replace('-', '_')}"])
    return parser


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    from . import plots

    plots.headless()  # the commands write figure files: Agg, unless the caller chose a backend
    try:
        return args.func(args)
    except KeyboardInterrupt as err:
        if args.debug:
            raise
        print(f"dqmr: interrupted{f': {err}' if str(err) else ''}", file=sys.stderr)
        return 130  # the shell's code for a command stopped by SIGINT
    except Exception as err:  # one clear line for any failure; --debug for the traceback
        if args.debug:
            raise
        kind = "" if isinstance(err, (ValueError, OSError)) else f"{type(err).__name__}: "
        print(f"dqmr: error: {kind}{err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
