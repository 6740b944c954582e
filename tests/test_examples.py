"""Every script in examples/ runs to the end, and one number each agrees with a source of its own.

Each script runs as a user would run it, ``python examples/NAME.py OUT``, from another folder,
and must exit 0. Then a number it prints or writes is checked against something it did not
compute itself:

- ``own_plant``: the final λ of the flight on its numpy plant against the same scenario flown
  by dqmr's native plant (``Scenario.fly``). The numpy plant is the native one's model written
  again (motors, RK4 at 1 kHz, rotor drag, the hold), so only rounding may differ: measured
  1e-15 m in λ over the whole 20 s. The tolerance, 1e-9 m, is far above rounding and far below any
  change of the model: without rotor drag the final λ moves by 6.9 mm, without the motor lag by
  1.3 mm, at 2 kHz physics instead of 1 kHz by 18 µm.
- ``own_scenario``: the printed λ max after release of ``recovery`` against the metrics of a
  flight of the same TOML through the Python API (the same deterministic core: equal to the 12
  digits printed), and against the distance from the flown position at that instant to 200 001
  points of the path, by numpy (measured: 1.6e-13 m apart; tolerance 1e-8 m, above the
  sampling's error bound (h/2)²/(2λ) = 2e-9 m for its largest spacing h = 67 µm at λ = 0.28 m).
- ``sweep``: ``sweep.csv`` has 2 controllers × 3 gains = 6 rows, all "ok", and the λ of
  (regulation, k_p = 8) equals a direct flight with that ``[gains]`` table set by hand (a round
  trip through processes, SQLite and CSV of an exact float; measured equal).
- ``mujoco``: the printed largest position difference against the same two flights flown here
  (equal to the 9 digits printed; measured 2.1 mm), under docs/mujoco.md's 1 cm; and without
  the mujoco package the script says so and exits 0.
"""

import csv
import importlib.util
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import dqmr

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCRIPTS = sorted(p.stem for p in EXAMPLES.glob("*.py"))


def run(name: str, out: Path, cwd: Path, prelude: str | None = None) -> str:
    """``python examples/NAME.py OUT`` from ``cwd``: its stdout; fails with its stderr unless it
    exits 0. ``prelude``: Python run first in the same process (the script then runs by runpy)."""
    script = EXAMPLES / f"{name}.py"
    if prelude is None:
        cmd = [sys.executable, str(script), str(out)]
    else:
        code = f"import runpy, sys\n{prelude}\nsys.argv = [{str(script)!r}, {str(out)!r}]\nrunpy.run_path(sys.argv[0], run_name='__main__')"
        cmd = [sys.executable, "-c", code]
    env = {**os.environ, "MPLBACKEND": "Agg"}
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, f"{name}.py exited {p.returncode}:\n{p.stderr}"
    return p.stdout


def number(pattern: str, text: str) -> float:
    m = re.search(pattern + r"\s*=\s*([-+0-9.eE]+)", text)
    assert m, f"no {pattern!r} in the output:\n{text}"
    return float(m.group(1))


#: Examples too long for the suite, with what they measured when last run by hand.
BY_HAND = {
    # 28 s: ES on a linear policy, mean λ 0.543 m (hover) -> 0.014 m in 200 iterations (seed 0).
    "train_es",
}


def test_every_example_is_checked():
    assert [s for s in SCRIPTS if s not in BY_HAND] == [
        "mujoco_compare",
        "own_plant",
        "own_scenario",
        "se3_controller",
        "sweep",
    ], "a new example needs its check here"


def test_own_plant_agrees_with_the_native_plant(tmp_path):
    out = run("own_plant", tmp_path / "out", tmp_path)
    printed = number("final lambda_m", out)
    spec = importlib.util.spec_from_file_location("own_plant", EXAMPLES / "own_plant.py")
    own_plant = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(own_plant)  # for its scenario only: the script's flight ran above
    native = own_plant.shortened_paper().fly("regulation")
    assert native["error"] is None
    assert len(native["t"]) == 10_000  # 20 s at 500 Hz: the script's loop logs the same rows
    assert printed == pytest.approx(native["lambda"][-1], abs=1e-9)
    assert 1e-3 < printed < 2e-2  # the rotor drag's steady offset, 7 mm: not a trivial zero


@pytest.mark.slow
def test_own_scenario_prints_the_apis_metrics(tmp_path):
    out_dir = tmp_path / "out"
    out = run("own_scenario", out_dir, tmp_path)
    printed = number("lambda_max_after_release_m recovery", out)
    s = dqmr.Scenario.from_toml(EXAMPLES / "lemniscate_gust.toml")
    f = s.fly("recovery")
    assert printed == pytest.approx(f["metrics"]["lambda_max_after_release_m"], rel=1e-11)
    # The same number from geometry alone: the distance at that instant to a dense path.
    after = np.flatnonzero(f["t"] >= f["metrics"]["release_time_s"])  # the gust's end, after the hold
    i = after[np.argmax(f["lambda"][after])]
    dense = s.path.position(np.linspace(0.0, s.path.duration, 200_001))
    assert printed == pytest.approx(np.linalg.norm(dense - f["position"][i], axis=1).min(), abs=1e-8)
    for stem in ("fig3_metrics", "fig2_paths"):
        for ext in ("png", "pdf"):
            assert (out_dir / f"{stem}.{ext}").stat().st_size > 1000


