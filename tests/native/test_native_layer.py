"""The native FMUs' C layer: FMU states (save, restore, serialize mid-run, bit for bit like the pythonfmu
twin; foreign or altered bytes refused), handles (freed, stale, freed twice), the instantiation checks,
the call sequence, threads, and the binaries' portability and reproducibility."""

import ctypes
import re
import shutil
import subprocess
import threading
import zipfile

import pytest
from native_fmu_util import NATIVE, Driver

from auvcosim.native.build import build_native_fmu, native_id

OUTPUTS = {"AuvHeadingPlant": ["psi", "w", "beta", "d"], "Auv6DofPlant": ["x", "y", "psi", "theta", "phi", "v"]}


@pytest.fixture(scope="module")
def unz(native_dir, tmp_path_factory):
    from fmpy import extract

    out = {}
    for name in NATIVE:
        out[name] = extract(str(native_dir / "fmus" / f"{name}.fmu"), unzipdir=str(tmp_path_factory.mktemp(name)))
        nid = native_id(name)
        out[nid] = extract(
            str(native_dir / "native" / "fmus" / f"{nid}.fmu"), unzipdir=str(tmp_path_factory.mktemp(nid))
        )
    return out


def _start(d, t0=0.0, params=()):
    assert d.call("setupExperiment", None, t0)[0] == 0
    assert d.call("enterInitializationMode")[0] == 0
    for k, v in params:
        assert d.set(k, v)[0] == 0
    assert d.call("exitInitializationMode")[0] == 0


def _run(d, t, n, h, outputs, inputs=()):
    rows = []
    for _ in range(n):
        for k, v in inputs:
            d.set(k, v)
        assert d.call("doStep", t, h)[0] == 0
        t += h
        rows.append(d.get_reals(outputs)[1])
    return rows


@pytest.mark.parametrize("name", ["AuvHeadingPlant", "Auv6DofPlant"])
def test_state_save_restore_serialize_mid_run(unz, name):
    outs = OUTPUTS[name]
    runs = {}
    for key in (name, native_id(name)):
        d = Driver(unz[key])
        _start(d)
        _run(d, 0.0, 50, 0.01, outs, [("delta_r", 0.05)])
        s, state, _ = d.call("getFMUstate")
        assert s == 0
        blob = d.fmu.serializeFMUstate(state)
        first = _run(d, 0.5, 30, 0.01, outs, [("delta_r", -0.1)])
        assert d.call("setFMUstate", state)[0] == 0
        second = _run(d, 0.5, 30, 0.01, outs, [("delta_r", -0.1)])
        copy = d.fmu.deSerializeFMUstate(blob)
        assert d.call("setFMUstate", copy)[0] == 0
        third = _run(d, 0.5, 30, 0.01, outs, [("delta_r", -0.1)])
        assert first == second == third
        runs[key] = (first, bytes(blob))
        d.call("freeFMUstate", state)
        d.free()
    (py_rows, py_blob), (nat_rows, nat_blob) = runs[name], runs[native_id(name)]
    assert [[x.hex() for x in r] for r in nat_rows] == [[x.hex() for x in r] for r in py_rows]
    assert nat_blob[:4] == py_blob[:4] == b"AUVS"
    assert nat_blob[16:16 + nat_blob[6]].decode().startswith(native_id(name) + ":")  # fmt: skip


