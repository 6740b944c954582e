"""Sweeps: results equal single runs, survive a kill, never serve a stale result, refuse bad files."""

import concurrent.futures
import copy
import os
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import dqmr
from dqmr import sweep
from dqmr.sweep import execute


def short_base(tmp_path, duration=20.0):
    text = (Path(dqmr.__file__).parent / "scenarios" / "paper.toml").read_text()
    text = text.replace("duration = 60.0\n", f"duration = {duration}\n")
    (tmp_path / "base.toml").write_text(text)
    return tmp_path / "base.toml"


def write_sweep(tmp_path, body):
    short_base(tmp_path)
    f = tmp_path / "sweep.toml"
    f.write_text('base = "base.toml"\n' + body)
    return f


def test_sweep_equals_the_same_runs_one_by_one(tmp_path):
    f = write_sweep(
        tmp_path,
        'controllers = ["regulation", "recovery"]\n[[parameters]]\npath = "disturbances[0].duration"\nvalues = [3.0, 5.0]\n',
    )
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


def test_runs_that_may_share_their_start_fly_in_one_batch(tmp_path):
    # Hold lengths vary first in the file's order, but runs of one controller and seed (the
    # core flies their common start once) go side by side, each such family in one batch.
    f = write_sweep(
        tmp_path,
        'controllers = ["tracking", "regulation"]\n[[parameters]]\npath = "disturbances[0].duration"\nvalues = [1.0, 2.0, 3.0]\n'
        '[[parameters]]\npath = "seed"\nvalues = [0, 1, 2, 3]\n',
    )
    sw = sweep.Sweep.from_toml(f)
    native, others = execute._by_plant(sw, sw.runs())
    assert others == [] and sorted(r.key for r in native) == sorted(r.key for r in sw.runs())
    for size, spread in ((7, 1), (2, 2)):
        batches = execute._batches(native, size)
        assert sorted(r.key for b in batches for r in b) == sorted(r.key for r in native)
        assert max(map(len, batches)) <= size
        where: dict[tuple, set] = {}
        for i, b in enumerate(batches):
            for r in b:
                where.setdefault((r.controller, r.params["seed"]), set()).add(i)
        # 8 families of 3: whole in batches of 7, in two batches of at most 2.
        assert len(where) == 8 and all(len(v) == spread for v in where.values()), where


def test_a_sweep_can_fly_both_plants(tmp_path):
    # backend as a parameter: each run on native and on MuJoCo, equal to the flights flown one by
    # one on each; and a whole sweep on MuJoCo keys its runs apart from the native ones.
    pytest.importorskip("mujoco", reason="MuJoCo (the mujoco extra) is not installed")
    f = tmp_path / "sweep.toml"
    f.write_text(
        'base = "paper"\ncontrollers = ["regulation"]\n'
        '[[parameters]]\npath = "duration"\nvalues = [20.0]\n'
        '[[parameters]]\npath = "backend"\nvalues = ["native", "mujoco"]\n'
    )
    sw = sweep.Sweep.from_toml(f)
    rows = sweep.run(sw, tmp_path / "out", workers=2, progress=False).rows()
    by = {r["params"]["backend"]: r["metrics"] for r in rows}
    assert sorted(by) == ["mujoco", "native"]
    spec = sw.spec_of(sweep.Run("", rows[0]["params"], "regulation"))
    assert "backend" not in spec
    for backend, metrics in by.items():
        assert metrics == dqmr.Scenario(spec).fly("regulation", backend)["metrics"]
    assert by["mujoco"]["delta_max_m"] == pytest.approx(by["native"]["delta_max_m"], abs=0.02)
    f.write_text('base = "paper"\nbackend = "mujoco"\ncontrollers = ["regulation"]\n')
    native = sweep.Sweep.from_dict({"base": "paper", "controllers": ["regulation"]})
    assert sweep.Sweep.from_toml(f).runs()[0].key != native.runs()[0].key


