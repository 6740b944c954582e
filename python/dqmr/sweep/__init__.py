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

from .execute import BATCH, RAY_BATCH, check, run
from .figures import summary_figures
from .flying import fly_batch, fly_run
from .spec import MAX_RUNS, MAX_VALUES, PLANT, Run, Sweep, own_controller, set_field
from .store import Results

__all__ = [
    "BATCH",
    "MAX_RUNS",
    "MAX_VALUES",
    "PLANT",
    "RAY_BATCH",
    "Results",
    "Run",
    "Sweep",
    "check",
    "fly_batch",
    "fly_run",
    "own_controller",
    "run",
    "set_field",
    "summary_figures",
]
