"""Sweeps: results equal single runs, survive a kill, and record bad runs."""

import signal
import sqlite3
import subprocess
import sys
import time

import pytest

import dqmr
from dqmr import sweep


def short_base(tmp_path, duration=20.0):
    text = open(sweep.__file__.replace("sweep.py", "scenarios/paper.toml")).read()
    text = text.replace("duration = 60.0\n", f"duration = {duration}\n")
    (tmp_path / "base.toml").write_text(text)
    return tmp_path / "base.toml"


def write_sweep(tmp_path, body):
    short_base(tmp_path)
    f = tmp_path / "sweep.toml"
    f.write_text('base = "base.toml"\n' + body)
    return f


def test_sweep_equals_the_same_runs_one_by_one(tmp_path):
    f = write_sweep(tmp_path, 'controllers = ["regulation", "recovery"]\n'
                              '[[parameters]]\npath = "disturbances[0].duration"\nvalues = [3.0, 5.0]\n')
    sw = sweep.Sweep.from_toml(f)
    results = sweep.run(sw, tmp_path / "out", workers=2, progress=False)
    rows = results.rows()
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows)
    for r in rows:
        single = dqmr.Scenario(sw.spec_of(sweep.Run(r["key"], r["params"], r["controller"]))).fly(r["controller"])
        assert r["metrics"] == single["metrics"]
    by = {(r["controller"], r["params"]["disturbances[0].duration"]): r["metrics"] for r in rows}
    # A longer hold leaves regulation further behind at the same time.
    assert by[("regulation", 5.0)]["delta_max_m"] > by[("regulation", 3.0)]["delta_max_m"]
    assert (tmp_path / "out" / "sweep.csv").read_text().count("\n") == 5


def test_a_sweep_can_fly_both_plants(tmp_path):
    # backend as a parameter: each run on native and on MuJoCo, equal to the flights flown one by
    # one on each; and a whole sweep on MuJoCo keys its runs apart from the native ones.
    pytest.importorskip("mujoco", reason="MuJoCo (the mujoco extra) is not installed")
    f = tmp_path / "sweep.toml"
    f.write_text('base = "paper-mujoco"\ncontrollers = ["regulation"]\n'
                 '[[parameters]]\npath = "duration"\nvalues = [20.0]\n'
                 '[[parameters]]\npath = "backend"\nvalues = ["native", "mujoco"]\n')
    sw = sweep.Sweep.from_toml(f)
    rows = sweep.run(sw, tmp_path / "out", workers=2, progress=False).rows()
    by = {r["params"]["backend"]: r["metrics"] for r in rows}
    assert sorted(by) == ["mujoco", "native"]
    spec = sw.spec_of(sweep.Run("", rows[0]["params"], "regulation"))
    assert "backend" not in spec
    for backend, metrics in by.items():
        assert metrics == dqmr.Scenario(spec).fly("regulation", backend)["metrics"]
    assert by["mujoco"]["delta_max_m"] == pytest.approx(by["native"]["delta_max_m"], abs=0.02)
    f.write_text('base = "paper-mujoco"\nbackend = "mujoco"\ncontrollers = ["regulation"]\n')
    native = sweep.Sweep.from_dict({"base": "paper-mujoco", "controllers": ["regulation"]})
    assert sweep.Sweep.from_toml(f).runs()[0].key != native.runs()[0].key


def test_killed_sweep_resumes_without_loss_or_duplicates(tmp_path):
    f = write_sweep(tmp_path, 'controllers = ["tracking"]\n[[parameters]]\npath = "gains.kp"\n'
                              'grid = { start = 2.0, stop = 6.0, num = 8 }\n')
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "dqmr.cli", "sweep", str(f), "--out", str(out), "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    db = out / "sweep.sqlite"
    deadline = time.time() + 120
    while time.time() < deadline:
        if db.exists() and sqlite3.connect(db).execute("SELECT COUNT(*) FROM runs").fetchone()[0] >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    partial = sqlite3.connect(db).execute("SELECT COUNT(*) FROM runs").fetchone()[0]
    assert 2 <= partial < 8
    subprocess.run(cmd, check=True, capture_output=True)
    keys = [k for (k,) in sqlite3.connect(db).execute("SELECT key FROM runs")]
    assert len(keys) == 8 and len(set(keys)) == 8
    assert {r.key for r in sweep.Sweep.from_toml(f).runs()} == set(keys)


def test_a_bad_value_fails_its_run_only(tmp_path):
    f = write_sweep(tmp_path, 'controllers = ["tracking"]\n[[parameters]]\npath = "gains.kd"\nvalues = [4.0, -1.0]\n')
    rows = sweep.run(sweep.Sweep.from_toml(f), tmp_path / "out", workers=1, progress=False).rows()
    status = {r["params"]["gains.kd"]: (r["status"], r["error"]) for r in rows}
    assert status[4.0] == ("ok", None)
    assert status[-1.0][0] == "error" and "gains.kd[0] = -1" in status[-1.0][1]


@pytest.mark.parametrize(
    "body, message",
    [
        ('[[parameters]]\npath = "vehicle.wings.span"\nvalues = [1.0]\n', "no 'wings'"),
        ('[[parameters]]\npath = "gains.kp"\nvalues = []\n', "empty list"),
        ('[[parameters]]\npath = "gains..kp"\nvalues = [1.0]\n', "field path"),
        ('[[parameters]]\npath = "disturbances[3].start"\nvalues = [1.0]\n', "no 3"),
        ('[[parameters]]\npath = "gains.kp"\nvalues = [1.0]\ngrid = { start = 1, stop = 2, num = 2 }\n', "exactly one"),
        ('colour = "red"\n', "unknown field"),
        ('backend = "gazebo"\n', "sweep.backend = 'gazebo'"),
    ],
)
def test_bad_sweeps(tmp_path, body, message):
    with pytest.raises(ValueError, match=message):
        sweep.Sweep.from_toml(write_sweep(tmp_path, body))


def test_parquet_export_matches_the_database(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet", reason="pyarrow (the sweep extra) is not installed")
    f = write_sweep(tmp_path, 'controllers = ["tracking"]\n[[parameters]]\npath = "gains.kp"\nvalues = [3.0, 5.0]\n')
    results = sweep.run(sweep.Sweep.from_toml(f), tmp_path / "out", workers=2, progress=False)
    table = pq.read_table(tmp_path / "out" / "sweep.parquet").to_pylist()
    by_key = {r["key"]: r for r in results.rows()}
    assert len(table) == 2
    for row in table:
        assert row["gains.kp"] == by_key[row["key"]]["params"]["gains.kp"]
        assert row["delta_max_m"] == by_key[row["key"]]["metrics"]["delta_max_m"]


def test_ray_gives_the_same_results_as_local_processes(tmp_path):
    pytest.importorskip("ray", reason="Ray (the sweep extra) is not installed")
    f = write_sweep(tmp_path, 'controllers = ["regulation", "recovery"]\nseed = 3\n[[parameters]]\n'
                              'path = "disturbances[0].start"\nrandom = { low = 7.0, high = 11.0, count = 2 }\n')
    sw = sweep.Sweep.from_toml(f)
    local = {r["key"]: r["metrics"] for r in sweep.run(sw, tmp_path / "local", workers=2, progress=False).rows()}
    on_ray = {r["key"]: r["metrics"] for r in sweep.run(sw, tmp_path / "ray", workers=2, progress=False, ray_address="local").rows()}
    assert len(local) == 4 and local == on_ray
