"""dqmr's exceptions, all ``ValueError`` (so that ``except ValueError`` still catches them):

- :class:`DqmrError`: the base of the three below.
- :class:`ScenarioError`: a bad scenario, vehicle, path or argument value; the message names
  the field, the value and what was expected (``gains.kd[0] = -1: expected a finite number >= 0``).
- :class:`InfeasibleError`: a valid request the vehicle cannot serve: it is not fully actuated,
  cannot hover or produce the wrench, no TOPP profile exists, the attitude is at the feedback
  linearization's singularity.
- :class:`DivergedError`: a computation that left the finite numbers (a controller's step). A
  flight that diverges or crashes raises nothing: it stops with the reason in its ``error``.

A file that is not there is a ``FileNotFoundError`` (an ``OSError``) naming it; one that cannot
be read, ``PermissionError``. The classes are declared in the compiled core (crates/dqmr-py,
``errors.rs``, with the one mapping of the core's errors to them).

```pycon
>>> import dqmr
>>> try:
...     dqmr.Vehicle.preset("neo11", mass=-1.0)
... except dqmr.ScenarioError as err:
...     print(err)
vehicle.mass = -1: expected a finite number > 0

```
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

from ._core import DivergedError, DqmrError, InfeasibleError, ScenarioError

__all__ = ["DivergedError", "DqmrError", "InfeasibleError", "ScenarioError", "file_argument", "no_such_file"]


def no_such_file(file: str | Path, message: str) -> FileNotFoundError:
    """The ``FileNotFoundError`` of ``file`` (its ``filename``, errno ENOENT), as ``open`` raises
    it but with ``message`` saying what the file was for: ``[Errno 2] message: 'file'``."""
    return FileNotFoundError(errno.ENOENT, message, str(file))


def file_argument(name: str, value, what: str) -> Path:
    """``value`` as a :class:`~pathlib.Path`, or the :class:`ScenarioError` naming the argument
    ``name`` where it is not a path (a str or an ``os.PathLike``): ``what`` says what file."""
    if not isinstance(value, (str, os.PathLike)):
        raise ScenarioError(f"{name} = {value!r}: expected the path of {what} (a str or a pathlib.Path)")
    return Path(value)
