"""The wheel as a user installs it: built from this tree, installed into a fresh venv, used from an empty folder.

The fresh venv gets the wheel alone (``--no-deps``); the dependencies come from the test's own
environment through a ``.pth`` line (its packages, not its ``auvcosim``: the editable install's
hook lives in a ``.pth`` file that a path added this way does not run). So the test proves that the
wheel carries everything ``auvcosim build`` and ``auvcosim run`` read (FMU scripts, readmes, the C
layer's sources) and that nothing reaches back into the repository.
"""

import json
import os
import subprocess
import sys
import sysconfig
import venv
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(cmd, cwd, env, timeout=600):
    proc = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{' '.join(map(str, cmd))} -> {proc.returncode}\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def wheel_venv(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    _run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "-w", str(tmp / "dist"), str(ROOT)], tmp, env)
    (wheel,) = (tmp / "dist").glob("auvcosim-*.whl")
    venv.create(tmp / "venv", with_pip=False)
    python = tmp / "venv" / "bin" / "python"
    purelib = Path(
        _run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], tmp, env).stdout.strip()
    )
    (purelib / "test-dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run(
        [sys.executable, "-m", "pip", "--python", str(python), "install", "--quiet", "--no-deps", str(wheel)], tmp, env
    )
    return python, env


def test_wheel_installs_the_package_outside_the_repository(wheel_venv, tmp_path):
    python, env = wheel_venv
    code = "import auvcosim, auvcosim.sources as s; print(auvcosim.__file__); print(s.root())"
    where = _run([str(python), "-c", code], tmp_path, env).stdout.split()
    assert not Path(where[0]).is_relative_to(ROOT), where
    assert Path(where[1]).name == "fmu_sources" and (Path(where[1]) / "fmus" / "plant" / "AuvHeadingPlant.py").is_file()


def test_wheel_builds_the_fmus_and_runs_heading_from_an_empty_folder(wheel_venv, tmp_path, fmu_dir, fmu_platforms):
    python, env = wheel_venv
    env = {**env, "AUVCOSIM_FMU_PLATFORMS": ",".join(fmu_platforms)}
    _run([str(python), "-m", "auvcosim", "build", "--out", "b", "--fmi", "2"], tmp_path, env)
    for fmu in sorted(fmu_dir.glob("*.fmu")):  # the wheel's copies of the scripts give the same FMUs, byte for byte
        assert (tmp_path / "b" / "fmus" / fmu.name).read_bytes() == fmu.read_bytes(), fmu.name
    _run([str(python), "-m", "auvcosim", "run", "b/ssp/heading.ssp", "--stop-time", "1", "--output", "r.csv",
          "--record", "plant.psi"], tmp_path, env)  # fmt: skip
    lines = (tmp_path / "r.csv").read_text().splitlines()
    assert lines[0] == "time,plant.psi" and len(lines) == 1 + 1001
    # the native FMUs are built from the wheel's C sources and step in the master's compiled kernel
    env = {**env, "XDG_CACHE_HOME": str(tmp_path / "cache")}
    _run([str(python), "-m", "auvcosim", "run", "b/native/ssp/heading.ssp", "--stop-time", "1", "--output", "n.csv",
          "--record", "plant.psi"], tmp_path, env)  # fmt: skip
    assert (tmp_path / "n.csv").read_text() == (tmp_path / "r.csv").read_text()  # bit for bit the pythonfmu run
    assert json.loads((tmp_path / "n.json").read_text())["run"]["loop"] == "kernel"
