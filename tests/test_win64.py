"""The win64 C FMI layer of the pythonfmu FMUs, run under Wine.

There is no Windows CPython on this machine, so what runs is the layer's own Windows code up to the
interpreter: loading the DLL, the GUID and fmuType checks, the resources check, and the search for
an interpreter (python_api.c: the process's python3XX.dll, AUVCOSIM_LIBPYTHON, then python314.dll
... python310.dll by name), which must end in a NULL instance with a message saying what was looked
for, never a crash. The layer's checks after instantiation are the same C code as on Linux, and run
under Wine behind the native backend in tests/native. Skipped where Wine or MinGW-w64 is not
installed.

The pin that keeps the DLL loaded while instances exist (instance.c, as -z nodelete on Linux) is
taken in the first instantiation that passes the GUID and resources checks, before the interpreter is
looked for, so it is checked here too: the DLL loaded and freed unused is unloaded, the DLL freed after
that (failed) instantiation stays loaded.
"""

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from fmpy import read_model_description
from optional import wine

HERE = Path(__file__).resolve().parent
MINGW = "x86_64-w64-mingw32-gcc"


@pytest.mark.skipif(wine() is None or shutil.which(MINGW) is None, reason="Wine or MinGW-w64 is not installed")
def test_win64_layer_checks_and_reports_a_missing_interpreter_under_wine(
    tmp_path, fmu_platforms, unzipped, wine_prefix
):
    assert "win64" in fmu_platforms, "MinGW-w64 is installed, yet the session's FMUs have no win64 binaries"
    unzip = Path(unzipped["AuvHeadingPlant"])  # the session's build (with MinGW-w64: its win64 DLL too)
    host = tmp_path / "win_host.exe"
    subprocess.run([MINGW, "-O2", "-Wall", "-Werror", "-o", str(host), str(HERE / "win_host.c")], check=True)
    md = read_model_description(str(unzip))
    base = {k: v for k, v in os.environ.items() if k != "AUVCOSIM_LIBPYTHON"}
    base.update(WINEDEBUG="-all", WINEPREFIX=str(wine_prefix), WINEDLLOVERRIDES="")
    win = "Z:" + str(unzip).replace("/", "\\")
    args = [wine(), str(host), win + "\\binaries\\win64\\AuvHeadingPlant.dll", md.guid, f"file:///Z:{unzip}/resources"]
    for env, words in (
        (base, ("no Python interpreter", "python310.dll", "python314.dll", "AUVCOSIM_LIBPYTHON")),
        (
            {**base, "AUVCOSIM_LIBPYTHON": "C:\\nowhere\\python311.dll"},
            ("AUVCOSIM_LIBPYTHON names a library that does not load", "python311.dll"),
        ),
    ):
        proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=240)
        out = proc.stdout.replace("\r", "")
        assert proc.returncode == 0, out + proc.stderr[-2000:]
        results = {
            k: v for k, _, v in (line.partition(" ") for line in out.splitlines() if not line.startswith("log "))
        }
        logs = [line for line in out.splitlines() if line.startswith("log ")]
        assert results["wrong_guid"] == "null" and results["model_exchange"] == "null"
        assert results["instantiate"] == "null" and "done" in results
        assert results["loaded_after_free_unused"] == "no", "FreeLibrary does not unload: the pin check is void"
        assert results["loaded_after_free"] == "yes", "the DLL is not pinned after its first instantiation"
        text = "\n".join(logs)
        assert "GUID '{not-the-guid}' given" in text and md.guid in text
        assert "fmi2ModelExchange" in text
        (failed,) = [line for line in logs if "fmi2Instantiate failed" in line]
        assert failed.startswith("log win 3 ") and all(w in failed for w in words), failed