def test_sweep_rows_equal_direct_flights(tmp_path):
    out_dir = tmp_path / "out"
    out = run("sweep", out_dir, tmp_path)
    assert "6 runs" in out
    with (out_dir / "sweep.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6
    assert {r["status"] for r in rows} == {"ok"}
    assert sorted(float(r["gains.kp"]) for r in rows) == [2.0, 2.0, 4.0, 4.0, 8.0, 8.0]
    row = next(r for r in rows if r["controller"] == "regulation" and float(r["gains.kp"]) == 8.0)
    # The direct flight: the scenario of lemniscate_gust.toml with [gains] set here, not through the
    # sweep's field setting.
    spec = dqmr.Scenario.from_toml(EXAMPLES / "lemniscate_gust.toml").spec
    spec["gains"] = {"kp": 8.0, "kd": 4.0}
    direct = dqmr.Scenario(spec).fly("regulation")["metrics"]["lambda_max_after_release_m"]
    assert float(row["lambda_max_after_release_m"]) == pytest.approx(direct, rel=1e-12)
    # A second run into the same folder flies nothing again.
    assert "(0 flown now" in run("sweep", out_dir, tmp_path)


def test_mujoco_difference_is_the_flights(tmp_path):
    pytest.importorskip("mujoco", reason="MuJoCo (the mujoco extra) is not installed")
    out = run("mujoco_compare", tmp_path / "out", tmp_path)
    printed = number("max position difference", out)
    s = dqmr.Scenario.from_toml(EXAMPLES / "lemniscate_gust.toml")
    native, mj = s.fly("recovery"), s.fly("recovery", backend="mujoco")
    assert native["error"] is None and mj["error"] is None
    n = min(len(native["t"]), len(mj["t"]))
    direct = np.linalg.norm(native["position"][:n] - mj["position"][:n], axis=1).max()
    assert printed == pytest.approx(direct, rel=1e-8)
    assert 0 < printed < 0.01  # docs/mujoco.md: the two plants agree to 1 cm in position


def test_mujoco_example_without_mujoco_exits_0(tmp_path):
    # sys.modules["mujoco"] = None makes the package unimportable, as if it were not installed.
    out = run("mujoco_compare", tmp_path / "out", tmp_path, prelude="sys.modules['mujoco'] = None")
    assert "mujoco is not installed" in out


@pytest.mark.slow
def test_se3_controller_prints_its_flights_metrics_and_flies_like_pd_tracking(tmp_path, capsys):
    """``se3_controller``: the printed λ max after release of the numpy SE(3) law against the
    metrics recomputed by ``dqmr.flight_metrics`` from the arrays of the flight it printed
    (deterministic: equal to the 17 digits printed); then two physical checks. Before t0 the
    schedule stands at the path's start, where the vehicle starts at hover: the law's first wrench
    is exactly the weight, and it must hover on the path (measured λ 3e-15 m; bound 1e-6 m). After
    the release its position law is PD tracking's (the same k_p = k_d = 4 on the same schedule, the
    same acceleration feedforward; the two differ in the attitude loop and the allocation of a
    wrench instead of a μ), so its λ max after release must be tracking's to 5% (measured 0.401 m
    against 0.394 m, 1.9%), far from what regulation or recovery fly (0.018 m, 0.009 m). Its
    ``main`` runs here, in the test's process, so that the flight it prints is the one checked
    (a Python law flies 30 000 steps in about 6 s: once, not twice)."""
    spec = importlib.util.spec_from_file_location("se3_controller", EXAMPLES / "se3_controller.py")
    se3 = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(se3)
    flights = se3.main(tmp_path / "out")
    out = capsys.readouterr().out
    printed = number("lambda_max_after_release_m se3-geometric", out)
    assert number("us_per_step se3-geometric", out) > 0
    s = dqmr.Scenario.paper()
    f = flights["se3-geometric"]
    assert f["error"] is None and f["controller"] == "se3-geometric" and len(f["t"]) == 30_000
    m = dqmr.flight_metrics(s, f["t"], f["position"], f["velocity"], f["rotor_speeds"], f["saturated"])
    assert printed == pytest.approx(m["metrics"]["lambda_max_after_release_m"], abs=1e-12)
    # Hover before t0: the first wrench is the weight alone, and the vehicle stays on the path.
    weight = [0.0, 0.0, s.vehicle.mass * s.gravity, 0.0, 0.0, 0.0]
    np.testing.assert_allclose(se3.SE3(s).command(0.0, f["x"][0])["wrench"], weight, rtol=0, atol=1e-12)
    assert f["lambda"][f["t"] < s.t0].max() < 1e-6
    # After release: PD tracking's position law, so PD tracking's λ, to 5%.
    tracking = flights["tracking"]["metrics"]["lambda_max_after_release_m"]
    assert printed == pytest.approx(tracking, rel=0.05)
    for ext in ("png", "pdf"):
        assert (tmp_path / "out" / f"fig3_metrics.{ext}").stat().st_size > 1000
