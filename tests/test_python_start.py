"""Two different pythonfmu FMUs starting the interpreter at once, in a host without Python.

Each FMU library has its own copy of the layer (python_api.c) and of its lock; loaded RTLD_LOCAL
they share no symbol. A C host (tests/python_start_host.c) dlopens two FMUs' libraries and
instantiates one instance of each on two threads released at the same moment, so both libraries
find the interpreter not started: the layer's process-wide lock (an abstract socket name of the
process) lets one start it and the other find it started. Every run must end with every call
fmi2OK and no "Fatal Python error"; REPETITIONS processes, each a fresh start.

REPETITIONS: with a lock of each library's own (no process-wide one), 31 of 40 such processes aborted,
so 12 processes all pass with such a lock with probability (9/40)**12 < 2e-8.
"""

import shutil
import subprocess
from pathlib import Path

import pytest
from fmpy import read_model_description
from test_c_host import bare_env, libpython

HERE = Path(__file__).resolve().parent
REPETITIONS = 12
PAIR = ("AuvHeadingPlant", "RudderActuator")


@pytest.fixture(scope="module")
def start_host(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    exe = tmp_path_factory.mktemp("pystart") / "python_start_host"
    source = str(HERE / "python_start_host.c")
    cmd = ["gcc", "-O2", "-Wall", "-Wextra", "-Werror", "-o", str(exe), source, "-ldl", "-pthread"]
    subprocess.run(cmd, check=True, capture_output=True)
    return exe


def test_two_fmu_libraries_start_the_interpreter_at_once_on_two_threads(start_host, unzipped):
    lib = libpython()
    if lib is None:
        pytest.skip("this Python has no shared libpython for a C host to load")
    args = [str(start_host)]
    for name in PAIR:
        md = read_model_description(unzipped[name])
        so = Path(unzipped[name], "binaries", "linux64", f"{name}.so")
        args += [str(so), md.guid, Path(unzipped[name], "resources").as_uri()]
    env = {**bare_env(), "AUVCOSIM_LIBPYTHON": str(lib)}
    failures = []
    for k in range(REPETITIONS):
        proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=120)
        if proc.returncode != 0 or proc.stdout.strip() != "ok" or "Fatal Python error" in proc.stderr:
            failures.append(f"run {k}: exit {proc.returncode}: {proc.stdout.strip()} {proc.stderr[-600:]}")
    assert not failures, f"{len(failures)} of {REPETITIONS} runs failed; first: {failures[0]}"
