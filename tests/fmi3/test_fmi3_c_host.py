"""An FMI 3.0 FMU of ours in a host that is not Python: a C program loads it with dlopen.

The FMU's library (the C FMI layer, python backend) links no libpython: it finds the interpreter
itself (AUVCOSIM_LIBPYTHON, a libpython3.1x.so.1.0 by name, or one already in the process, e.g.
preloaded) and starts the base interpreter, outside any virtual environment (our FMUs need only the
standard library and their bundled code).
"""

import shutil
import subprocess
import sysconfig
from pathlib import Path

import pytest
import pythonfmu3

HERE = Path(__file__).resolve().parent
HEADERS = Path(pythonfmu3.__file__).parent / "pythonfmu-export" / "src" / "fmi"


def _libpython():
    lib = Path(sysconfig.get_config_var("LIBDIR") or "") / (sysconfig.get_config_var("LDLIBRARY") or "")
    if not lib.name.endswith(".so") or not lib.is_file():
        pytest.skip(f"this interpreter has no shared libpython ({lib}) to preload")
    return lib


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (gcc) on this machine")
    exe = tmp_path_factory.mktemp("host") / "fmi3_host"
    subprocess.run(
        [
            cc,
            "-std=c11",
            "-O2",
            "-Wall",
            "-Wextra",
            "-Werror",
            f"-I{HEADERS}",
            "-o",
            str(exe),
            str(HERE / "native" / "fmi3_host.c"),
            "-ldl",
        ],
        check=True,
        capture_output=True,
    )
    return exe


def _run(host, unz, token, steps, preload=None, libpython=None):
    env = {"PATH": "/usr/bin:/bin"}
    if preload:
        env["LD_PRELOAD"] = str(preload)
    if libpython:
        env["AUVCOSIM_LIBPYTHON"] = str(libpython)
    return subprocess.run(
        [str(host), f"{unz}/binaries/x86_64-linux/ArrayProbe3.so", f"{unz}/resources/", token, str(steps)],
        capture_output=True,
        text=True,
        timeout=60,
        env=env,
    )


def _token(unz):
    text = (Path(unz) / "modelDescription.xml").read_text()
    return text.split('instantiationToken="')[1].split('"')[0]


@pytest.mark.parametrize("how", ["AUVCOSIM_LIBPYTHON", "LD_PRELOAD"])
def test_c_host_runs_the_fmu_without_python_of_its_own(host, unzipped3, how):
    unz = unzipped3["ArrayProbe3"]
    lib = _libpython()
    r = _run(host, unz, _token(unz), 3, **({"libpython": lib} if how == "AUVCOSIM_LIBPYTHON" else {"preload": lib}))
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    assert lines[:4] == ["instantiate ok", "enterInitializationMode 0", "exitInitializationMode 0", "setFloat64 0"]
    # the layer writes every output flag of doStep (pythonfmu3 wrote none: the host's 7s came back)
    assert lines[4] == "doStep 0 eventHandlingNeeded 0 terminateSimulation 0 earlyReturn 0 lastSuccessfulTime 0.5"
    fin = [2.0 * 0.5 + 0.1, 2.0 * 0.25 + 0.2, 2.0 * -0.5 + 0.3, 2.0 * 0.5 + 0.4]
    assert lines[5] == "getFloat64 0 " + " ".join(f"{x:.17g}" for x in fin)
    assert lines[6:] == ["getInt32 0 3", "terminate 0", "freed"]


def test_c_host_without_a_usable_python_gets_a_message_not_a_crash(host, unzipped3):
    unz = unzipped3["ArrayProbe3"]
    r = _run(host, unz, _token(unz), 1, libpython="/nonexistent/libpython3.11.so.1.0")
    assert r.returncode not in (0, 2) and r.returncode > 0, r.stdout + r.stderr  # loaded, refused, no signal
    assert "fmi3InstantiateCoSimulation failed: no Python interpreter: AUVCOSIM_LIBPYTHON names a library" in r.stdout
    assert "instantiate failed" in r.stdout
