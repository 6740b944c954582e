"""Array-likes in, float arrays out, with errors that name the argument."""

from __future__ import annotations

import numpy as np

from .errors import ScenarioError


def floats(field: str, x) -> np.ndarray:
    """``x`` as a C-contiguous float array (any array-like: lists, columns ``log[:, 0]``, ints);
    a ScenarioError (a ValueError) naming ``field`` if it holds something that is not a number."""
    if np.iscomplexobj(x):
        raise ScenarioError(f"{field}: expected real numbers, got complex ones")
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as err:
        text = repr(x)
        raise ScenarioError(f"{field} = {text[:60]}{'...' if len(text) > 60 else ''}: expected numbers ({err})") from None
    # np.ascontiguousarray would make a scalar 1-D.
    return a if a.flags.c_contiguous else np.ascontiguousarray(a)


def number(field: str, x, low: float = -np.inf) -> float:
    """``x`` as one finite float of at least ``low``; a ScenarioError naming ``field`` otherwise."""
    a = floats(field, x)
    if a.shape != () or not np.isfinite(a) or a < low:
        bound = "" if low == -np.inf else f" >= {low:g}"
        raise ScenarioError(f"{field} = {x!r}: expected a finite number{bound}")
    return float(a)
