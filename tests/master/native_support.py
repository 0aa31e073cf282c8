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
    ("abort_at", 9, "parameter", "Real", "1e300"),
    ("hang_at", 10, "parameter", "Real", "1e300"),
    ("u2", 11, "input", "Real", "0.0"),
    ("warn_at", 12, "parameter", "Real", "1e300"),
    ("fail_status", 13, "parameter", "Integer", "3"),
    ("get_fail_at", 14, "parameter", "Real", "1e300"),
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
    deps = {"y": [index["u"], index["u2"]], "x": [], "steps": []}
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


# ----------------------------------------------------------------------------- FMI 1.0 and FMI 3.0

SOURCE1 = HERE / "native" / "native_fmi1.c"
SOURCE3 = HERE / "native" / "native_fmi3.c"


def _compile(source: Path, lib: Path, defines: list[str]) -> None:
    subprocess.run(
        [compiler(), "-O2", "-shared", "-fPIC", *defines, "-o", str(lib), str(source)],
        check=True,
        capture_output=True,
    )


def build_native_fmi1(dest: Path, identifier: str = "NativeFmi1") -> Path:
    """Compile ``native/native_fmi1.c`` into an FMI 1.0 Co-Simulation FMU ``dest/<identifier>.fmu``."""
    dest.mkdir(parents=True, exist_ok=True)
    guid = "{" + f"native1-{identifier}-0001" + "}"
    lib = dest / f"{identifier}.so"
    _compile(SOURCE1, lib, [f'-DGUID="{guid}"', f"-DMODEL_IDENTIFIER={identifier}"])
    xml = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="1.0" modelName="{identifier}" modelIdentifier="{identifier}" '
        f'guid="{guid}" numberOfContinuousStates="0" numberOfEventIndicators="0">\n'
        "  <ModelVariables>\n"
        '    <ScalarVariable name="k" valueReference="0" variability="parameter"><Real start="1.0"/>'
        "</ScalarVariable>\n"
        '    <ScalarVariable name="u" valueReference="1" causality="input"><Real start="0.0"/></ScalarVariable>\n'
        '    <ScalarVariable name="y" valueReference="2" causality="output"><Real/></ScalarVariable>\n'
        '    <ScalarVariable name="x" valueReference="3" causality="output"><Real/></ScalarVariable>\n'
        '    <ScalarVariable name="flag" valueReference="0" causality="input"><Boolean start="false"/>'
        "</ScalarVariable>\n"
        '    <ScalarVariable name="nflag" valueReference="1" causality="output"><Boolean/></ScalarVariable>\n'
        '    <ScalarVariable name="n" valueReference="0" causality="output" variability="discrete"><Integer/>'
        "</ScalarVariable>\n"
        "  </ModelVariables>\n"
        '  <Implementation><CoSimulation_StandAlone><Capabilities canHandleVariableCommunicationStepSize="true"/>'
        "</CoSimulation_StandAlone></Implementation>\n"
        "</fmiModelDescription>\n"
    )
    fmu = dest / f"{identifier}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", xml)
        zf.write(lib, f"binaries/linux64/{identifier}.so")
    lib.unlink()
    return fmu


def build_native_fmi3(dest: Path, identifier: str = "NativeFmi3") -> Path:
    """Compile ``native/native_fmi3.c`` into an FMI 3.0 Co-Simulation FMU ``dest/<identifier>.fmu``."""
    dest.mkdir(parents=True, exist_ok=True)
    token = "{" + f"native3-{identifier}-0001" + "}"
    lib = dest / f"{identifier}.so"
    _compile(SOURCE3, lib, [f'-DTOKEN="{token}"'])
    xml = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<fmiModelDescription fmiVersion="3.0" modelName="{identifier}" instantiationToken="{token}">\n'
        f'  <CoSimulation modelIdentifier="{identifier}" canHandleVariableCommunicationStepSize="true"/>\n'
        "  <ModelVariables>\n"
        '    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>\n'
        '    <Float64 name="k" valueReference="1" causality="parameter" variability="fixed" start="2"/>\n'
        '    <Float64 name="u" valueReference="2" causality="input" start="0"/>\n'
        '    <Float64 name="y" valueReference="3" causality="output"><Dimension start="3"/></Float64>\n'
        '    <Float64 name="v" valueReference="4" causality="input" start="0.5 0 0"><Dimension start="3"/>'
        "</Float64>\n"
        '    <Float64 name="s" valueReference="5" causality="output"/>\n'
        '    <Int32 name="n" valueReference="6" causality="output" variability="discrete"/>\n'
        '    <Boolean name="b" valueReference="7" causality="input" variability="discrete" start="false"/>\n'
        '    <Boolean name="nb" valueReference="8" causality="output" variability="discrete"/>\n'
        '    <Float32 name="z" valueReference="9" causality="output"/>\n'
        '    <Float64 name="x" valueReference="10" causality="output"/>\n'
        "  </ModelVariables>\n"
        "  <ModelStructure>\n"
        '    <Output valueReference="3" dependencies="2"/>\n'
        '    <Output valueReference="5" dependencies="4"/>\n'
        '    <Output valueReference="6" dependencies=""/>\n'
        '    <Output valueReference="8" dependencies="7"/>\n'
        '    <Output valueReference="9" dependencies="2"/>\n'
        '    <Output valueReference="10" dependencies=""/>\n'
        "  </ModelStructure>\n"
        "</fmiModelDescription>\n"
    )
    fmu = dest / f"{identifier}.fmu"
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("modelDescription.xml", xml)
        zf.write(lib, f"binaries/x86_64-linux/{identifier}.so")
    lib.unlink()
    return fmu
