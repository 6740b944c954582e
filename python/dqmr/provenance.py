"""Where a number came from: dqmr's version and build, the resolved scenario, the seed, the plant.

Every flight (``Scenario.fly``), ``metrics.json`` and every sweep run carry it, so a result can
be traced to the code and the scenario that made it, and a sweep never serves a result of other
code or another scenario (its run keys hash the same fields).
"""

from __future__ import annotations

import hashlib
from functools import cache
from importlib import metadata
from pathlib import Path

from . import _core


@cache
def version() -> str:
    """dqmr's package version."""
    try:
        return metadata.version("dqmr")
    except metadata.PackageNotFoundError:
        return "unknown"


@cache
def build() -> str:
    """The first 12 hex digits of the SHA-1 of the compiled core: it changes with any change of
    the Rust code, which holds all the physics and control (the version alone does not change
    between releases)."""
    return hashlib.sha1(Path(_core.__file__).read_bytes()).hexdigest()[:12]


def of(spec: dict, backend: str = "native", integrator: str | None = None) -> dict:
    """The provenance of a flight of the scenario ``spec`` (base files merged) on ``backend``."""
    plant = {"backend": backend} if backend == "native" else {"backend": backend, "integrator": integrator}
    return {"dqmr": version(), "build": build(), "seed": spec.get("seed", 0), "plant": plant, "scenario": spec}
