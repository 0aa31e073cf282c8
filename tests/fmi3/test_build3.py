"""The FMI 3.0 build: validation, reproducibility, the model description it writes, run-time behaviour."""

import math
import subprocess
import sys
import textwrap
import zipfile

import pytest
from conftest import FIXTURES
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from fmu3_util import Instance3

from auvcosim.build import BuildError
from auvcosim.build3 import build_fmu3

DEG_PER_RAD = 180 / math.pi
PROBE = FIXTURES / "ArrayProbe3" / "ArrayProbe3.py"


def test_every_fmi3_fmu_validates_with_no_problem(fmi3_dir):
    fmus = sorted(fmi3_dir.glob("*.fmu"))
    assert [p.stem for p in fmus] == ["ArrayProbe3", "EmptyController3"]
    for p in fmus:
        assert validate_fmu(str(p)) == [], p.name


def test_two_fmi3_builds_are_byte_identical(fmi3_dir, tmp_path):
    again = build_fmu3("ArrayProbe3", tmp_path, validate=False, script=PROBE)
    assert again.path.read_bytes() == (fmi3_dir / "ArrayProbe3.fmu").read_bytes()


def test_token_follows_the_content(fmi3_dir, tmp_path):
    folder = tmp_path / "ArrayProbe3"
    folder.mkdir()
    (folder / "readme.md").write_text((PROBE.parent / "readme.md").read_text())
    (folder / "ArrayProbe3.py").write_text(PROBE.read_text().replace("Gain from cmd to fin", "Gain (changed)"))
    changed = build_fmu3("ArrayProbe3", tmp_path / "out", validate=False, script=folder / "ArrayProbe3.py")
    md_old = read_model_description(str(fmi3_dir / "ArrayProbe3.fmu"))
    md_new = read_model_description(str(changed.path))
    assert md_new.guid == changed.token != md_old.guid
    assert md_old.guid.startswith("{") and len(md_old.guid) == 38


def test_model_description_states_units_arrays_bounds_and_dependencies(fmi3_dir):
    md = read_model_description(str(fmi3_dir / "ArrayProbe3.fmu"))
    assert md.fmiVersion == "3.0" and md.generationDateAndTime is None
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate  # fmpy spells them so
    v = {x.name: x for x in md.modelVariables}
    # value references: the spec's order, time after the last variable
    names = ("cmd", "k", "offsets", "mode", "flag", "fin", "total", "steps", "k_out", "time")
    assert [v[n].valueReference for n in names] == list(range(10))
    assert v["time"].causality == "independent" and v["time"].unit == "s"
    assert v["fin"].type == "Float64" and v["fin"].shape == (4,) and v["cmd"].shape == (3,)
    assert v["mode"].type == "Int32" and v["flag"].type == "Boolean"
    assert v["cmd"].unit == "rad" and v["cmd"].displayUnit == "deg"
    assert (float(v["cmd"].min), float(v["cmd"].max)) == (-1.0, 1.0)
    assert (int(v["mode"].min), int(v["mode"].max)) == (0, 3)
    assert v["offsets"].start == "0.1 0.2 0.3 0.4" and v["k"].start == "2.0"
    rad = next(u for u in md.unitDefinitions if u.name == "rad")
    assert rad.baseUnit.rad == 1
    assert [(d.name, d.factor, d.offset) for d in rad.displayUnits] == [("deg", DEG_PER_RAD, 0.0)]
    outs = {o.variable.name: sorted(d.name for d in o.dependencies) for o in md.outputs}
    assert outs == {"fin": [], "total": ["cmd"], "steps": [], "k_out": []}
    init = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.initialUnknowns}
    assert init == {"fin": ["k", "offsets"], "total": ["cmd"], "steps": [], "k_out": ["k"]}
    for name in v:
        assert v[name].description, name


def test_archive_has_documentation_and_no_timestamps(fmi3_dir):
    with zipfile.ZipFile(fmi3_dir / "ArrayProbe3.fmu") as z:
        names = z.namelist()
        assert names == sorted(names)
        assert {i.date_time for i in z.infolist()} == {(1980, 1, 1, 0, 0, 0)}
        doc = z.read("documentation/index.html").decode()
        xml = z.read("modelDescription.xml").decode()
    assert "binaries/x86_64-linux/ArrayProbe3.so" in names
    assert "<tr><td>fin</td><td>output</td><td>continuous</td><td>Float64[4]</td>" in doc
    assert "generationDateAndTime" not in xml


def test_arrays_and_feedthrough_through_fmpy(unzipped3):
    inst = Instance3(unzipped3["ArrayProbe3"], params={"k": 3.0})
    inst.exit_init()
    assert inst.get("fin") == pytest.approx([0.1, 0.2, 0.3, 0.4], abs=0.0)
    inst.set("cmd", [0.25, -0.5, 0.125])
    assert inst.get("total") == 0.25 - 0.5 + 0.125  # feedthrough: visible before the step
    assert inst.get("fin") == [0.1, 0.2, 0.3, 0.4]  # no feedthrough: unchanged until the step
    inst.step(0.0, 0.01)
    assert inst.get("fin") == [3.0 * 0.25 + 0.1, 3.0 * -0.5 + 0.2, 3.0 * 0.125 + 0.3, 3.0 * 0.25 + 0.4]
    assert inst.get("steps") == 1 and inst.get("time") == 0.01
    # several value references at once: cmd (3 values) then total
    got = inst.fmu.getFloat64([0, 6], nValues=4)
    assert list(got) == [0.25, -0.5, 0.125, 0.25 - 0.5 + 0.125]
    assert inst.messages == []
    inst.free()


