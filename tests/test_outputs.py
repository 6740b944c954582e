"""What a run leaves on disk: the logs (Parquet and CSV, the same numbers), their columns
against the flight they came from and against each other (λ is the distance to the foot point
the log names), the scenario as flown, and an out folder that holds one run."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pyarrow.csv as pacsv
import pytest

import dqmr
from dqmr import logs, report

SPEC = {
    "vehicle": {"preset": "neo11-tilted"},
    "path": {"shape": "lemniscate", "a": 2.0, "zeta": 0.5, "duration": 8.0, "attitude": {"yaw": "tangent"}},
    "timing": {"t0": 1.0},
    "controllers": ["tracking", "regulation"],
    "disturbances": [{"kind": "hold", "start": 3.0, "duration": 1.0}, {"kind": "wind", "velocity": [1.0, 0.5, 0.0]}],
}


@pytest.fixture(scope="module")
def flown():
    s = dqmr.Scenario(SPEC)
    return s, s.run()


def test_columns_are_the_flight_in_named_frames_and_units(flown):
    s, flights = flown
    f = flights["regulation"]
    cols = logs.columns(f, s.path)
    np.testing.assert_array_equal(cols["v_world_x_m_s"], f["velocity"][:, 0])
    # The body velocity is the world one turned by the attitude: an independent rotation here.
    w, x, y, z = f["attitude"].T
    rot = np.stack(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    ).transpose(2, 0, 1)
    v_body = np.stack([cols[f"v_body_{a}_m_s"] for a in "xyz"], axis=1)
    np.testing.assert_allclose(np.einsum("nij,nj->ni", rot, v_body), f["velocity"], atol=1e-9)
    # λ is the distance from the flown position to the foot point the log names.
    p = np.stack([cols[f"p_world_{a}_m"] for a in "xyz"], axis=1)
    foot = np.stack([cols[f"p_foot_world_{a}_m"] for a in "xyz"], axis=1)
    np.testing.assert_allclose(np.linalg.norm(p - foot, axis=1), cols["lambda_m"], atol=1e-9)
    # The reference pose is the path at s_ref; the schedule's at σ(t).
    np.testing.assert_array_equal(
        np.stack([cols[f"q_ref_body_to_world_{a}"] for a in "wxyz"], axis=1), s.path.attitude(f["s_ref"])
    )
    np.testing.assert_allclose(cols["s_desired_s"], s.s_desired(f["t"]))
    np.testing.assert_array_equal(cols["force_requested_body_z_N"], f["wrench_requested"][:, 2])
    assert all(
        k.endswith(("_m", "_s", "_m_s", "_rad_s", "_N", "_N_m", "_1_s"))
        or k in ("rho", "s_ref_dot", "saturated", "plan", "held")
        or k.startswith(("q_", "mu_"))
        for k in cols
    )


def test_parquet_and_csv_hold_the_same_numbers(flown, tmp_path):
    s, flights = flown
    (parquet,) = logs.write(flights, s.path, tmp_path, "parquet")
    csvs = logs.write(flights, s.path, tmp_path, "csv")
    back = logs.read(parquet)
    assert list(back) == list(flights) and [p.name for p in csvs] == ["tracking.csv", "regulation.csv"]
    for name, file in zip(flights, csvs):
        table = pacsv.read_csv(file)
        for col, values in logs.columns(flights[name], s.path).items():
            np.testing.assert_array_equal(back[name][col], values)
            # CSV has no NaN: a value a controller has not got (tracking's τ*) reads back empty.
            read = np.asarray(table.column(col).to_numpy(zero_copy_only=False), dtype=float)
            np.testing.assert_array_equal(read, np.asarray(values, dtype=float))
    meta = json.loads(__import__("pyarrow.parquet", fromlist=["x"]).read_schema(parquet).metadata[b"dqmr"])
    assert meta["regulation"]["provenance"]["build"] == dqmr.provenance.build()
    with pytest.raises(ValueError, match="format = 'hdf5': expected one of parquet, csv"):
        logs.write(flights, s.path, tmp_path, "hdf5")


@pytest.mark.slow
def test_an_out_folder_holds_one_run(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text(
        '[vehicle]\npreset = "neo11-tilted"\n[timing]\nt0 = 1.0\n'
        '[path]\nshape = "circle"\nradius = 1.0\nzeta = 0.5\nduration = 4.0\n'
    )
    cli = lambda *a: subprocess.run([sys.executable, "-m", "dqmr", *a], capture_output=True, text=True)  # noqa: E731
    out = tmp_path / "out"
    first = cli("run", str(f), "--out", str(out), "--controllers", "tracking", "--format", "csv")
    assert first.returncode == 0, first.stderr
    assert (out / "tracking.csv").exists()
    # A second run into the folder replaces the first's files: no stale CSV beside the Parquet.
    second = cli("run", str(f), "--out", str(out), "--controllers", "regulation")
    assert second.returncode == 0, second.stderr
    names = {p.name for p in out.iterdir()}
    assert "tracking.csv" not in names and "flights.parquet" in names
    manifest = json.loads((out / "manifest.json").read_text())
    assert set(manifest["files"]) == names - {"manifest.json"}
    assert all(manifest["files"][n]["bytes"] == (out / n).stat().st_size for n in manifest["files"])
    # scenario.toml is the scenario as flown: flown again, the same metrics.
    again = dqmr.Scenario.from_toml(out / "scenario.toml").fly("regulation")["metrics"]
    assert again == pytest.approx(json.loads((out / "metrics.json").read_text())["regulation"], nan_ok=True)
    # A folder holding what no run wrote is refused before anything flies.
    (out / "notes.txt").write_text("mine")
    third = cli("run", str(f), "--out", str(out))
    assert third.returncode == 2 and "notes.txt" in third.stderr and "flying" not in third.stderr
    assert (out / "notes.txt").read_text() == "mine" and (out / "flights.parquet").exists()
    with pytest.raises(ValueError, match="expected a folder"):
        report.prepare(f)


@pytest.mark.parametrize("name", ["../victim.txt", "VICTIM", "sub/../../victim.txt", "..", ""])
def test_a_manifest_naming_a_file_outside_its_folder_is_refused_and_nothing_is_deleted(tmp_path, name):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    out = tmp_path / "out"
    out.mkdir()
    listed = str(victim) if name == "VICTIM" else name
    (out / "manifest.json").write_text(json.dumps({"files": {listed: {}}}))
    with pytest.raises(ValueError, match=r"manifest\.json: files\[.*\]: expected the name of a file in"):
        report.prepare(out)
    assert victim.read_text() == "keep me" and (out / "manifest.json").exists()


@pytest.mark.parametrize(
    ("text", "says"),
    [("{not json", "does not parse"), ('{"files": 5}', "got int"), ('["a"]', "got NoneType"), ("{}", "got NoneType")],
)
def test_a_damaged_manifest_is_refused_naming_it(tmp_path, text, says):
    out = tmp_path / "out"
    out.mkdir()
    (out / "manifest.json").write_text(text)
    (out / "kept.png").write_text("x")
    with pytest.raises(ValueError, match=rf"out/manifest\.json: expected .*{says}"):
        report.prepare(out)
    assert (out / "kept.png").exists()


def test_the_command_line_refuses_a_manifest_pointing_outside(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    out = tmp_path / "out"
    out.mkdir()
    (out / "manifest.json").write_text(json.dumps({"files": {"../victim.txt": {}}}))
    run = subprocess.run([sys.executable, "-m", "dqmr", "paper", "--out", str(out)], capture_output=True, text=True)
    assert run.returncode == 2 and "../victim.txt" in run.stderr and "Traceback" not in run.stderr
    assert victim.read_text() == "keep me"
