"""The native C layer under AddressSanitizer and UndefinedBehaviorSanitizer: tests/native/c_hostile.c,
compiled with the heading plant's sources, makes hostile calls (NULL arrays, unknown references, bad
GUID and resources, refused parameters, NaN inputs, truncated and altered states, freed handles) and
checks each status; the sanitizers stop the process on any invalid access, leak or undefined behaviour."""

import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest

from auvcosim.native.build import c_sources, native_id

HERE = Path(__file__).resolve().parent


def test_hostile_calls_under_address_and_undefined_behaviour_sanitizers(native_dir, tmp_path):
    import re

    cc = shutil.which("gcc")
    if cc is None:
        pytest.skip("gcc is not installed")
    nid = native_id("AuvHeadingPlant")
    with zipfile.ZipFile(native_dir / "native" / "fmus" / f"{nid}.fmu") as z:
        z.extractall(tmp_path / "fmu")
    src = tmp_path / "fmu" / "sources"
    exe = tmp_path / "hostile"
    flags = ["-std=c99", "-g", "-O1", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]
    cmd = [cc, *flags, "-include", "glibc_compat.h", "-I", ".", *c_sources("AuvHeadingPlant"),
           str(HERE / "c_hostile.c"), "-o", str(exe), "-lm"]  # fmt: skip
    built = subprocess.run(cmd, cwd=src, capture_output=True, text=True)
    if built.returncode != 0 and "sanitize" in built.stderr:
        pytest.skip(f"the sanitizers are not available: {built.stderr.strip()[-300:]}")
    assert built.returncode == 0, built.stderr[-3000:]
    md = (tmp_path / "fmu" / "modelDescription.xml").read_text("utf-8")
    guid = re.search(r'guid="([^"]+)"', md).group(1)
    env = {
        "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0",
        "UBSAN_OPTIONS": "print_stacktrace=1",
        "PATH": "/usr/bin:/bin",
    }
    run = subprocess.run([str(exe), guid, (tmp_path / "fmu" / "resources").as_uri()], capture_output=True, text=True,
                         env=env, timeout=300)  # fmt: skip
    assert run.returncode == 0, run.stderr[-4000:]
    assert "ERROR: AddressSanitizer" not in run.stderr and "runtime error" not in run.stderr