def test_foreign_and_altered_states_are_refused_and_change_nothing(unz):
    name = "AuvHeadingPlant"
    nat, py = Driver(unz[native_id(name)]), Driver(unz[name])
    try:
        _start(nat)
        _start(py)
        _run(nat, 0.0, 10, 0.01, ["psi"])
        _run(py, 0.0, 10, 0.01, ["psi"])
        mine = bytes(nat.fmu.serializeFMUstate(nat.call("getFMUstate")[1]))
        theirs = bytes(py.fmu.serializeFMUstate(py.call("getFMUstate")[1]))
        before = nat.get_reals(["psi", "w"])[1]
        flipped = bytearray(mine)
        flipped[-3] ^= 1
        for blob, why in (
            (theirs, "the state belongs to 'AuvHeadingPlant:"),
            (bytes(flipped), "checksum mismatch"),
            (mine[:-1], "length mismatch"),
            (b"JUNK" + mine[4:], "bad magic"),
            (mine[:10], "too short"),
        ):
            s, _, log = nat.call("deSerializeFMUstate", blob)
            assert s == 3 and why in log[-1][1], log
        # a CRC-valid state whose content is not one of this FMU's: an impossible flag
        import zlib

        bad = bytearray(mine)
        lid = bad[6]
        bad[16 + lid + 16] = 7  # the "initialized" flag
        bad[8:12] = zlib.crc32(bytes(bad[16:])).to_bytes(4, "little")
        state = nat.fmu.deSerializeFMUstate(bytes(bad))  # well-formed bytes: accepted as a state
        s, _, log = nat.call("setFMUstate", state)
        assert s == 3 and "flags" in log[-1][1] and "unchanged" in log[-1][1]
        assert nat.get_reals(["psi", "w"])[1] == before
        assert nat.call("doStep", 0.1, 0.01)[0] == 0
    finally:
        nat.free()
        py.free()


def _lib(unzipdir, nid):
    lib = ctypes.CDLL(f"{unzipdir}/binaries/linux64/{nid}.so")
    lib.fmi2Instantiate.restype = ctypes.c_void_p
    lib.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_void_p,
                                    ctypes.c_int, ctypes.c_int]  # fmt: skip
    lib.fmi2FreeInstance.restype = None
    for fn in ("fmi2FreeInstance", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate"):
        getattr(lib, fn).argtypes = [ctypes.c_void_p]
    lib.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    lib.fmi2SetupExperiment.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_double,
                                        ctypes.c_int, ctypes.c_double]  # fmt: skip
    lib.fmi2GetReal.argtypes = [ctypes.c_void_p, ctypes.POINTER(ctypes.c_uint), ctypes.c_size_t,
                                ctypes.POINTER(ctypes.c_double)]  # fmt: skip
    lib.fmi2SetReal.argtypes = lib.fmi2GetReal.argtypes
    return lib


class _Host:
    """fmi2CallbackFunctions with a logger that keeps (instance, status, message)."""

    LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)

    def __init__(self):
        self.log = []
        self.cb = self.LOGGER(lambda env, inst, status, cat, msg: self.log.append((inst, status, msg.decode())))
        self.functions = (ctypes.c_void_p * 5)(ctypes.cast(self.cb, ctypes.c_void_p), None, None, None, None)


def _guid(unzipdir):
    text = open(f"{unzipdir}/modelDescription.xml", encoding="utf-8").read()
    return re.search(r'guid="([^"]+)"', text).group(1).encode()


def test_freed_stale_and_twice_freed_handles_are_refused_without_touching_memory(unz):
    nid = native_id("AuvHeadingPlant")
    lib, host = _lib(unz[nid], nid), _Host()
    res = f"file://{unz[nid]}/resources".encode()
    a = lib.fmi2Instantiate(b"a", 1, _guid(unz[nid]), res, host.functions, 0, 0)
    assert a
    lib.fmi2FreeInstance(a)
    lib.fmi2FreeInstance(a)  # twice: harmless
    b = lib.fmi2Instantiate(b"b", 1, _guid(unz[nid]), res, host.functions, 0, 0)
    assert b and b != a  # the slot may be reused, the handle not
    assert lib.fmi2SetupExperiment(a, 0, 0.0, 0.0, 0, 0.0) == 3  # the stale handle reaches nothing
    lib.fmi2FreeInstance(a)  # and freeing it does not free b
    assert lib.fmi2SetupExperiment(b, 0, 0.0, 0.0, 0, 0.0) == 0
    assert lib.fmi2EnterInitializationMode(b) == 0 and lib.fmi2ExitInitializationMode(b) == 0
    assert lib.fmi2DoStep(b, 0.0, 0.01, 1) == 0
    assert lib.fmi2DoStep(None, 0.0, 0.01, 1) == 3
    assert lib.fmi2DoStep(ctypes.c_void_p(0x1234567), 0.0, 0.01, 1) == 3  # garbage
    assert lib.fmi2Terminate(b) == 0
    assert lib.fmi2DoStep(b, 0.01, 0.01, 1) == 3  # after terminate
    assert "terminated" in host.log[-1][2]
    lib.fmi2FreeInstance(b)


