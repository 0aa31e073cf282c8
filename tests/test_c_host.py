"""A host that is not Python: a small C program (tests/c_host.c, compiled with gcc) runs every FMU.

The program dlopens the FMU's binary (the checking layer, which loads pythonfmu's library),
instantiates, sets parameters, steps, reads outputs, frees and returns from main. pythonfmu
embeds CPython, so the host runs with LD_PRELOAD of the running interpreter's shared libpython
and then gets that installation's base interpreter (no virtual environment, no PYTHONPATH):
the FMUs need only the standard library and the code they bundle. The outputs must equal,
bit for bit, the same calls made from this Python process.
"""

import os
import shutil
import subprocess
import sysconfig
from pathlib import Path

import pytest
from fmpy import read_model_description
from shim_cases import SCENARIOS, Raw, start, steps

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


def test_a_c_host_steps_every_fmu_like_a_python_host(c_host, unzipped):
    lib = libpython()
    if lib is None:
        pytest.skip("this interpreter has no shared libpython (built without --enable-shared): nothing to LD_PRELOAD")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env["LD_PRELOAD"] = str(lib)
    for name, unzip in unzipped.items():
        md = read_model_description(unzip)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        params, inp, outs = SCENARIOS[name]
        args = [
            str(c_host),
            str(Path(unzip, "binaries", "linux64", f"{name}.so")),
            md.guid,
            Path(unzip, "resources").as_uri(),
            str(STEPS),
            repr(H),
            str(vr[inp]),
            ",".join(str(vr[o]) for o in outs),
            ",".join(f"{vr[k]}={v!r}" for k, v in params.items()) or "-",
        ]
        proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=120)
        assert proc.returncode == 0, f"{name}: C host exited {proc.returncode}: {proc.stderr[-2000:]}"
        assert "corrupted" not in proc.stderr and "Fatal" not in proc.stderr, proc.stderr
        rows = [[float(x) for x in line.split()] for line in proc.stdout.splitlines()]
        raw = Raw(unzip)
        c = raw.instantiate(b"py")
        start(raw, c)
        expected = steps(raw, c, n=STEPS)
        raw.lib.fmi2FreeInstance(c)
        assert rows == expected, f"{name}: the C host's outputs differ from the Python host's"


def test_without_libpython_the_c_host_is_told_what_to_preload(c_host, unzipped):
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME")}
    unzip = unzipped["RudderActuator"]
    md = read_model_description(unzip)
    args = [
        str(c_host),
        str(Path(unzip, "binaries", "linux64", "RudderActuator.so")),
        md.guid,
        Path(unzip, "resources").as_uri(),
        "1",
        "0.001",
        "0",
        "3",
        "-",
    ]
    proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=60)
    assert proc.returncode == 1 and "fmi2Instantiate returned NULL" in proc.stderr
    assert "undefined symbol" in proc.stderr and "LD_PRELOAD=<path to libpython3.X.so>" in proc.stderr
