import os
import sys
from pathlib import Path

import pytest

# One OpenBLAS thread for the tests and the processes they start, set before numpy is first imported:
# OpenBLAS's threads make its small calls slow on a busy 2-core machine (SALib's delta bootstrap over the
# shipped Sobol design makes 21816 triangular solves of 1 x 22528 values, 7.5 ms of CPU each with the
# threads, 0.08 ms with one), and each value is computed the same way on one thread (the shipped tables
# are recomputed bit for bit). An explicit OPENBLAS_NUM_THREADS is kept.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(Path(__file__).resolve().parent))


def session_platforms():
    """Every platform whose compiler is installed (CI installs MinGW-w64, so it builds win64 too)."""
    from auvcosim.build import PLATFORMS
    from auvcosim.fmi import layer

    found = []
    for platform in PLATFORMS:
        try:
            layer.compiler_for(platform)
        except layer.LayerBuildError:
            continue
        found.append(platform)
    return tuple(found)


@pytest.fixture(scope="session")
def fmu_platforms():
    return session_platforms()


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory, fmu_platforms):
    """All FMUs built once per test session (build_fmus.py's code path, with validation)."""
    from auvcosim.build import build_all

    out = tmp_path_factory.mktemp("fmus")
    build_all(out, log=lambda *a: None, platforms=fmu_platforms)
    return out


@pytest.fixture(scope="session")
def unzipped(fmu_dir, tmp_path_factory):
    from fmpy import extract

    return {
        p.stem: extract(str(p), unzipdir=str(tmp_path_factory.mktemp(p.stem))) for p in sorted(fmu_dir.glob("*.fmu"))
    }


@pytest.fixture(scope="session")
def ssp_dir(fmu_dir, tmp_path_factory):
    """The SSP archives packed from the session's FMUs (the committed ssp/ folder is not touched)."""
    from auvcosim.build import build_systems

    out = tmp_path_factory.mktemp("ssp")
    build_systems(fmu_dir, out, log=lambda *a: None, ssd_folder=None)
    return out


@pytest.fixture(scope="session")
def heading_ssp(ssp_dir):
    return ssp_dir / "heading.ssp"


@pytest.fixture(scope="session")
def wheel_venv(tmp_path_factory):
    """``(python, env)``: this tree's wheel installed alone into a fresh venv (base_install.wheel_venv)."""
    from base_install import wheel_venv

    return wheel_venv(tmp_path_factory.mktemp("wheel"))


@pytest.fixture(scope="session")
def base_build(wheel_venv, fmu_platforms, tmp_path_factory):
    """A folder holding ``b``, the output of ``auvcosim build --out b --fmi 2`` run by the installed wheel
    from this empty folder for the session's platforms, with the optional extras unimportable.

    Built once for the tests of the wheel (test_wheel), of the base install (test_extras) and of the
    build command's native output (tests/native/test_native_layer), which read it and write nothing
    into it. The build imports none of the extras.
    """
    from base_install import cli_without_extras

    out = tmp_path_factory.mktemp("base")
    python, env = wheel_venv
    env = {**env, "AUVCOSIM_FMU_PLATFORMS": ",".join(fmu_platforms)}
    proc = cli_without_extras(["build", "--out", "b", "--fmi", "2"], out, python=python, env=env)
    assert proc.returncode == 0, proc.stderr
    assert "loaded extras: []" in proc.stderr
    return out


@pytest.fixture(scope="session")
def wine_prefix(tmp_path_factory):
    """One Wine prefix (WINEPREFIX) for every test that runs Windows programs: Wine makes it at its first
    use, which takes seconds; each program runs in a process of its own."""
    return tmp_path_factory.mktemp("wine") / "prefix"


@pytest.fixture(scope="session")
def fmi3_build(tmp_path_factory):
    """``(OUT, stdout)`` of ``python build_fmus.py --out OUT --fmi 3``, run once in a child process: OUT holds
    the FMI 3.0 FMUs (fmus3/, validated), their systems (ssp3/) and native twins (native/fmus3/). Read by
    tests/fmi3/test_build_entry3, models3_dir and native_dir; nothing writes into it."""
    import subprocess

    out = tmp_path_factory.mktemp("fmi3_build") / "out"
    cmd = [sys.executable, str(ROOT / "build_fmus.py"), "--out", str(out), "--fmi", "3"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return out, proc.stdout


@pytest.fixture(scope="session")
def models3_dir(fmi3_build):
    """The five FMI 3.0 model FMUs (auvcosim.build3.FMU3_SOURCES), built with validation (fmi3_build)."""
    return fmi3_build[0] / "fmus3"


@pytest.fixture(scope="session")
def native_dir(fmu_dir, ssp_dir, fmi3_build, tmp_path_factory):
    """The native FMUs and systems built from the session's pythonfmu FMUs (auvcosim.native.build), once for
    every test that runs them (tests/native, the campaign's optimizer).

    ``fmus/``, ``fmus3/`` and ``ssp/`` are the pythonfmu FMUs and systems, ``native/fmus``, ``native/fmus3`` and
    ``native/ssp`` the native ones, as ``python build_fmus.py --out DIR`` lays them out (the FMI 3.0 ones are
    fmi3_build's).
    """
    sys.path.insert(0, str(ROOT / "tests" / "native"))
    from native_fmu_util import build_native_tree

    return build_native_tree(fmu_dir, ssp_dir, tmp_path_factory.mktemp("native_build"), fmi3_build[0])


# pythonfmu 0.7's library runs an exit handler that reads freed memory (valgrind); now and then it
# aborts the process after the tests have finished (see auvcosim.cli.entry). The test process
# loads many FMUs, so it leaves with os._exit once pytest has reported, keeping pytest's status.
_EXIT = {}


def pytest_sessionfinish(session, exitstatus):
    _EXIT["status"] = int(exitstatus)


@pytest.hookimpl(trylast=True)
def pytest_unconfigure(config):
    if "status" in _EXIT:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(_EXIT["status"])
