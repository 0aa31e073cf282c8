"""The C FMI layer under the pythonfmu3 FMUs (python backend): the checks pythonfmu3 did not make.

pythonfmu3's own wrapper answered fmi3OK to a wrong instantiation token, another FMU's resources
folder, a step after fmi3Terminate, a set after it, and a freed handle; the layer refuses each with
fmi3Error (instantiation: NULL) and a message naming what is wrong, and the FMU stays usable. The
library itself needs only libc, libdl and libm, with no symbol version newer than GLIBC_2.17.
"""

import ctypes
import re
import shutil
import subprocess
from ctypes import POINTER, c_bool, c_char_p, c_double, c_int, c_size_t, c_uint32, c_void_p
from pathlib import Path

import pytest
from fmpy import read_model_description

LOG = ctypes.CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)
OK, ERROR = 0, 3


class Lib:
    """An FMI 3.0 FMU's library through raw ctypes, with its log messages collected."""

    def __init__(self, unzip):
        md = read_model_description(str(unzip))
        self.unzip = Path(unzip)
        self.ident = md.coSimulation.modelIdentifier
        self.token = md.instantiationToken
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.lib = ctypes.CDLL(str(self.unzip / "binaries" / "x86_64-linux" / f"{self.ident}.so"))
        self.log = []
        self._cb = LOG(lambda env, status, cat, msg: self.log.append((status, msg.decode())))
        L = self.lib
        L.fmi3InstantiateCoSimulation.restype = c_void_p
        L.fmi3InstantiateCoSimulation.argtypes = [c_char_p] * 3 + [c_bool] * 4 + [
            c_void_p, c_size_t, c_void_p, LOG, c_void_p]  # fmt: skip
        L.fmi3EnterInitializationMode.argtypes = [c_void_p, c_bool, c_double, c_double, c_bool, c_double]
        L.fmi3DoStep.argtypes = [c_void_p, c_double, c_double, c_bool] + [c_void_p] * 4
        for fn in ("fmi3SetFloat64", "fmi3GetFloat64"):
            getattr(L, fn).argtypes = [c_void_p, POINTER(c_uint32), c_size_t, POINTER(c_double), c_size_t]
        for fn in ("fmi3ExitInitializationMode", "fmi3Terminate", "fmi3Reset", "fmi3FreeInstance"):
            getattr(L, fn).argtypes = [c_void_p]

    def instantiate(self, token=None, resources=None):
        res = str(resources or self.unzip / "resources") + "/"
        return self.lib.fmi3InstantiateCoSimulation(
            b"inst", (token or self.token).encode(), res.encode(), False, False, False, False, None, 0, None, self._cb,
            None)  # fmt: skip

    def start(self, c):
        assert self.lib.fmi3EnterInitializationMode(c, False, 0.0, 0.0, False, 0.0) == OK
        assert self.lib.fmi3ExitInitializationMode(c) == OK

    def step(self, c, t=0.0, h=1e-3):
        flags = [c_bool(False) for _ in range(3)]
        last = c_double(0.0)
        return self.lib.fmi3DoStep(c, t, h, True, *[ctypes.byref(x) for x in flags], ctypes.byref(last))

    def set(self, c, name, value):
        return self.lib.fmi3SetFloat64(c, (c_uint32 * 1)(self.vr[name]), 1, (c_double * 1)(value), 1)

    def get(self, c, name):
        out = (c_double * 1)()
        return self.lib.fmi3GetFloat64(c, (c_uint32 * 1)(self.vr[name]), 1, out, 1), out[0]


def test_a_wrong_token_or_another_fmus_resources_is_refused_at_instantiation(unzipped_models3):
    plant = Lib(unzipped_models3["AuvHeadingPlant"])
    assert plant.instantiate(token="{00000000-0000-4000-8000-000000000000}") is None
    status, msg = plant.log[-1]
    assert status == ERROR and "instantiation token '{00000000-0000-4000-8000-000000000000}' given" in msg
    assert plant.token in msg
    other = Path(unzipped_models3["RudderActuator"]) / "resources"
    assert plant.instantiate(resources=other) is None
    status, msg = plant.log[-1]
    assert status == ERROR and "resources folder of 'rudderactuator_" in msg and "this FMU is 'auvheadingplant_" in msg
    c = plant.instantiate()  # its own: fine
    assert c is not None
    plant.lib.fmi3FreeInstance(c)


def test_step_and_set_after_terminate_and_a_freed_handle_are_refused(unzipped_models3):
    plant = Lib(unzipped_models3["AuvHeadingPlant"])
    c = plant.instantiate()
    plant.start(c)
    assert plant.set(c, "delta_r", 0.01) == OK and plant.step(c) == OK
    assert plant.get(c, "psi")[0] == OK
    n = len(plant.log)
    assert plant.lib.fmi3Terminate(c) == OK
    assert plant.step(c, 1e-3) == ERROR
    assert plant.set(c, "delta_r", 0.02) == ERROR
    msgs = [m for _, m in plant.log[n:]]
    assert "fmi3DoStep refused: the instance is in the terminated state" in msgs[0]
    assert "fmi3SetFloat64 refused: the instance is terminated; nothing may be set (fmi3Reset first)" in msgs[1]
    assert plant.lib.fmi3Reset(c) == OK  # usable again after a reset
    plant.start(c)
    assert plant.step(c) == OK
    plant.lib.fmi3FreeInstance(c)
    assert plant.step(c) == ERROR  # a freed handle: refused without touching freed memory
    assert plant.lib.fmi3Terminate(c) == ERROR


def test_the_model_refusing_a_parameter_answers_fmi3error(unzipped_models3):
    act = Lib(unzipped_models3["RudderActuator"])
    c = act.instantiate()
    assert act.lib.fmi3EnterInitializationMode(c, False, 0.0, 0.0, False, 0.0) == OK
    assert act.set(c, "delta_max", 2.0) == OK
    assert act.lib.fmi3ExitInitializationMode(c) == ERROR
    status, msg = act.log[-1]
    assert status == ERROR and "delta_max" in msg and "the instance cannot be used" in msg
    act.lib.fmi3FreeInstance(c)


@pytest.mark.skipif(shutil.which("readelf") is None or shutil.which("objdump") is None, reason="binutils missing")
def test_the_linux_library_exports_fmi3_only_and_needs_only_libc(unzipped_models3):
    for name, unzip in unzipped_models3.items():
        lib = Path(unzip, "binaries", "x86_64-linux", f"{name}.so")
        dyn = subprocess.run(["readelf", "-d", "-W", str(lib)], capture_output=True, text=True, check=True).stdout
        assert set(re.findall(r"\(NEEDED\).*\[(.+)\]", dyn)) <= {"libc.so.6", "libdl.so.2", "libm.so.6"}, name
        dump = subprocess.run(["objdump", "-T", str(lib)], capture_output=True, text=True, check=True).stdout
        versions = {tuple(int(x) for x in v.split(".")) for v in re.findall(r"GLIBC_([0-9.]+)", dump)}
        assert max(versions) <= (2, 17), (name, max(versions))
        exported = {line.split()[-1] for line in dump.splitlines() if " .text" in line and " g " in line}
        assert exported and all(e.startswith("fmi3") for e in exported), (name, exported - {"fmi3"})
        # no libpython (its functions are found at run time) and no libstdc++
        assert not [ln for ln in dump.splitlines() if ln.split() and ln.split()[-1].startswith(("Py", "_Py", "_Z"))]