def test_bad_value_references_are_refused_and_logged(unzipped3):
    """The C layer refuses each bad call with fmi3Error and a message naming what is wrong; nothing changes."""
    inst = Instance3(unzipped3["ArrayProbe3"])
    inst.exit_init()
    inst.set("cmd", [0.1, 0.2, 0.3])
    for call in (
        lambda: inst.fmu.getFloat64([99]),
        lambda: inst.fmu.getFloat64([3]),  # mode is Int32
        lambda: inst.fmu.setFloat64([0], [1.0, 2.0]),  # cmd needs 3 values
        lambda: inst.fmu.setFloat64([1, 9], [5.0, 1.0]),  # k (a parameter) and time: refused as a whole
    ):
        with pytest.raises(FMICallException, match="status 3"):
            call()
    assert inst.get("cmd") == [0.1, 0.2, 0.3] and inst.get("k") == 2.0 and inst.get("time") == 0.0
    msgs = [m for _, m in inst.messages]
    assert "value reference 99 is not a variable of ArrayProbe3" in msgs[0]
    assert "value reference 3 is the Int32 variable 'mode', not a Float64 variable" in msgs[1]
    assert "the 1 value references have 3 values, nValues = 2" in msgs[2]
    assert "value reference 1 (Float64 variable 'k') may not be set in step mode" in msgs[3]
    assert {s for s, _ in inst.messages} == {3}  # fmi3Error
    inst.step(0.0, 0.01)  # the instance stays usable
    assert inst.get("steps") == 1
    inst.free()


def test_state_round_trip_is_bit_identical(unzipped3):
    inst = Instance3(unzipped3["ArrayProbe3"], params={"k": 1.7})
    inst.exit_init()

    def run(k0):
        out = []
        for k in range(k0, k0 + 5):
            inst.set("cmd", [math.sin(k), math.cos(k), 0.1 * k])
            inst.step(0.01 * k, 0.01)
            out.append(inst.get("fin") + [inst.get("steps")])
        return out

    run(0)
    saved = inst.fmu.getFMUState()
    blob = inst.fmu.serializeFMUState(saved)
    first = run(5)
    inst.fmu.setFMUState(saved)
    second = run(5)
    inst.fmu.setFMUState(inst.fmu.deserializeFMUState(blob))
    third = run(5)
    inst.fmu.freeFMUState(saved)
    assert first == second == third
    inst.free()


def test_build_refuses_a_script_without_the_class_pythonfmu3_finds(tmp_path):
    (tmp_path / "readme.md").write_text("x")
    (tmp_path / "Bad3.py").write_text("class Bad3(object):\n    pass\n")
    with pytest.raises(BuildError, match=r"Bad3: .* must declare 'class Bad3\(\.\.\. Fmi3Slave \.\.\.\):'"):
        build_fmu3("Bad3", tmp_path / "out", script=tmp_path / "Bad3.py")
    with pytest.raises(BuildError, match="unknown FMI 3.0 FMU"):
        build_fmu3("Nope", tmp_path / "out")


# Loads the FMU's library with ctypes in an isolated interpreter (python -I: no site-packages, so
# neither numpy nor fmpy) and steps it: the FMU needs only the standard library at run time.
_BARE_HOST = textwrap.dedent(
    r"""
    import ctypes, sys
    unz, ident = sys.argv[1], sys.argv[2]
    lib = ctypes.CDLL(f"{unz}/binaries/x86_64-linux/{ident}.so")
    LOG = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)
    log = LOG(lambda env, status, cat, msg: print("log", status, msg.decode()))
    lib.fmi3InstantiateCoSimulation.restype = ctypes.c_void_p
    lib.fmi3InstantiateCoSimulation.argtypes = [ctypes.c_char_p] * 3 + [ctypes.c_bool] * 4 + [
        ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p, LOG, ctypes.c_void_p]
    token = open(f"{unz}/modelDescription.xml").read().split('instantiationToken="')[1].split('"')[0]
    inst = lib.fmi3InstantiateCoSimulation(b"bare", token.encode(), f"{unz}/resources/".encode(),
                                           False, False, False, False, None, 0, None, log, None)
    assert inst, "instantiation failed"
    c = ctypes.c_void_p(inst)
    lib.fmi3EnterInitializationMode.argtypes = [ctypes.c_void_p, ctypes.c_bool, ctypes.c_double,
                                                ctypes.c_double, ctypes.c_bool, ctypes.c_double]
    print("enter", lib.fmi3EnterInitializationMode(c, False, 0.0, 0.0, False, 0.0))
    print("exit", lib.fmi3ExitInitializationMode(c))
    vr = (ctypes.c_uint32 * 1)(0)
    vals = (ctypes.c_double * 3)(0.5, 0.25, -0.5)
    print("set", lib.fmi3SetFloat64(c, vr, ctypes.c_size_t(1), vals, ctypes.c_size_t(3)))
    b = [ctypes.c_bool(False) for _ in range(3)]
    last = ctypes.c_double(0.0)
    lib.fmi3DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool] + [ctypes.c_void_p] * 4
    print("step", lib.fmi3DoStep(c, 0.0, 0.5, True, *[ctypes.byref(x) for x in b], ctypes.byref(last)))
    vr5 = (ctypes.c_uint32 * 1)(5)
    out = (ctypes.c_double * 4)()
    print("get", lib.fmi3GetFloat64(c, vr5, ctypes.c_size_t(1), out, ctypes.c_size_t(4)), list(out))
    print("numpy loaded:", "numpy" in sys.modules, "fmpy loaded:", "fmpy" in sys.modules)
    lib.fmi3FreeInstance(c)
    sys.stdout.flush()
    import os; os._exit(0)
    """
)


