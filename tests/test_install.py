"""The wheel a user installs (docs/install.md): built by maturin for the stable ABI, holding the
extension, its type stubs, the bundled scenarios and the command, and flying, imported from the
wheel alone, the same numbers as the development build. It is packaged here from the tests'
own build (the dev profile); a wheel for users is the same package in the release profile."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

import dqmr
from dqmr.scenario import BUNDLED

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    maturin = shutil.which("maturin", path=str(Path(sys.executable).parent))
    if maturin is None:
        pytest.skip("maturin is not installed next to this Python (make install puts it in .venv)")
    out = tmp_path_factory.mktemp("wheels")
    # The dev profile the tests' extension is built in (make test): the wheel is packaged as a
    # release one, on the build the session already has instead of another of the whole workspace
    # (`make test-python` runs pytest with the compiler of that build, clippy's: Makefile, LINT).
    subprocess.run([maturin, "build", "--profile", "dev", "--quiet", "--out", str(out)], cwd=ROOT, check=True, timeout=1200)
    (file,) = out.glob("*.whl")
    return file


def test_the_wheel_is_abi3_and_holds_what_a_user_needs(wheel):
    assert "-cp310-abi3-" in wheel.name
    names = set(zipfile.ZipFile(wheel).namelist())
    assert {"dqmr/_core.pyi", "dqmr/py.typed", "dqmr/cli.py"} <= names
    assert {f"dqmr/scenarios/{n}.toml" for n in BUNDLED} <= names
    assert any(n.startswith("dqmr/_core.abi3.") for n in names)
    entry = next(n for n in names if n.endswith("entry_points.txt"))
    assert "dqmr=dqmr.cli:main" in zipfile.ZipFile(wheel).read(entry).decode().replace(" ", "")


def test_the_wheel_alone_flies_the_development_builds_numbers(wheel, tmp_path):
    zipfile.ZipFile(wheel).extractall(tmp_path / "site")
    code = (
        "import json, dqmr; f = dqmr.Scenario.paper().fly('tracking'); "
        "print(json.dumps({'file': dqmr.__file__, 'metrics': f['metrics']}))"
    )
    run = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env={"PYTHONPATH": str(tmp_path / "site")},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout)
    assert out["file"].startswith(str(tmp_path / "site"))
    assert out["metrics"] == pytest.approx(dqmr.Scenario.paper().fly("tracking")["metrics"], nan_ok=True)
