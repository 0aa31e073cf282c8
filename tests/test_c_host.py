"""A host that is not Python: a small C program (tests/c_host.c, compiled with gcc) runs every FMU.

The program dlopens the FMU's binary (the C FMI layer with its python backend), instantiates,
sets parameters, steps, reads outputs, frees and returns from main. The layer loads and starts a
CPython itself (python_api.h): the one AUVCOSIM_LIBPYTHON names, else a libpython3.1x.so.1.0 the
dynamic loader finds, or the one already in the process; the host then gets that installation's
base interpreter (no virtual environment, no PYTHONPATH): the FMUs need only the standard library
and the code they bundle. The outputs must equal, bit for bit, the same calls made from this
Python process.
"""

import os
import shutil
import subprocess
import sysconfig
from pathlib import Path

import pytest
from fmpy import read_model_description
from layer_cases import SCENARIOS, Raw, start, steps

HERE = Path(__file__).resolve().parent
STEPS = 30
H = 1e-3


def libpython():
    """The running interpreter's shared libpython, or None."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    for name in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")):
        if name:
            path = Path(sysconfig.get_config_var("LIBDIR") or "", name)
            if path.is_file():
                return path
    return None


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    exe = tmp_path_factory.mktemp("chost") / "c_host"
    subprocess.run(
        ["gcc", "-O2", "-Wall", "-Wextra", "-Werror", "-o", str(exe), str(HERE / "c_host.c"), "-ldl", "-lm"],
        check=True,
        capture_output=True,
    )
    return exe


def host_args(c_host, unzip, name, steps=STEPS):
    md = read_model_description(unzip)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    params, inp, outs = SCENARIOS[name]
    return [
        str(c_host),
        str(Path(unzip, "binaries", "linux64", f"{name}.so")),
        md.guid,
        Path(unzip, "resources").as_uri(),
        str(steps),
        repr(H),
        str(vr[inp]),
        ",".join(str(vr[o]) for o in outs),
        ",".join(f"{vr[k]}={v!r}" for k, v in params.items()) or "-",
    ]


def bare_env():
    """The environment of a host that is not Python: no preloaded library, no Python variables."""
    drop = ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "AUVCOSIM_LIBPYTHON")
    return {k: v for k, v in os.environ.items() if k not in drop}


@pytest.mark.parametrize("how", ["AUVCOSIM_LIBPYTHON", "soname", "LD_PRELOAD"])
def test_a_c_host_steps_every_fmu_like_a_python_host(c_host, unzipped, how):
    """The layer finds the interpreter itself: named by AUVCOSIM_LIBPYTHON, found by its soname
    (libpython3.1x.so.1.0 on the loader's path), or already in the process (preloaded)."""
    lib = libpython()
    if lib is None:
        pytest.skip("this interpreter has no shared libpython (built without --enable-shared)")
    env = bare_env()
    if how == "AUVCOSIM_LIBPYTHON":
        env["AUVCOSIM_LIBPYTHON"] = str(lib)
    elif how == "LD_PRELOAD":
        env["LD_PRELOAD"] = str(lib)
    else:
        probe = subprocess.run(["ldconfig", "-p"], capture_output=True, text=True) if shutil.which("ldconfig") else None
        if probe is None or sysconfig.get_config_var("INSTSONAME") not in probe.stdout:
            pytest.skip("the running interpreter's libpython is not on the dynamic loader's path")
    for name, unzip in unzipped.items():
        proc = subprocess.run(host_args(c_host, unzip, name), capture_output=True, text=True, env=env, timeout=120)
        assert proc.returncode == 0, f"{name}: C host exited {proc.returncode}: {proc.stderr[-2000:]}"
        assert "corrupted" not in proc.stderr and "Fatal" not in proc.stderr, proc.stderr
        rows = [[float(x) for x in line.split()] for line in proc.stdout.splitlines()]
        raw = Raw(unzip)
        c = raw.instantiate(b"py")
        start(raw, c)
        expected = steps(raw, c, n=STEPS)
        raw.lib.fmi2FreeInstance(c)
        assert rows == expected, f"{name}: the C host's outputs differ from the Python host's"


@pytest.mark.parametrize(
    "lib, words",
    [
        ("/nonexistent/libpython3.11.so.1.0", "AUVCOSIM_LIBPYTHON names a library that does not load"),
        ("libm.so.6", "lacks Py_IsInitialized of the CPython stable ABI"),
    ],
)
def test_without_a_usable_python_instantiation_fails_with_a_message(c_host, unzipped, lib, words):
    """No interpreter: fmi2Instantiate returns NULL after a message of status fmi2Error saying why, no crash."""
    env = {**bare_env(), "AUVCOSIM_LIBPYTHON": lib}
    proc = subprocess.run(
        host_args(c_host, unzipped["RudderActuator"], "RudderActuator", 1),
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert proc.returncode == 1 and "fmi2Instantiate returned NULL" in proc.stderr, proc.stderr
    assert "fmi2Instantiate failed: " in proc.stderr and words in proc.stderr, proc.stderr