def test_fmu_runs_in_an_interpreter_without_site_packages(unzipped3, tmp_path):
    host = tmp_path / "bare_host.py"
    host.write_text(_BARE_HOST)
    r = subprocess.run(
        [sys.executable, "-I", str(host), unzipped3["ArrayProbe3"], "ArrayProbe3"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[:4] == ["enter 0", "exit 0", "set 0", "step 0"]
    assert lines[4] == f"get 0 {[2.0 * 0.5 + 0.1, 2.0 * 0.25 + 0.2, 2.0 * -0.5 + 0.3, 2.0 * 0.5 + 0.4]}"
    assert lines[5] == "numpy loaded: False fmpy loaded: False"


def test_fmi3_fmus_built_by_three_interpreters_are_byte_identical(fmi3_dir, models3_dir, tmp_path):
    """CPython 3.10 and 3.13 (pyenv) build the same bytes as the running interpreter.

    They run the build with PYTHONPATH (the project's src, pythonfmu3, pure Python apart from its
    shipped binaries, and pythonfmu, whose pure-Python modules the model FMUs bundle) and without
    validation (fmpy stays with this interpreter). The test FMUs and the five model FMUs. One of them
    that is the running interpreter's own installation (CI runs the suite on these two) built the
    session's FMUs already, so it is not run a second time: the other is compared with their bytes.
    """
    import os
    from pathlib import Path

    import pythonfmu
    import pythonfmu3

    from auvcosim.build3 import FMU3_SOURCES

    pyenv = Path(os.environ.get("PYENV_ROOT") or Path.home() / ".pyenv") / "versions"
    others = {v: pyenv / v / "bin" / "python" for v in ("3.10.13", "3.13.0")}
    missing = [v for v, exe in others.items() if not exe.is_file()]
    if missing:
        pytest.skip(f"pyenv interpreter(s) {', '.join(missing)} not installed under {pyenv}")
    others = {v: exe for v, exe in others.items() if (pyenv / v).resolve() != Path(sys.base_prefix).resolve()}
    path_dir = tmp_path / "path"
    path_dir.mkdir()
    (path_dir / "pythonfmu3").symlink_to(Path(pythonfmu3.__file__).parent)
    (path_dir / "pythonfmu").symlink_to(Path(pythonfmu.__file__).parent)
    for pkg, dist in ((pythonfmu, "pythonfmu"), (pythonfmu3, "pythonfmu3")):  # their metadata and LICENSE
        for info in Path(pkg.__file__).parent.parent.glob(f"{dist}-*.dist-info"):
            (path_dir / info.name).symlink_to(info)
    root = Path(__file__).resolve().parents[2]
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    env["PYTHONPATH"] = os.pathsep.join([str(root / "src"), str(path_dir)])
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    code = (
        "import sys; from auvcosim.build3 import build_fmu3; "
        "build_fmu3('EmptyController3', sys.argv[1], validate=False); "
        "build_fmu3('ArrayProbe3', sys.argv[1], validate=False, script=sys.argv[2]); "
        "[build_fmu3(n, sys.argv[1], validate=False) for n in sys.argv[3:]]"
    )
    for version, exe in others.items():
        out = tmp_path / version
        proc = subprocess.run(
            [str(exe), "-c", code, str(out), str(PROBE), *FMU3_SOURCES],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 0, f"build under {version} failed: {proc.stderr[-2000:]}"
        for name in ("EmptyController3", "ArrayProbe3"):
            theirs = (out / f"{name}.fmu").read_bytes()
            assert theirs == (fmi3_dir / f"{name}.fmu").read_bytes(), f"{name}.fmu built by CPython {version} differs"
        for name in FMU3_SOURCES:
            theirs = (out / f"{name}.fmu").read_bytes()
            assert theirs == (models3_dir / f"{name}.fmu").read_bytes(), (
                f"{name}.fmu built by CPython {version} differs"
            )
