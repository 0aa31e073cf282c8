"""The build: the C FMI layer inside each FMU, GUIDs and archive bytes that depend on content only."""

import hashlib
import os
import random
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import pythonfmu
from fmpy import read_model_description, simulate_fmu

from auvcosim import build
from auvcosim.build import FMU_SOURCES, ROOT, BuildError, build_fmu
from auvcosim.fmi import layer

PYENV = Path(os.environ.get("PYENV_ROOT") or Path.home() / ".pyenv") / "versions"
FMI2_CS = set(
    "fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate fmi2FreeInstance fmi2SetupExperiment "
    "fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate fmi2Reset fmi2GetReal fmi2GetInteger "
    "fmi2GetBoolean fmi2GetString fmi2SetReal fmi2SetInteger fmi2SetBoolean fmi2SetString fmi2GetFMUstate "
    "fmi2SetFMUstate fmi2FreeFMUstate fmi2SerializedFMUstateSize fmi2SerializeFMUstate fmi2DeSerializeFMUstate "
    "fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives fmi2DoStep "
    "fmi2CancelStep fmi2GetStatus fmi2GetRealStatus fmi2GetIntegerStatus fmi2GetBooleanStatus "
    "fmi2GetStringStatus".split()
)
PYTHONFMU_BINARIES = Path(pythonfmu.__file__).parent / "resources" / "binaries"


def _interpreter(version):
    exe = PYENV / version / "bin" / "python"
    return exe if exe.is_file() else None