def _processes_mentioning(text: str) -> list[int]:
    """PIDs of live processes whose command line contains ``text`` (Linux /proc)."""
    out = []
    for d in Path("/proc").glob("[0-9]*"):
        try:
            if text in (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace"):
                out.append(int(d.name))
        except OSError:
            pass
    return out


@pytest.mark.slow
def test_killed_sweep_resumes_without_loss_or_reflying(tmp_path):
    f = write_sweep(
        tmp_path, 'controllers = ["tracking"]\n[[parameters]]\npath = "gains.kp"\ngrid = { start = 2.0, stop = 6.0, num = 8 }\n'
    )
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "dqmr.cli", "sweep", str(f), "--out", str(out), "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    db = out / "sweep.sqlite"
    deadline = time.time() + 120
    try:
        while time.time() < deadline:
            if db.exists() and sqlite3.connect(db).execute("SELECT COUNT(*) FROM runs").fetchone()[0] >= 2:
                break
            time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    # Its pool worker dies with it (the worker's command line names the sweep file too).
    deadline = time.time() + 10
    while _processes_mentioning(str(f)) and time.time() < deadline:
        time.sleep(0.1)
    left = _processes_mentioning(str(f))
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    assert not left, "a worker outlived its killed sweep"
    before = dict(sqlite3.connect(db).execute("SELECT key, seconds FROM runs").fetchall())
    assert 2 <= len(before) < 8
    done = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    after = dict(sqlite3.connect(db).execute("SELECT key, seconds FROM runs").fetchall())
    assert len(after) == 8 and set(after) == {r.key for r in sweep.Sweep.from_toml(f).runs()}
    # A finished run is not flown again: its row, with the time its flight took, is the one
    # written before the kill (a second flight would have written its own time).
    assert all(after[k] == v for k, v in before.items())
    assert f"{8 - len(before)} flown now, {len(before)} already there" in done


@pytest.fixture
def terminal_sigint():
    """SIGINT handled as in a terminal: a shell without job control starts its background commands
    (a CI runner's, say) with SIGINT ignored, and Python then installs no handler of its own. A
    handler here also resets the signal to its default in the commands this test starts."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_an_interrupt_keeps_the_batches_in_flight(tmp_path, monkeypatch, capsys, terminal_sigint):
    # Ctrl-C while waiting for the oldest of the two batches in flight: both finish anyway (the
    # core's flights cannot be stopped), so both are written, and nothing more starts.
    f = write_sweep(
        tmp_path, 'controllers = ["tracking"]\n[[parameters]]\npath = "gains.kp"\ngrid = { start = 2.0, stop = 6.0, num = 8 }\n'
    )
    out = tmp_path / "out"
    wait = concurrent.futures.Future.result
    calls = []

    def interrupted_once(self, timeout=None):
        calls.append(self)
        if len(calls) == 1:
            os.kill(os.getpid(), signal.SIGINT)
        return wait(self, timeout)

    monkeypatch.setattr(concurrent.futures.Future, "result", interrupted_once)
    with pytest.raises(KeyboardInterrupt, match="4 of 8 runs flown and written"):
        sweep.run(sweep.Sweep.from_toml(f), out, workers=1, progress=False)
    monkeypatch.undo()
    assert "interrupted: writing the runs in flight first" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    # One thread, eight runs: batches of two, the interrupt at the third (two in flight).
    rows = sqlite3.connect(out / "sweep.sqlite").execute("SELECT key FROM runs").fetchall()
    assert len(rows) == 4
    again = sweep.run(sweep.Sweep.from_toml(f), out, workers=1, progress=False)
    assert again.flown == 4 and len(again.rows()) == 8


def test_ctrl_c_stops_the_command_with_what_it_flew_written(tmp_path, terminal_sigint):
    # SIGINT after the first of four batches of ten: it lands while the rest fly (the batches
    # in flight are written whole) or while the files are written.
    f = write_sweep(
        tmp_path, 'controllers = ["tracking"]\n[[parameters]]\npath = "gains.kp"\ngrid = { start = 2.0, stop = 6.0, num = 40 }\n'
    )
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "dqmr.cli", "sweep", str(f), "--out", str(out), "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    db = out / "sweep.sqlite"

    def written() -> int:
        try:
            return sqlite3.connect(db).execute("SELECT COUNT(*) FROM runs").fetchone()[0] if db.exists() else 0
        except sqlite3.OperationalError:  # the file made, its table not yet
            return 0

    deadline = time.time() + 120
    while time.time() < deadline and not written():
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130 and "dqmr: interrupted" in err and "Traceback" not in err, err
    assert written() in (10, 20, 30, 40)


def test_a_changed_base_or_another_base_is_flown_again(tmp_path):
    # The keys hash the whole scenario: change kp in the base file, or fly the same sweep on
    # another bundled base, and nothing is served from the old database; the table then shows
    # the new sweep's runs only.
    f = write_sweep(tmp_path, 'controllers = ["tracking"]\n[[parameters]]\npath = "disturbances[0].duration"\nvalues = [3.0]\n')
    out = tmp_path / "out"
    first = sweep.run(sweep.Sweep.from_toml(f), out, workers=1, progress=False)
    assert first.flown == 1
    assert sweep.run(sweep.Sweep.from_toml(f), out, workers=1, progress=False).flown == 0
    base = tmp_path / "base.toml"
    base.write_text(base.read_text().replace("kp = 4.0", "kp = 9.0"))
    sw = sweep.Sweep.from_toml(f)
    again = sweep.run(sw, out, workers=1, progress=False)
    assert again.flown == 1 and len(again.rows()) == 1
    (row,) = again.rows()
    assert row["metrics"] == dqmr.Scenario(sw.spec_of(sweep.Run("", row["params"], "tracking"))).fly("tracking")["metrics"]
    assert row["metrics"] != first.rows()[0]["metrics"]
    assert (out / "sweep.csv").read_text().count("\n") == 2  # the header and this sweep's run
    # Each row says which code and which scenario made it.
    (stored,) = (
        sqlite3.connect(out / "sweep.sqlite").execute("SELECT provenance FROM runs WHERE key = ?", (row["key"],)).fetchone()
    )
    stored = __import__("json").loads(stored)
    assert stored["build"] == dqmr.provenance.build() and stored["scenario"]["gains"]["kp"] == 9.0
    assert sqlite3.connect(out / "sweep.sqlite").execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 2
    keys = lambda b: {r.key for r in sweep.Sweep.from_dict({"base": b, "controllers": ["tracking"]}).runs()}  # noqa: E731
    assert keys("paper").isdisjoint(keys("paper-rotors"))


def test_a_bad_value_refuses_the_sweep_before_anything_flies(tmp_path):
    f = write_sweep(tmp_path, 'controllers = ["tracking"]\n[[parameters]]\npath = "gains.kd"\nvalues = [4.0, -1.0]\n')
    with pytest.raises(ValueError, match=r"1 of 2 runs are not valid scenarios, nothing was flown.*gains.kd\[0\] = -1"):
        sweep.run(sweep.Sweep.from_toml(f), tmp_path / "out", workers=1, progress=False)
    assert sqlite3.connect(tmp_path / "out" / "sweep.sqlite").execute("SELECT COUNT(*) FROM runs").fetchone()[0] == 0


def test_a_value_bad_for_one_controller_refuses_its_runs_alone(tmp_path):
    # The check takes a scenario's controllers together; where that is refused, each run alone:
    # tracking has no window, so only regulation's run at -1 is at fault.
    body = 'controllers = ["tracking", "regulation"]\n[[parameters]]\npath = "regulation.window"\nvalues = [0.5, -1.0]\n'
    f = write_sweep(tmp_path, body)
    with pytest.raises(
        ValueError, match=r"1 of 4 runs are not valid.*'regulation.window': -1.0\} with regulation: regulation.window = -1"
    ):
        sweep.run(sweep.Sweep.from_toml(f), tmp_path / "out", workers=1, progress=False)


@pytest.mark.parametrize("workers", [0, -1, 1.5, True])
def test_a_worker_count_below_one_is_refused_before_anything_flies(tmp_path, workers):
    f = write_sweep(tmp_path, 'controllers = ["tracking"]\n')
    with pytest.raises(ValueError, match=rf"workers = {workers!r}: expected a whole number of at least 1"):
        sweep.run(sweep.Sweep.from_toml(f), tmp_path / "out", workers=workers, progress=False)
    assert not (tmp_path / "out" / "sweep.sqlite").exists()


def test_a_damaged_database_is_named_and_left_alone(tmp_path):
    f = write_sweep(tmp_path, 'controllers = ["tracking"]\n')
    (tmp_path / "out").mkdir()
    db = tmp_path / "out" / "sweep.sqlite"
    db.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(ValueError, match="sweep.sqlite: not a readable sweep database.*left as it is"):
        sweep.run(sweep.Sweep.from_toml(f), tmp_path / "out", workers=1, progress=False)
    assert db.read_bytes() == b"this is not sqlite" * 100


@pytest.mark.parametrize(
    "column, value, message",
    [("metrics", "{not json", "metrics = '{not json' is not what a sweep stores"), ("params", "5", "int, where a JSON object")],
)
def test_a_damaged_row_is_named_with_its_run_and_left_alone(tmp_path, column, value, message):
    f = write_sweep(tmp_path, 'controllers = ["tracking"]\n[[parameters]]\npath = "gravity"\nvalues = [9.81, 9.7]\n')
    sw = sweep.Sweep.from_toml(f)
    sweep.run(sw, tmp_path / "out", workers=1, progress=False)
    db = tmp_path / "out" / "sweep.sqlite"
    with sqlite3.connect(db) as c:
        c.execute(f"UPDATE runs SET {column} = ? WHERE rowid = 1", (value,))
        key = c.execute("SELECT key FROM runs WHERE rowid = 1").fetchone()[0]
    before = db.read_bytes()
    with pytest.raises(dqmr.ScenarioError, match=rf"sweep.sqlite: run {key} \(tracking\): .*{message}"):
        sweep.run(sw, tmp_path / "out", workers=1, progress=False)
    assert db.read_bytes() == before


@pytest.mark.parametrize(
    "body, message",
    [
        ('[[parameters]]\npath = "vehicle.wings.span"\nvalues = [1.0]\n', "no 'wings'"),
        (
            '[[parameters]]\npath = "gains.kp"\nvalues = []\n',
            r"parameters\[0\].values = \[\]: expected at least one value of gains.kp",
        ),
        ('[[parameters]]\npath = "gains..kp"\nvalues = [1.0]\n', "field path"),
        ('[[parameters]]\npath = "disturbances[3].start"\nvalues = [1.0]\n', "no 3"),
        ('[[parameters]]\npath = "gains.kp"\nvalues = [1.0]\ngrid = { start = 1, stop = 2, num = 2 }\n', "exactly one"),
        ('colour = "red"\n', "unknown field"),
        ('backend = "gazebo"\n', "sweep.backend = 'gazebo'"),
        ('[[parameters]]\npath = "gains.kp"\nvalues = [4.0, 4.0]\n', "the value 4.0 is given twice: expected each value once"),
        ('[[parameters]]\npath = "gains.kp"\nrandom = { low = 1.0, count = 2 }\n', r"random.high = missing"),
        ('[[parameters]]\npath = "gains.kp"\nrandom = { low = 3.0, high = 1.0, count = 2 }\n', r"random.high = 1.0"),
        ('[[parameters]]\npath = "gains.kp"\ngrid = { start = 1, stop = 2, num = 1e12 }\n', r"grid.num = 1000000000000"),
        ('[[parameters]]\npath = "gains.kp"\ngrid = { start = "a", stop = 2, num = 3 }\n', r"grid.start = 'a'"),
        ('[[parameters]]\npath = "gains.kp"\ngrid = [1, 2, 3]\n', r"grid = \[1, 2, 3\]: expected a table"),
        ('[[parameters]]\npath = "gains.kp"\nvalues = 4.0\n', r"values = 4.0: expected a list"),
        ('seed = "x"\n', "sweep.seed = 'x'"),
        (
            '[[parameters]]\npath = "gains.kp"\ngrid = { start = 1, stop = 2, num = 2000 }\n'
            '[[parameters]]\npath = "gains.kd"\ngrid = { start = 1, stop = 2, num = 2000 }\n',
            f"{4_000_000 * len(dqmr.Scenario.paper().controllers)} runs",
        ),
        ('controllers = "tracking"\n', "sweep.controllers = 'tracking': expected a list"),
        ('controllers = ["tracking", "tracking"]\n', "given twice"),
        (
            '[[parameters]]\npath = "gains.kp"\nvalues = [1.0]\n[[parameters]]\npath = "gains.kp"\nvalues = [2.0]\n',
            r"parameters\[1\].path = 'gains.kp': already swept by parameters\[0\]",
        ),
        ('[[parameters]]\npath = "controllers"\nvalues = [["pid"]]\n', r"path = 'controllers': expected a scenario field"),
        (
            '[[parameters]]\npath = "gains.kp"\nvalues = [1.0]\nvalue = [2.0]\n',
            r"parameters\[0\]: unknown field\(s\) \['value'\]",
        ),
        ("[[parameters]]\npath = 5\nvalues = [1.0]\n", r"parameters\[0\].path = 5: expected a field path"),
        ("parameters = [1, 2]\n", r"parameters\[0\] = 1: expected a \[\[parameters\]\] table"),
    ],
)
def test_bad_sweeps(tmp_path, body, message):
    with pytest.raises(ValueError, match=message):
        sweep.Sweep.from_toml(write_sweep(tmp_path, body))
    # The command says it in one line and exits non-zero.
    cli = subprocess.run(
        [sys.executable, "-m", "dqmr.cli", "sweep", str(tmp_path / "sweep.toml"), "--out", str(tmp_path / "o")],
        capture_output=True,
        text=True,
    )
    assert cli.returncode != 0 and len(cli.stderr.strip().splitlines()) == 1 and "Traceback" not in cli.stderr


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


@pytest.mark.slow
def test_ray_gives_the_same_results_as_local_processes(tmp_path):
    pytest.importorskip("ray", reason="Ray (the sweep extra) is not installed")
    f = write_sweep(
        tmp_path,
        'controllers = ["regulation", "recovery"]\nseed = 3\n[[parameters]]\n'
        'path = "disturbances[0].start"\nrandom = { low = 7.0, high = 11.0, count = 2 }\n',
    )
    sw = sweep.Sweep.from_toml(f)
    local = {r["key"]: r["metrics"] for r in sweep.run(sw, tmp_path / "local", workers=2, progress=False).rows()}
    on_ray = {
        r["key"]: r["metrics"] for r in sweep.run(sw, tmp_path / "ray", workers=2, progress=False, ray_address="local").rows()
    }
    assert len(local) == 4 and local == on_ray


def test_a_swept_table_is_json_in_the_tables_and_rows_come_in_the_sweeps_order(tmp_path):
    # Whole [gains] tables as the values, on a base that leaves [gains] to its defaults.
    (tmp_path / "base.toml").write_text(
        '[vehicle]\npreset = "neo11-tilted"\n[timing]\nt0 = 1.0\n[path]\nshape = "circle"\nradius = 1.0\nzeta = 0.5\n'
        'duration = 4.0\n[[disturbances]]\nkind = "hold"\nstart = 2.0\nduration = 1.0\n'
    )
    f = tmp_path / "sweep.toml"
    f.write_text(
        'base = "base.toml"\ncontrollers = ["tracking", "regulation"]\n'
        '[[parameters]]\npath = "gains"\nvalues = [{ kp = 9.0, kd = 6.0 }, { kp = 1.0, kd = 2.0 }]\n'
    )
    sw = sweep.Sweep.from_toml(f)
    out = tmp_path / "out"
    results = sweep.run(sw, out, workers=1, progress=False)
    rows = results.rows()
    assert [r["key"] for r in rows] == [r.key for r in sw.runs()]
    assert [(r["controller"], r["params"]["gains"]["kp"]) for r in rows] == [
        (r.controller, r.params["gains"]["kp"]) for r in sw.runs()
    ]
    header, body = results.table()
    column = [row[header.index("gains")] for row in body]
    assert sorted(set(column)) == ['{"kp": 1.0, "kd": 2.0}', '{"kp": 9.0, "kd": 6.0}']
    assert [p.name for p in sweep.summary_figures(sw, results, out)][:2] == ["sweep_metrics.png", "sweep_metrics.pdf"]
    stiff = next(r for r in rows if r["controller"] == "tracking" and r["params"]["gains"]["kp"] == 9.0)
    spec = dqmr.Scenario.from_toml(tmp_path / "base.toml").spec
    assert stiff["metrics"] == dqmr.Scenario({**spec, "gains": {"kp": 9.0, "kd": 6.0}}).fly("tracking")["metrics"]


OWN = """
class Tracking:
    '''dqmr's tracking controller, called from Python: a controller of one's own.'''

    name = "own-tracking"

    def __init__(self, scenario):
        self.rust = scenario.controller("tracking")

    def command(self, t, x):
        return self.rust.command(t, x)["speeds"]
"""


def test_a_sweep_flies_a_controller_of_ones_own(tmp_path):
    (tmp_path / "own.py").write_text(OWN)
    f = write_sweep(
        tmp_path,
        'controllers = ["tracking", "own.py:Tracking"]\n[[parameters]]\npath = "disturbances[0].duration"\nvalues = [3.0, 5.0]\n',
    )
    sw = sweep.Sweep.from_toml(f)
    out = tmp_path / "out"
    rows = sweep.run(sw, out, workers=2, progress=False).rows()
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows)
    own = [r for r in rows if r["controller"] == "own.py:Tracking"]  # as the sweep file names it
    assert len(own) == 2
    module = {}
    exec(OWN, module)
    for r in own:
        scenario = dqmr.Scenario(sw.spec_of(sweep.Run(r["key"], r["params"], r["controller"])))
        assert r["metrics"] == scenario.fly(module["Tracking"](scenario))["metrics"]
        # The same Rust controller, called from Python: the built-in's flight.
        builtin = next(b for b in rows if b["controller"] == "tracking" and b["params"] == r["params"])
        assert r["metrics"]["lambda_max_m"] == pytest.approx(builtin["metrics"]["lambda_max_m"], abs=1e-12)
    # The sweep folder moved elsewhere is the same sweep: nothing flies again.
    moved = tmp_path.parent / f"{tmp_path.name}-moved"
    shutil.copytree(tmp_path, moved)
    assert sweep.run(sweep.Sweep.from_toml(moved / "sweep.toml"), moved / "out", workers=2, progress=False).flown == 0
    # An edit of the file flies its runs again, and only them.
    (tmp_path / "own.py").write_text(OWN + "# edited\n")
    assert sweep.run(sweep.Sweep.from_toml(f), out, workers=2, progress=False).flown == 2


def test_a_controller_of_ones_own_that_does_not_load_refuses_the_sweep(tmp_path):
    (tmp_path / "own.py").write_text(OWN)
    f = write_sweep(tmp_path, 'controllers = ["tracking", "own.py:Nope"]\n')
    with pytest.raises(
        ValueError, match=r"sweep.controllers\[1\] = 'own.py:Nope': expected FILE.py:NAME or module:NAME.*AttributeError"
    ):
        sweep.Sweep.from_toml(f)


def test_failed_runs_have_the_flights_status_and_the_command_counts_them(tmp_path):
    # The PID crashes after a long hold, the paper's controllers fly on: the database has the
    # flights' own word (crashed, not "diverged" with a message that says crashed), and the
    # command counts every failure, not the first ten only.
    f = write_sweep(
        tmp_path,
        'controllers = ["pid", "tracking"]\n[[parameters]]\npath = "gravity"\nvalues = [9.81, 98.1]\n',
    )
    cli = subprocess.run(
        [sys.executable, "-m", "dqmr.cli", "sweep", str(f), "--out", str(tmp_path / "o"), "--workers", "1"],
        capture_output=True,
        text=True,
    )
    assert cli.returncode == 0, cli.stderr
    statuses = sorted(r["status"] for r in sweep.Results(tmp_path / "o" / "sweep.sqlite").rows())
    assert statuses == ["crashed", "crashed", "ok", "ok"], statuses
    assert "2 failed: 2 crashed" in cli.stdout and cli.stdout.count("  crashed: ") == 2, cli.stdout


def test_a_run_the_vehicle_cannot_serve_is_infeasible_alone_and_in_a_batch():
    # 3 m/s from (+1, -1) on the paper's hold: no rotor split holds the path's pose at s = 10 s,
    # so recovery-optimal is refused before it flies. A run flown alone and the same run in a
    # batch of the core's, beside one that flies, give the one word.
    from dqmr.sweep.flying import fly_run
    from dqmr.sweep.spec import Run

    spec = copy.deepcopy(dqmr.Scenario.paper().spec)
    spec["disturbances"] = [*spec.get("disturbances", []), {"kind": "wind", "velocity": [2.1213, -2.1213, 0.0]}]
    alone = fly_run(spec, Run("k", {}, "recovery-optimal"))
    assert alone["status"] == "infeasible" and alone["error"].startswith("InfeasibleError: recovery-optimal: at s = ")
    s = dqmr.Scenario({**spec, "controllers": ["tracking"]})  # one that lists recovery-optimal is refused whole
    batch = dqmr.fly_many([s, dqmr.Scenario.paper()], ["recovery-optimal", "tracking"], keep="metrics")
    assert [f["status"] for f in batch] == ["infeasible", "ok"], [f["error"] for f in batch]


BROKEN = """
class Broken:
    '''A controller of one's own that does not build: a run that never flies.'''

    name = "broken"

    def __init__(self, scenario):
        raise RuntimeError("this controller does not build")
"""


def _fate(row: dict, key: str) -> str:
    if row["metrics"] is None:
        return "failed"
    return "never" if row["metrics"][key] is None else "ok" if row["status"] == "ok" else "ended"


def test_sweep_figures_draw_every_run_as_what_became_of_it(tmp_path):
    # Two numeric parameters. At 98.1 m/s² PID and PD tracking crash, the controller of one's own
    # never builds, and the short base's 20 s flights are never done: each run is in every panel
    # at its value, drawn as what became of it, and the parameters' axes carry the schema's units.
    from matplotlib.colors import to_hex

    from dqmr.sweep import figures

    (tmp_path / "own.py").write_text(BROKEN)
    base = short_base(tmp_path)
    base.write_text(re.sub(r"(?m)^controllers = .*$", 'controllers = ["tracking"]', base.read_text()))
    f = tmp_path / "sweep.toml"
    f.write_text(
        'base = "base.toml"\ncontrollers = ["pid", "tracking", "own.py:Broken"]\n'
        '[[parameters]]\npath = "gravity"\nvalues = [9.81, 98.1]\n'
        '[[parameters]]\npath = "disturbances[0].duration"\nvalues = [3.0, 5.0]\n'
    )
    sw = sweep.Sweep.from_toml(f)
    results = sweep.run(sw, tmp_path / "out", workers=2, progress=False)
    rows = results.rows()
    assert {r["status"] for r in rows} == {"ok", "crashed", "error"}

    # Small multiples: a column per hold, a row per metric.
    (fig,) = figures.metrics_figures(sw, results)
    axes = np.array(fig.axes).reshape(len(figures.METRICS), 2)
    for j, hold in enumerate([3.0, 5.0]):
        assert axes[0, j].get_title() == f"disturbances[0].duration = {hold} s"
        assert axes[-1, j].get_xlabel() == "gravity [m/s²]"
        column = [r for r in rows if r["params"]["disturbances[0].duration"] == hold]
        for (key, _, _), ax in zip(figures.METRICS, axes[:, j]):
            drawn = []
            for line in ax.lines:
                marker, hollow = line.get_marker(), line.get_markerfacecolor() == "none"
                kind = {"x": "failed", "^": "never"}.get(marker, "ended" if hollow else "ok")
                edge = kind in ("failed", "never")  # on the axes' edge, not at a value
                drawn += [(kind, x, None if edge else y) for x, y in line.get_xydata()]
            expected = [(_fate(r, key), r["params"]["gravity"], r["metrics"] and r["metrics"][key]) for r in column]
            expected = [(k, x, None if k in ("failed", "never") else y) for k, x, y in expected]
            assert sorted(drawn, key=str) == sorted(expected, key=str), key

    # The heat map: a panel per controller and metric, each cell a value or what became of the run.
    fig = figures.heatmap(sw, results)
    panels = np.array([ax for ax in fig.axes if ax.get_label() != "<colorbar>"]).reshape(len(figures.METRICS), 3)
    for (key, _, _), row_axes in zip(figures.METRICS, panels):
        for c, ax in zip(sw.controllers, row_axes):
            (mesh,) = ax.collections
            values = np.ma.filled(mesh.get_array(), np.nan).reshape(2, 2)
            texts = {(round(t.get_position()[0] - 0.5), round(t.get_position()[1] - 0.5)): t.get_text() for t in ax.texts}
            for r in (r for r in rows if r["controller"] == c):
                x, y = [9.81, 98.1].index(r["params"]["gravity"]), [3.0, 5.0].index(r["params"]["disturbances[0].duration"])
                fate = _fate(r, key)
                word = {"failed": "✕", "never": "never", "ended": r["status"]}.get(fate)
                if word is None:
                    assert values[y, x] == r["metrics"][key] and texts[x, y] == f"{r['metrics'][key]:.3g}"
                else:
                    assert np.isnan(values[y, x]) and texts[x, y] == word, (c, key, r["params"])
    assert "gravity [m/s²]" in [ax.get_xlabel() for ax in panels[-1]]

    # The trade-off: no run is done, so every flown one is on the right edge at its λ.
    fig = figures.pareto(sw, results)
    (ax,) = fig.axes
    edge = sorted(y for line in ax.lines if line.get_marker() == "^" for _, y in line.get_xydata())
    flown = [r["metrics"]["lambda_max_after_release_m"] for r in rows if r["metrics"] is not None]
    assert edge == sorted(flown) and len(flown) == 8
    (legend,) = fig.legends
    handles = legend.legend_handles
    looks = [(to_hex(h.get_color()), h.get_marker(), h.get_markerfacecolor() == "none") for h in handles]
    assert len(set(looks)) == len(looks)
    assert {t.get_text() for t in legend.get_texts()} >= {figures.FAILED["label"], "no value (never done)"}


def test_a_quadrotor_sweeps_as_the_hexarotor_does(tmp_path):
    # The bundled quadrotor scenario (PX4's X500) swept over the hold and the vehicle's mass with
    # both SE(3) controllers: every run flies, equals the same run flown alone, and a longer hold
    # leaves maneuver regulation on SE(3) further behind.
    f = tmp_path / "sweep.toml"
    f.write_text(
        'base = "paper-quadrotor"\ncontrollers = ["se3", "se3-regulation"]\n'
        '[[parameters]]\npath = "disturbances[0].duration"\nvalues = [3.0, 5.0]\n'
        '[[parameters]]\npath = "vehicle.mass"\nvalues = [1.8, 2.2]\n'
    )
    sw = sweep.Sweep.from_toml(f)
    rows = sweep.run(sw, tmp_path / "out", workers=2, progress=False).rows()
    assert len(rows) == 8 and all(r["status"] == "ok" for r in rows)
    for r in rows[:2]:
        assert (
            r["metrics"]
            == dqmr.Scenario(sw.spec_of(sweep.Run(r["key"], r["params"], r["controller"]))).fly(r["controller"])["metrics"]
        )
    delta = {
        (r["controller"], r["params"]["disturbances[0].duration"], r["params"]["vehicle.mass"]): r["metrics"]["delta_max_m"]
        for r in rows
    }
    assert delta[("se3-regulation", 5.0, 2.2)] > delta[("se3-regulation", 3.0, 2.2)]
