"""A log's clock aligned with the scenario's: where the flight starts on the schedule, and when that is suspect."""

from __future__ import annotations

import numpy as np

from .._arrays import floats

#: Coarse scan step of :func:`detect_start`, s: well inside the basin of the right offset (the
#: schedule starts from rest, so the distance grows slowly with a wrong offset).
SCAN_STEP = 0.05
#: About this many samples of the alignment window in the coarse scan (every k-th sample).
SCAN_SAMPLES = 1000


def alignment_window(scenario) -> tuple[float, float]:
    """The part of the scenario's clock the alignment compares: from 0 to the first hold that
    starts after the motion does (a hold delays the flight on purpose, and what follows it is
    the delay the metrics measure), or to the end without one."""
    holds = [a for a, _ in scenario.hold_windows if a > scenario.t0]
    return 0.0, min(holds) if holds else scenario.duration


def alignment_rms(scenario, t, positions, start: float, window: tuple[float, float] | None = None) -> float:
    """RMS distance between ``positions`` at log times ``t`` and the schedule's positions
    α(σ(t − start)) over the log's samples in the :func:`alignment_window` (inf if none)."""
    lo, hi = alignment_window(scenario) if window is None else window
    i, j = np.searchsorted(t, start + lo), np.searchsorted(t, start + hi, side="right")
    if j <= i:
        return float("inf")
    d = positions[i:j] - scenario.path.position(scenario.s_desired(t[i:j] - start))
    return float(np.sqrt(np.mean(np.einsum("ij,ij->i", d, d))))


def admissible_starts(scenario, t) -> tuple[float, float]:
    """The starts :func:`detect_start` searches: those that put the scheduled start of motion
    (``t0``) inside the log, and the alignment window's end too where the log is long enough."""
    hi_w = alignment_window(scenario)[1]
    low, high = t[0] - scenario.t0, t[-1] - hi_w
    if high < low:  # a log shorter than the window: the start of motion inside it is enough
        high = t[-1] - scenario.t0
    return low, high


def detect_start(scenario, t, positions) -> tuple[float, float]:
    """The log time at which the scenario's clock is 0, and the :func:`alignment_rms` there: the
    offset minimizing it, by a scan every :data:`SCAN_STEP` over the offsets that put the
    scheduled start of motion (``t0``) inside the log and the alignment window's end too where
    the log is long enough, then a golden-section search within a scan step of the best."""
    t = floats("t", t)
    p = np.atleast_2d(floats("positions", positions))
    lo_w, hi_w = window = alignment_window(scenario)
    low, high = admissible_starts(scenario, t)
    if high < low:
        raise ValueError(
            f"the log spans {t[-1] - t[0]:.3f} s and holds no moment the scheduled motion could begin at "
            f"(t0 = {scenario.t0:g} s on the scenario's clock): give the start"
        )
    step = max(SCAN_STEP, (high - low) / 20_000)
    offsets = np.arange(low, high + step / 2, step)
    rate = (len(t) - 1) / max(t[-1] - t[0], 1e-9)
    k = max(1, int(rate * (hi_w - lo_w) / SCAN_SAMPLES))
    coarse = [alignment_rms(scenario, t[::k], p[::k], o, window) for o in offsets]
    best = float(offsets[int(np.argmin(coarse))])
    cost = lambda o: alignment_rms(scenario, t, p, o, window)  # noqa: E731
    a, b = max(low, best - step), min(high, best + step)
    g = (np.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = b - g * (b - a), a + g * (b - a)
    f1, f2 = cost(x1), cost(x2)
    while b - a > 1e-6:
        if f1 < f2:
            b, x2, f2 = x2, x1, f1
            x1 = b - g * (b - a)
            f1 = cost(x1)
        else:
            a, x1, f1 = x1, x2, f2
            x2 = a + g * (b - a)
            f2 = cost(x2)
    start = 0.5 * (a + b)
    return start, cost(start)


# --- the evaluation ------------------------------------------------------------------------------

#: Above this RMS distance from its schedule over the alignment window, a log is suspect (a real
#: vehicle fits its schedule to centimetres; a wrong scenario, origin or frame to metres).
SUSPECT_FIT_M = 0.1
#: Below this share of the scenario's clock covered by the log, the metrics are of a part.
SUSPECT_COVER = 0.9


def _warnings(scenario, t, start: float, detected: bool, fit: float, tau) -> list[str]:
    """What makes the numbers doubtful: a detected start pressed against the edge of those the
    log admits (a log that began after the motion did, or in another frame), a poor fit to the
    schedule, a log covering only part of the scenario."""
    out = []
    low, high = admissible_starts(scenario, t)
    if detected and min(start - low, high - start) < SCAN_STEP:
        out.append(
            f"the detected start {start:.3f} s is at the edge of the starts the log admits ({low:.3f} to {high:.3f} s): "
            "the log may begin after the scheduled motion did, or be in another frame; give --start"
        )
    if fit > SUSPECT_FIT_M:
        out.append(
            f"the log is {fit:.3f} m RMS from its schedule over the alignment window (over {SUSPECT_FIT_M} m): "
            "check the scenario, --origin, --frame and the start"
        )
    if tau[-1] - tau[0] < SUSPECT_COVER * scenario.duration:
        out.append(f"the log covers {tau[0]:.2f} to {tau[-1]:.2f} s of the scenario's 0 to {scenario.duration:g} s")
    return out