def test_fmus_built_by_three_interpreters_are_byte_identical(fmu_dir, fmu_platforms, tmp_path):
    """CPython 3.10 and 3.13 (pyenv) build the same bytes as the running interpreter.

    The other interpreters run build_all with PYTHONPATH (the project's src and pythonfmu, which
    is pure Python apart from its shipped binaries); validation (fmpy) stays with this one. One of
    them that is the running interpreter's own installation (CI runs the suite on these two) built
    ``fmu_dir`` already, so it is not run a second time: the other is compared with its bytes.
    """
    others = {v: _interpreter(v) for v in ("3.10.13", "3.13.0")}
    missing = [v for v, exe in others.items() if exe is None]
    if missing:
        pytest.skip(f"pyenv interpreter(s) {', '.join(missing)} not installed under {PYENV}")
    running = Path(sys.base_prefix).resolve()
    others = {v: exe for v, exe in others.items() if (PYENV / v).resolve() != running}
    path_dir = tmp_path / "path"
    path_dir.mkdir()
    (path_dir / "pythonfmu").symlink_to(Path(pythonfmu.__file__).parent)
    for info in Path(pythonfmu.__file__).parent.parent.glob("pythonfmu-*.dist-info"):  # its LICENSE, bundled
        (path_dir / info.name).symlink_to(info)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), str(path_dir)])
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    env["AUVCOSIM_FMU_PLATFORMS"] = ",".join(fmu_platforms)
    for version, exe in others.items():
        out = tmp_path / version
        code = "import sys; from auvcosim.build import build_all; build_all(sys.argv[1], validate=False, log=print)"
        proc = subprocess.run([str(exe), "-c", code, str(out)], env=env, capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, f"build under {version} failed: {proc.stderr[-2000:]}"
        for name in FMU_SOURCES:
            ours = (fmu_dir / f"{name}.fmu").read_bytes()
            theirs = (out / f"{name}.fmu").read_bytes()
            assert theirs == ours, f"{name}.fmu built by CPython {version} differs from {sys.version.split()[0]}'s"


def test_guid_depends_on_content_not_on_entry_order():
    entries = [(f"resources/f{i}.py", bytes([i]) * i) for i in range(20)]
    shuffled = entries[:]
    random.Random(1).shuffle(shuffled)
    assert build._guid(entries, b"x") == build._guid(shuffled, b"x")
    assert build._guid(entries, b"x") != build._guid(entries, b"y")  # the layer's source is part of it
    assert build._guid(entries[:-1] + [("resources/f19.py", b"changed")], b"x") != build._guid(entries, b"x")


def test_guid_covers_every_entry_except_the_layer_and_is_compiled_into_it(fmu_dir, fmu_platforms):
    placeholder = "{00000000-0000-0000-0000-000000000000}"
    for name in FMU_SOURCES:
        with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as z:
            entries = {i.filename: z.read(i.filename) for i in z.infolist()}
        guid = read_model_description(str(fmu_dir / f"{name}.fmu")).guid
        libs = {f"binaries/{p}/{layer.library_name(name, p)}" for p in fmu_platforms}
        rest = [
            (k, v.replace(guid.encode(), placeholder.encode()).rstrip(b"\n") if k == "modelDescription.xml" else v)
            for k, v in entries.items()
            if k not in libs
        ]
        assert build._guid(rest, layer.source_digest()) == guid, name
        for s in libs:
            assert guid.encode() in entries[s], f"{name}: {s} does not carry the GUID"


def test_archive_has_the_c_layer_and_not_pythonfmus_wrapper(fmu_dir, fmu_platforms):
    """binaries/ holds the C FMI layer only: pythonfmu's C++ wrapper is neither shipped nor needed."""
    originals = {
        (PYTHONFMU_BINARIES / "linux64" / "libpythonfmu-export.so").read_bytes(),
        (PYTHONFMU_BINARIES / "win64" / "pythonfmu-export.dll").read_bytes(),
    }
    magic = {"linux64": b"\x7fELF", "win64": b"MZ"}
    for name in FMU_SOURCES:
        with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as z:
            binaries = sorted(n for n in z.namelist() if n.startswith("binaries/"))
            assert binaries == sorted(f"binaries/{p}/{layer.library_name(name, p)}" for p in fmu_platforms), name
            for p in fmu_platforms:
                data = z.read(f"binaries/{p}/{layer.library_name(name, p)}")
                assert data[: len(magic[p])] == magic[p] and data not in originals
            assert not [n for n in z.namelist() if "pythonfmu-export" in n or "cppfmu" in n.lower()], name


@pytest.mark.skipif(shutil.which("nm") is None, reason="binutils' nm is not installed")
def test_linux_layer_exports_exactly_the_fmi2_cosimulation_api_and_needs_only_libc(unzipped):
    """The pythonfmu FMUs' Linux library: the FMI 2.0 API, no libpython or libstdc++ (Python's functions are
    found at run time), libc, libdl and libm only, with symbol versions no newer than GLIBC_2.17."""
    readelf = shutil.which("readelf")
    for name, unzip in unzipped.items():
        lib = Path(unzip, "binaries", "linux64", f"{name}.so")
        defined = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True, check=True)
        exported = {line.split()[-1] for line in defined.stdout.splitlines() if " T " in line}
        assert exported == FMI2_CS, name
        undefined = subprocess.run(["nm", "-D", "--undefined-only", str(lib)], capture_output=True, text=True)
        assert not [s for s in undefined.stdout.split() if s.startswith(("Py", "_Py", "_Z"))], undefined.stdout
        versions = set(subprocess.run(["objdump", "-T", str(lib)], capture_output=True, text=True).stdout.split())
        glibc = sorted(v for v in versions if v.startswith("(GLIBC_") or v.startswith("GLIBC_"))
        newest = max(tuple(int(x) for x in v.strip("()").split("_")[1].split(".")) for v in glibc)
        assert newest <= (2, 17), f"{name}: the library needs glibc {newest}, more than 2.17"
        if readelf is not None:
            dyn = subprocess.run([readelf, "-d", "-W", str(lib)], capture_output=True, text=True, check=True).stdout
            needed = set(re.findall(r"\(NEEDED\).*\[(.+)\]", dyn))
            assert needed <= {"libc.so.6", "libdl.so.2", "libm.so.6"}, (name, needed)
            assert "NODELETE" in dyn, f"{name}: the library must stay loaded while instances exist (-z nodelete)"


