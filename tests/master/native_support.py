"""Build the native (C) test FMU of ``native/native_fmu.c`` with gcc.

The FMU has no Python inside: the master must call it with the GIL released
(ctypes.CDLL). ``declare_dependencies=False`` omits the ``dependencies``
attribute of its outputs, as many native FMUs do (FMI 2.0 then means "may
depend on every input").
"""

from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "native" / "native_fmu.c"

# name, vr, causality, type, start (None for outputs)
VARIABLES = (
    ("k", 0, "parameter", "Real", "1.0"),
    ("x0", 1, "parameter", "Real", "0.0"),
    ("u", 2, "input", "Real", "0.0"),
    ("y", 3, "output", "Real", None),
    ("x", 4, "output", "Real", None),
    ("thread_log", 5, "parameter", "Integer", "0"),
    ("sleep_ms", 6, "parameter", "Integer", "0"),
    ("fail_at", 7, "parameter", "Real", "1e300"),
    ("steps", 8, "output", "Integer", None),
)


def compiler() -> str:
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (gcc) on this machine")
    return cc


def model_description(identifier: str, guid: str, declare_dependencies: bool) -> str:
    rows = []
    for name, vr, causality, typ, start in VARIABLES:
        attrs = f'name="{name}" valueReference="{vr}" causality="{causality}"'
        if causality == "parameter":
            attrs += ' variability="fixed" initial="exact"'
        elif typ == "Integer":
            attrs += ' variability="discrete"'
        start_attr = f' start="{start}"' if start is not None else ""
        rows.append(f"    <ScalarVariable {attrs}><{typ}{start_attr}/></ScalarVariable>")
    index = {v[0]: i + 1 for i, v in enumerate(VARIABLES)}
    deps = {"y": [index["u"]], "x": [], "steps": []}
    outputs = []
    for name in ("y", "x", "steps"):
        dep = f' dependencies="{" ".join(map(str, deps[name]))}"' if declare_dependencies else ""
        outputs.append(f'      <Unknown index="{index[name]}"{dep}/>')
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="2.0" modelName="{identifier}" guid="{guid}" '
        'variableNamingConvention="flat" numberOfEventIndicators="0">\n'
        f'  <CoSimulation modelIdentifier="{identifier}" canHandleVariableCommunicationStepSize="true"/>\n'
        "  <ModelVariables>\n" + "\n".join(rows) + "\n  </ModelVariables>\n"
        "  <ModelStructure>\n    <Outputs>\n" + "\n".join(outputs) + "\n    </Outputs>\n"
        "    <InitialUnknowns>\n" + "\n".join(outputs) + "\n    </InitialUnknowns>\n"
        "  </ModelStructure>\n</fmiModelDescription>\n"
    )


def build_native_fmu(dest: Path, identifier: str = "NativeGain", *, declare_dependencies: bool = True) -> Path:
    """Compile ``native_fmu.c`` into ``dest/<identifier>.fmu``."""
    dest.mkdir(parents=True, exist_ok=True)
    guid = "{" + f"native-{identifier}-0001" + "}"
    lib = dest / f"{identifier}.so"
    subprocess.run(
        [compiler(), "-O2", "-shared", "-fPIC", "-pthread", f'-DGUID="{guid}"', "-o", str(lib), str(SOURCE)],
        check=True,
        capture_output=True,
    )
    fmu = dest / f"{identifier}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", model_description(identifier, guid, declare_dependencies))
        zf.write(lib, f"binaries/linux64/{identifier}.so")
    lib.unlink()
    return fmu
