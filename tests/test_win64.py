"""The win64 checking layer, run under Wine with a do-nothing stand-in for pythonfmu's DLL.

pythonfmu's win64 DLL needs a Windows CPython, which this machine does not have; the stand-in
(tests/standin_pythonfmu.c) lets the layer's own Windows code run: finding and loading the DLL
beside itself, the GUID and fmuType checks, value references, the call sequence, the state format
check, forwarding. Skipped where Wine or MinGW-w64 is not installed (CI installs neither Wine).
"""

import os
import shutil
import subprocess
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from optional import wine
from test_shim import _with_encoder

from auvcosim.build import build_fmu

HERE = Path(__file__).resolve().parent
MINGW = "x86_64-w64-mingw32-gcc"


@pytest.mark.skipif(wine() is None or shutil.which(MINGW) is None, reason="Wine or MinGW-w64 is not installed")
def test_win64_layer_checks_and_forwards_under_wine(tmp_path):
    fmu = build_fmu("AuvHeadingPlant", tmp_path / "fmus", validate=False, patch=_with_encoder, platforms=("win64",))
    unzip = Path(extract(str(fmu.path), unzipdir=str(tmp_path / "unz")))
    binaries = unzip / "binaries" / "win64"
    subprocess.run(
        [MINGW, "-O2", "-w", "-shared", "-o", str(binaries / "AuvHeadingPlant_pythonfmu.dll"),
         str(HERE / "standin_pythonfmu.c")],
        check=True,
    )  # fmt: skip
    host = tmp_path / "win_host.exe"
    subprocess.run([MINGW, "-O2", "-Wall", "-Werror", "-o", str(host), str(HERE / "win_host.c")], check=True)
    md = read_model_description(str(unzip))
    env = {**os.environ, "WINEDEBUG": "-all", "WINEPREFIX": str(tmp_path / "wineprefix"), "WINEDLLOVERRIDES": ""}
    win = "Z:" + str(unzip).replace("/", "\\")
    proc = subprocess.run(
        [
            wine(),
            str(host),
            win + "\\binaries\\win64\\AuvHeadingPlant.dll",
            md.guid,
            "file:///Z:" + f"{unzip}/resources",
        ],
        capture_output=True,
        text=True,
        env=env,
        timeout=240,
    )
    out = proc.stdout.replace("\r", "")
    assert proc.returncode == 0, out + proc.stderr[-2000:]
    results = {k: v for k, _, v in (line.partition(" ") for line in out.splitlines() if not line.startswith("log "))}
    logs = [line for line in out.splitlines() if line.startswith("log ")]
    assert results["wrong_guid"] == "null" and results["model_exchange"] == "null"
    assert results["instantiate"] == "instance"
    assert results["setup"] == "0" and results["enter"] == "0" and results["exit"] == "0"
    assert results["step_before_init"] == "3"
    assert results["set_big_vr"] == "3" and results["get_vr0"] == "0" and results["step"] == "0"
    assert results["deserialize_garbage"] == "3 untouched"
    assert "done" in results
    text = "\n".join(logs)
    assert "GUID '{not-the-guid}' given" in text and md.guid in text
    assert "value reference 2147483658 is not a Real variable of AuvHeadingPlant" in text
    assert "bad magic 'garb'" in text