def test_instantiation_checks(unz):
    nid, other = native_id("AuvHeadingPlant"), native_id("RudderActuator")
    lib, host = _lib(unz[nid], nid), _Host()
    guid, res = _guid(unz[nid]), f"file://{unz[nid]}/resources".encode()
    assert not lib.fmi2Instantiate(b"x", 1, b"{wrong}", res, host.functions, 0, 0)
    assert "GUID '{wrong}' given" in host.log[-1][2] or "GUID {wrong} given" in host.log[-1][2]
    assert not lib.fmi2Instantiate(b"x", 1, guid, f"file://{unz[other]}/resources".encode(), host.functions, 0, 0)
    assert f"resources folder of '{other}:" in host.log[-1][2]
    assert not lib.fmi2Instantiate(b"x", 1, guid, f"file://{unz['AuvHeadingPlant']}/resources".encode(),
                                   host.functions, 0, 0)  # fmt: skip
    assert "no readable auvcosim-native.txt" in host.log[-1][2]
    assert not lib.fmi2Instantiate(b"x", 0, guid, res, host.functions, 0, 0)
    assert "Co-Simulation only" in host.log[-1][2]
    assert not lib.fmi2Instantiate(b"", 1, guid, res, host.functions, 0, 0)
    assert not lib.fmi2Instantiate(b"x", 1, guid, b"http://example.org/r", host.functions, 0, 0)
    assert "scheme other than file" in host.log[-1][2]
    ok = lib.fmi2Instantiate(b"x", 1, guid, (str(unz[nid]) + "/resources").encode(), host.functions, 0, 0)  # a path
    assert ok
    vr = (ctypes.c_uint * 1)(14)  # psi: an output
    one = (ctypes.c_double * 1)(1.0)
    assert lib.fmi2SetReal(ok, vr, 1, one) == 3 and "psi" in host.log[-1][2]
    vr[0] = 999
    assert lib.fmi2GetReal(ok, vr, 1, one) == 3 and "999" in host.log[-1][2]
    lib.fmi2FreeInstance(ok)