@pytest.mark.skipif(shutil.which("x86_64-w64-mingw32-objdump") is None, reason="MinGW-w64 binutils not installed")
def test_win64_layer_exports_the_fmi2_api_and_imports_only_system_dlls(unzipped):
    for name, unzip in unzipped.items():
        lib = Path(unzip, "binaries", "win64", f"{name}.dll")
        dump = subprocess.run(["x86_64-w64-mingw32-objdump", "-p", str(lib)], capture_output=True, text=True).stdout
        table = dump.split("[Ordinal/Name Pointer] Table", 1)[1]
        exported = {line.split()[-1] for line in table.splitlines() if line.strip().startswith("[")}
        assert exported == FMI2_CS, name
        dlls = {line.split()[-1] for line in dump.splitlines() if "DLL Name:" in line}
        assert dlls == {"KERNEL32.dll", "msvcrt.dll"}, dlls
        assert b"python310.dll" in lib.read_bytes()  # the interpreter is found at run time (python_api.c)


def test_layer_table_matches_the_model_description(unzipped):
    for name, unzip in unzipped.items():
        md = read_model_description(unzip)
        md_bytes = Path(unzip, "modelDescription.xml").read_bytes()
        module = Path(unzip, "resources", "slavemodule.txt").read_text().strip()
        spec = layer.spec_from_model_description(md_bytes, f"{name}:x", False, module, name)
        assert spec.guid == md.guid and spec.model_identifier == name and spec.fmi == 2
        assert [(v.name, v.type, v.kind) for v in spec.variables] == [
            (v.name, v.type, v.causality) for v in sorted(md.modelVariables, key=lambda v: v.valueReference)
        ]
        source = layer.table_source(spec)
        assert f'NB_GUID[] = "{md.guid}"' in source and f'NB_PY_MODULE[] = "{module}"' in source
        assert "NB_OPS = &nb_python_ops" in source


def test_a_missing_compiler_stops_the_build_naming_it(tmp_path, monkeypatch):
    empty = tmp_path / "bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    monkeypatch.delenv("CC", raising=False)
    with pytest.raises(BuildError) as err:
        build_fmu("AuvHeadingPlant", tmp_path / "out", validate=False, platforms=("linux64",))
    assert "no C compiler for linux64 ('gcc' or 'cc' not found" in str(err.value)
    assert "apt-get install gcc" in str(err.value)
    with pytest.raises(BuildError) as err:
        build_fmu("AuvHeadingPlant", tmp_path / "out", validate=False, platforms=("win64",))
    assert "x86_64-w64-mingw32-gcc" in str(err.value) and "gcc-mingw-w64-x86-64" in str(err.value)
    assert not (tmp_path / "out").exists()


def test_platforms_can_be_chosen_and_a_bad_choice_is_named(tmp_path, monkeypatch):
    monkeypatch.setenv("AUVCOSIM_FMU_PLATFORMS", "linux64")
    fmu = build_fmu("RudderActuator", tmp_path)  # validated by fmpy
    with zipfile.ZipFile(fmu.path) as z:
        assert not [n for n in z.namelist() if n.startswith("binaries/win64")]
    assert fmu.platforms == ("linux64",)
    monkeypatch.setenv("AUVCOSIM_FMU_PLATFORMS", "linux64,macos")
    with pytest.raises(BuildError, match="macos.* is not a platform"):
        build_fmu("RudderActuator", tmp_path)


def test_simulate_fmu_runs_every_fmu_with_its_defaults(fmu_dir):
    for name in FMU_SOURCES:
        result = simulate_fmu(str(fmu_dir / f"{name}.fmu"), stop_time=0.01, step_size=1e-3, output_interval=1e-3)
        assert len(result) == 11 and result["time"][-1] == pytest.approx(0.01), name


def test_layer_binary_is_the_same_for_the_same_sources(fmu_dir, fmu_platforms, tmp_path):
    """Recompiling in a fresh process (no object cache) gives the same bytes."""
    code = (
        "import sys, hashlib; from auvcosim.build import build_fmu; "
        f"f = build_fmu('ClimbGuidance', sys.argv[1], validate=False, platforms={fmu_platforms!r}); "
        "print(*[f.layer[p] for p in f.platforms])"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, check=True, cwd=ROOT
    )
    ext = {"linux64": "so", "win64": "dll"}
    with zipfile.ZipFile(fmu_dir / "ClimbGuidance.fmu") as z:
        expect = [hashlib.sha256(z.read(f"binaries/{p}/ClimbGuidance.{ext[p]}")).hexdigest() for p in fmu_platforms]
    assert proc.stdout.split() == expect
