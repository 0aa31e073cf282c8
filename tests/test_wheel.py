"""The wheel as a user installs it: built from this tree, installed into a fresh venv, used from an empty folder.

The venv, and the FMUs its ``auvcosim build`` writes, are the session's (``wheel_venv`` and ``base_build``
in conftest.py; how the venv is made is in base_install.py).
"""

import json
from pathlib import Path

from base_install import ROOT, run


def test_wheel_installs_the_package_outside_the_repository(wheel_venv, tmp_path):
    python, env = wheel_venv
    code = "import auvcosim, auvcosim.sources as s; print(auvcosim.__file__); print(s.root())"
    where = run([str(python), "-c", code], tmp_path, env).stdout.split()
    assert not Path(where[0]).is_relative_to(ROOT), where
    assert Path(where[1]).name == "fmu_sources" and (Path(where[1]) / "fmus" / "plant" / "AuvHeadingPlant.py").is_file()


def test_wheel_builds_the_fmus_and_runs_heading_from_an_empty_folder(wheel_venv, base_build, tmp_path, fmu_dir):
    python, env = wheel_venv
    b = base_build / "b"  # the wheel's `auvcosim build --out b --fmi 2`, run in an empty folder
    for fmu in sorted(fmu_dir.glob("*.fmu")):  # the wheel's copies of the scripts give the same FMUs, byte for byte
        assert (b / "fmus" / fmu.name).read_bytes() == fmu.read_bytes(), fmu.name
    run([str(python), "-m", "auvcosim", "run", str(b / "ssp" / "heading.ssp"), "--stop-time", "1", "--output", "r.csv",
         "--record", "plant.psi"], tmp_path, env)  # fmt: skip
    lines = (tmp_path / "r.csv").read_text().splitlines()
    assert lines[0] == "time,plant.psi" and len(lines) == 1 + 1001
    # the native FMUs are built from the wheel's C sources and step in the master's compiled kernel
    env = {**env, "XDG_CACHE_HOME": str(tmp_path / "cache")}
    run([str(python), "-m", "auvcosim", "run", str(b / "native" / "ssp" / "heading.ssp"), "--stop-time", "1",
         "--output", "n.csv", "--record", "plant.psi"], tmp_path, env)  # fmt: skip
    assert (tmp_path / "n.csv").read_text() == (tmp_path / "r.csv").read_text()  # bit for bit the pythonfmu run
    assert json.loads((tmp_path / "n.json").read_text())["run"]["loop"] == "kernel"