def test_instances_in_threads_end_where_serial_runs_end(unz):
    nid = native_id("AuvHeadingPlant")
    results = {}

    def run(key, c1):
        d = Driver(unz[nid], f"t{key}")
        _start(d, params=[("c1", c1)])
        results[key] = _run(d, 0.0, 400, 0.005, ["psi", "w"], [("delta_r", 0.02)])[-1]
        d.free()

    threads = [threading.Thread(target=run, args=(k, -4.0 - 0.1 * k)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    parallel = dict(results)
    for k in range(4):
        run(k, -4.0 - 0.1 * k)
    assert parallel == results and len(set(map(tuple, results.values()))) == 4


def _needed_and_versions(lib_path):
    readelf = shutil.which("readelf")
    if readelf is None:
        pytest.skip("readelf is not installed (binutils)")
    dyn = subprocess.run([readelf, "-d", "-W", str(lib_path)], capture_output=True, text=True, check=True).stdout
    needed = sorted(re.findall(r"\(NEEDED\).*\[(.+)\]", dyn))
    syms = subprocess.run([readelf, "--dyn-syms", "-W", str(lib_path)], capture_output=True, text=True, check=True)
    versions = {tuple(int(x) for x in v.split(".")) for v in re.findall(r"@GLIBC_([0-9.]+)", syms.stdout)}
    return needed, versions, syms.stdout


@pytest.mark.parametrize("name", NATIVE)
@pytest.mark.parametrize("folder, platform", [("fmus", "linux64"), ("fmus3", "x86_64-linux")])
def test_binaries_need_only_libc_and_libm_of_glibc_2_17(native_dir, tmp_path, name, folder, platform):
    nid = native_id(name)
    with zipfile.ZipFile(native_dir / "native" / folder / f"{nid}.fmu") as z:
        names = z.namelist()
        z.extractall(tmp_path)
    assert not [n for n in names if n.startswith("resources/") and n.endswith(".py")]
    assert "sources/fmi2.c" in names and "sources/fmi3.c" in names and "sources/fmu_table.c" in names
    assert not [n for n in names if "pythonfmu" in n]
    needed, versions, syms = _needed_and_versions(tmp_path / "binaries" / platform / f"{nid}.so")
    assert set(needed) <= {"libc.so.6", "libm.so.6"}, needed
    assert versions and max(versions) <= (2, 17), f"symbol versions {sorted(versions)[-3:]}"
    assert "Py" not in syms and "GLIBCXX" not in syms


def test_two_builds_are_byte_identical(native_dir, base_build, tmp_path):
    """The FMI 2.0 native FMUs of two builds: native_dir's (built in this process) and those that the
    installed wheel's ``auvcosim build`` wrote in a process of its own (base_build, from pythonfmu FMUs
    equal to fmu_dir's byte for byte, test_wheel); FMI 3.0 built here a second time."""
    for name in NATIVE:
        fmu = base_build / "b" / "native" / "fmus" / f"{native_id(name)}.fmu"
        assert fmu.read_bytes() == (native_dir / "native" / "fmus" / fmu.name).read_bytes(), name
    name = "RudderActuator"  # FMI 3.0 (an array variable)
    fmu = build_native_fmu(name, native_dir / "fmus3" / f"{name}.fmu", tmp_path / "fmi3", fmi=3)
    assert fmu.read_bytes() == (native_dir / "native" / "fmus3" / fmu.name).read_bytes()


def test_validate_fmu_finds_no_problem(native_dir):
    from fmpy.validation import validate_fmu

    for name in NATIVE:
        for folder in ("fmus", "fmus3"):
            assert validate_fmu(str(native_dir / "native" / folder / f"{native_id(name)}.fmu")) == [], (folder, name)


def test_model_descriptions_differ_only_where_they_must(native_dir):
    import xml.etree.ElementTree as ET

    for name in NATIVE:
        with zipfile.ZipFile(native_dir / "fmus" / f"{name}.fmu") as z:
            py = ET.fromstring(z.read("modelDescription.xml"))
        with zipfile.ZipFile(native_dir / "native" / "fmus" / f"{native_id(name)}.fmu") as z:
            nat = ET.fromstring(z.read("modelDescription.xml"))
        for tag in ("ModelVariables", "ModelStructure", "UnitDefinitions", "LogCategories", "DefaultExperiment"):
            assert ET.tostring(py.find(tag)) == ET.tostring(nat.find(tag)), (name, tag)
        assert nat.find("CoSimulation").get("modelIdentifier") == native_id(name)
        assert nat.find("CoSimulation").get("needsExecutionTool") == "false"
        assert nat.get("guid") != py.get("guid")


def test_build_fmus_writes_the_native_fmus_and_systems(base_build):
    """``auvcosim build --out DIR`` (what ``python build_fmus.py --out DIR`` runs): DIR/native/fmus with the
    five native FMUs and DIR/native/ssp with both systems; ``--fmi 2`` builds no FMI 3.0 native FMU. DIR is
    the session's ``base_build``/b (``auvcosim build --out b --fmi 2`` run by the installed wheel, conftest.py)."""
    out = base_build / "b"
    assert sorted(p.name for p in (out / "native" / "fmus").iterdir()) == sorted(f"{native_id(n)}.fmu" for n in NATIVE)
    assert sorted(p.name for p in (out / "native" / "ssp").iterdir()) == ["climb.ssp", "heading.ssp"]
    assert not (out / "native" / "fmus3").exists()
    with zipfile.ZipFile(out / "native" / "ssp" / "heading.ssp") as z:
        assert "resources/AuvHeadingPlantNative.fmu" in z.namelist()
        assert not [n for n in z.namelist() if n.endswith(".fmu") and "Native" not in n]
