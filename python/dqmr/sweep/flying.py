"""Flying a sweep's runs: one alone, or a batch of native ones in one call into the core."""

from __future__ import annotations

import os
import signal
import sys
import time

from .. import _core
from ..errors import InfeasibleError
from ..scenario import Scenario
from .spec import Run, _load, own_controller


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
    # The core's word for how it ended: ok, stalled, crashed, diverged or infeasible.
    status = "error" if flight["metrics"] is None else flight["status"]
    return {"status": status, "metrics": flight["metrics"], "error": flight["error"], "seconds": seconds}


def _failed(err: Exception, seconds: float = 0.0) -> dict:
    """A run that did not fly: "infeasible" where the vehicle cannot serve the request, else "error"."""
    status = "infeasible" if isinstance(err, InfeasibleError) else "error"
    return {"status": status, "metrics": None, "error": f"{type(err).__name__}: {err}", "seconds": seconds}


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
