"""Running a sweep: checked whole first, then flown in batches on local threads and processes or on Ray, written as each batch ends, stopped by Ctrl-C with what is in flight written."""

from __future__ import annotations

import contextlib
import importlib.util
import itertools
import json
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from pathlib import Path

from .. import _core, provenance
from ..scenario import Scenario
from .flying import _fly_native, _scenarios, _worker_init, fly_batch, fly_run
from .spec import Run, Sweep, _parse_path, own_controller
from .store import Results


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
        # No parameter sets the controllers (Sweep refuses one that does).
        spec = sweep.spec_of(group[0])
        spec["controllers"] = [r.controller for r in group]
        if refused(spec) is not None:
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
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers = {workers!r}: expected a whole number of at least 1 (or None: one per core)")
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
