"""FMU-level fault cases for the C checking layer, each run in its own process by tests/test_layer_faults.py.

    python tests/layer_cases.py CASE UNZIPDIR [OTHER_UNZIPDIR]

calls the FMU's binaries/linux64/<id>.so through raw ctypes (so that nothing in between checks
anything), prints one JSON line with what it saw and leaves normally (no os._exit: a clean exit
is part of what the tests check). A segmentation fault shows as a negative exit status.
"""

import ctypes
import json
import math
import os
import struct
import sys
import zlib
from ctypes import POINTER, byref, c_char, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p

from fmpy import calloc, free, read_model_description
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
H = 1e-3


class Raw:
    """One FMU's C FMI layer library loaded with ctypes; collects log messages as (status, instance, message)."""

    def __init__(self, unzipdir, library=None):
        self.dir = unzipdir
        self.md = read_model_description(unzipdir)
        self.ident = self.md.coSimulation.modelIdentifier
        self.vars = {v.name: v for v in self.md.modelVariables}
        path = library or os.path.join(unzipdir, "binaries", "linux64", self.ident + ".so")
        self.lib = ctypes.CDLL(path)
        self.log = []
        self._logger = fmi2CallbackLoggerTYPE(self._on_log)
        self.cb = fmi2CallbackFunctions()
        self.cb.logger = self._logger
        self.cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        L = self.lib
        L.fmi2Instantiate.restype = c_void_p
        L.fmi2Instantiate.argtypes = [c_char_p, c_int, c_char_p, c_char_p, c_void_p, c_int, c_int]
        L.fmi2FreeInstance.restype = None
        L.fmi2FreeInstance.argtypes = [c_void_p]
        L.fmi2SetupExperiment.argtypes = [c_void_p, c_int, c_double, c_double, c_int, c_double]
        for f in ("EnterInitializationMode", "ExitInitializationMode", "Terminate", "Reset"):
            getattr(L, "fmi2" + f).argtypes = [c_void_p]
        for kind, ct in (("Real", c_double), ("Integer", c_int), ("Boolean", c_int), ("String", c_char_p)):
            getattr(L, "fmi2Get" + kind).argtypes = [c_void_p, POINTER(c_uint), c_size_t, POINTER(ct)]
            getattr(L, "fmi2Set" + kind).argtypes = [c_void_p, POINTER(c_uint), c_size_t, POINTER(ct)]
        L.fmi2DoStep.argtypes = [c_void_p, c_double, c_double, c_int]
        L.fmi2GetFMUstate.argtypes = [c_void_p, POINTER(c_void_p)]
        L.fmi2SetFMUstate.argtypes = [c_void_p, c_void_p]
        L.fmi2FreeFMUstate.argtypes = [c_void_p, POINTER(c_void_p)]
        L.fmi2SerializedFMUstateSize.argtypes = [c_void_p, c_void_p, POINTER(c_size_t)]
        L.fmi2SerializeFMUstate.argtypes = [c_void_p, c_void_p, POINTER(c_char), c_size_t]
        L.fmi2DeSerializeFMUstate.argtypes = [c_void_p, POINTER(c_char), c_size_t, POINTER(c_void_p)]
        L.fmi2GetRealStatus.argtypes = [c_void_p, c_int, POINTER(c_double)]
        L.fmi2GetBooleanStatus.argtypes = [c_void_p, c_int, POINTER(c_int)]
        L.fmi2SetDebugLogging.argtypes = [c_void_p, c_int, c_size_t, POINTER(c_char_p)]
        L.fmi2CancelStep.argtypes = [c_void_p]
        L.fmi2GetDirectionalDerivative.argtypes = [c_void_p, c_void_p, c_size_t, c_void_p, c_size_t, c_void_p, c_void_p]

    def _on_log(self, env, name, status, category, message):
        self.log.append((status, (name or b"").decode(), (message or b"").decode()))

    def resources(self):
        return ("file://" + os.path.join(self.dir, "resources")).encode()

    def instantiate(self, name=b"inst", kind=1, guid=None, resources=None, callbacks=True, logging=1):
        guid = self.md.guid.encode() if guid is None else guid
        resources = self.resources() if resources is None else resources
        cb = byref(self.cb) if callbacks is True else callbacks
        c = self.lib.fmi2Instantiate(name, kind, guid, resources, cb, 0, logging)
        return c

    def vrs(self, *names):
        return (c_uint * len(names))(*[self.vars[n].valueReference for n in names])

    def get_real(self, c, names):
        vr = self.vrs(*names)
        out = (c_double * len(names))()
        status = self.lib.fmi2GetReal(c, vr, len(names), out)
        return status, list(out)

    def set_real(self, c, names, values):
        return self.lib.fmi2SetReal(c, self.vrs(*names), len(names), (c_double * len(values))(*values))

    def last(self):
        return self.log[-1][2] if self.log else ""


# -------------------------------------------------------------------- a scenario per FMU

SCENARIOS = {  # parameters set in initialization mode, the input driven each step, the outputs read
    "AuvHeadingPlant": ({"psi0": 0.1, "w0": -0.02}, "delta_r", ("psi", "w", "beta")),
    "RudderActuator": ({}, "delta_r_cmd", ("delta_r", "fin1", "du_r")),
    "AttitudeController": ({}, "angle", ("u", "s", "psi_d")),
    "Auv6DofPlant": ({}, "delta_r", ("psi", "theta", "v")),
    "ClimbGuidance": ({}, "theta", ("delta_e_cmd", "theta_setpoint")),
}


def start(raw, c, params=None):
    """setupExperiment, initialization with the scenario's parameters; returns the statuses."""
    p, _, _ = SCENARIOS[raw.ident]
    st = [raw.lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), raw.lib.fmi2EnterInitializationMode(c)]
    for k, v in (params or p).items():
        st.append(raw.set_real(c, [k], [v]))
    st.append(raw.lib.fmi2ExitInitializationMode(c))
    return st


def steps(raw, c, n=30, t0=0.0, k0=0, between=None):
    """n communication steps driving the scenario's input; the outputs after each (exact floats)."""
    _, inp, outs = SCENARIOS[raw.ident]
    rows = []
    for k in range(k0, k0 + n):
        if between is not None:
            between(k)
        assert raw.set_real(c, [inp], [0.02 * math.sin(0.3 * k)]) == OK
        assert raw.lib.fmi2DoStep(c, t0 + (k - k0) * H, H, 1) == OK
        status, vals = raw.get_real(c, outs)
        assert status == OK
        rows.append(vals)
    return rows


def fresh_reference(raw):
    c = raw.instantiate(b"ref")
    start(raw, c)
    rows = steps(raw, c)
    raw.lib.fmi2FreeInstance(c)
    return rows


# -------------------------------------------------------------------- cases


def case_instantiate(raw):
    """Every refused fmi2Instantiate: NULL and the message; then a good instance runs as before."""
    ref = fresh_reference(raw)
    out = {}
    other_guid = b"{00000000-1111-4222-8333-444444444444}"
    bad = {
        "guid": dict(guid=other_guid),
        "guid_null": dict(guid=None),
        "model_exchange": dict(kind=0),
        "kind_7": dict(kind=7),
        "name_null": dict(name=None),
        "name_blank": dict(name=b"  "),
        "resources_null": dict(resources=None),
        "resources_http": dict(resources=b"http://example.invalid/resources"),
        "resources_empty": dict(resources=b""),
        "resources_missing": dict(resources=b"file:///nonexistent/auvcosim/resources"),
        "resources_not_fmu": dict(resources=("file://" + os.path.dirname(raw.dir)).encode()),
        "resources_remote_host": dict(resources=b"file://server/share/resources"),
    }
    for key, kw in bad.items():
        n = len(raw.log)
        if key == "guid_null":
            c = raw.lib.fmi2Instantiate(b"i", 1, None, raw.resources(), byref(raw.cb), 0, 1)
        elif key == "resources_null":
            c = raw.lib.fmi2Instantiate(b"i", 1, raw.md.guid.encode(), None, byref(raw.cb), 0, 1)
        else:
            c = raw.instantiate(**kw)
        out[key] = {"null": c is None, "messages": [m for _, _, m in raw.log[n:]]}
    # no callbacks / no logger: NULL, message on stderr
    out["callbacks_null"] = {"null": raw.instantiate(callbacks=None) is None}
    nolog = fmi2CallbackFunctions()
    out["logger_null"] = {"null": raw.instantiate(callbacks=byref(nolog)) is None}
    # plain path instead of a URI, and a URI with percent escapes, are accepted
    plain = raw.instantiate(b"plain", resources=os.path.join(raw.dir, "resources").encode())
    out["plain_path_ok"] = plain is not None
    if plain:
        raw.lib.fmi2FreeInstance(plain)
    out["after_ok"] = fresh_reference(raw) == ref
    out["fmu_guid"] = raw.md.guid
    return out


def case_value_references(raw):
    """Bad value references of every type in get and set: fmi2Error, message, nothing changed."""
    ref = fresh_reference(raw)
    real_vr = raw.vars["psi0"].valueReference
    int_vr = raw.vars["n_substeps"].valueReference
    bool_vr = raw.vars["disturbance"].valueReference
    inp_vr = raw.vars[SCENARIOS[raw.ident][1]].valueReference
    n_all = len(raw.md.modelVariables)
    bad = []  # (label, callable) pairs; each must return fmi2Error and log
    d1 = (c_double * 1)(1.0)
    i1 = (c_int * 1)(1)
    s1 = (c_char_p * 1)(b"x")

    def vr(*v):
        return (c_uint * len(v))(*v)

    L = raw.lib
    for unknown in (n_all, 1000, 2**31, 2**31 + real_vr, 2**32 - 1):
        bad += [
            (f"GetReal {unknown}", lambda c, u=unknown: L.fmi2GetReal(c, vr(u), 1, (c_double * 1)())),
            (f"SetReal {unknown}", lambda c, u=unknown: L.fmi2SetReal(c, vr(u), 1, d1)),
            (f"GetInteger {unknown}", lambda c, u=unknown: L.fmi2GetInteger(c, vr(u), 1, (c_int * 1)())),
            (f"SetInteger {unknown}", lambda c, u=unknown: L.fmi2SetInteger(c, vr(u), 1, i1)),
            (f"GetBoolean {unknown}", lambda c, u=unknown: L.fmi2GetBoolean(c, vr(u), 1, (c_int * 1)())),
            (f"SetBoolean {unknown}", lambda c, u=unknown: L.fmi2SetBoolean(c, vr(u), 1, i1)),
        ]
    bad += [
        ("GetInteger of a Real", lambda c: L.fmi2GetInteger(c, vr(real_vr), 1, (c_int * 1)())),
        ("SetInteger of a Real", lambda c: L.fmi2SetInteger(c, vr(real_vr), 1, i1)),
        ("GetReal of an Integer", lambda c: L.fmi2GetReal(c, vr(int_vr), 1, (c_double * 1)())),
        ("SetBoolean of an Integer", lambda c: L.fmi2SetBoolean(c, vr(int_vr), 1, i1)),
        ("GetReal of a Boolean", lambda c: L.fmi2GetReal(c, vr(bool_vr), 1, (c_double * 1)())),
        ("GetString", lambda c: L.fmi2GetString(c, vr(real_vr), 1, (c_char_p * 1)())),
        ("SetString", lambda c: L.fmi2SetString(c, vr(0), 1, s1)),
        ("SetString NULL string", lambda c: L.fmi2SetString(c, vr(0), 1, (c_char_p * 1)(None))),
        ("good then bad in one call", lambda c: L.fmi2SetReal(c, vr(inp_vr, 2**31), 2, (c_double * 2)(5.0, 5.0))),
        ("GetReal NULL vr", lambda c: L.fmi2GetReal(c, None, 1, (c_double * 1)())),
        ("GetReal NULL values", lambda c: L.fmi2GetReal(c, vr(real_vr), 1, None)),
        ("SetReal NULL values", lambda c: L.fmi2SetReal(c, vr(real_vr), 1, None)),
        ("SetReal of an output", lambda c: L.fmi2SetReal(c, vr(raw.vars["psi"].valueReference), 1, d1)),
        ("SetReal of a fixed parameter in step mode", lambda c: L.fmi2SetReal(c, vr(real_vr), 1, d1)),
    ]
    results = {}
    c = raw.instantiate(b"ref")
    start(raw, c)
    rows = []
    # the bad calls go between the steps of the reference scenario; not one may change a result
    queue = list(bad)

    def between(k):
        if queue:
            label, call = queue.pop(0)
            n = len(raw.log)
            status = call(c)
            results[label] = {"status": status, "messages": [m for _, _, m in raw.log[n:]]}

    rows = steps(raw, c, n=len(bad), between=between)
    # the scenario again from a fresh instance, and the one with the bad calls, from t = 0
    c2 = raw.instantiate(b"ref")
    start(raw, c2)
    clean = steps(raw, c2, n=len(bad))
    L.fmi2FreeInstance(c2)
    L.fmi2FreeInstance(c)
    out = {"calls": results, "unchanged": rows == clean, "after_ok": fresh_reference(raw) == ref}
    # value references >= 2^31 must not wrap onto psi0 (vr 2^31 + vr(psi0) is the wrapped one)
    c3 = raw.instantiate(b"wrap")
    L.fmi2SetupExperiment(c3, 0, 0.0, 0.0, 0, 0.0)
    L.fmi2EnterInitializationMode(c3)
    L.fmi2SetReal(c3, vr(2**32 - 2**31 + real_vr), 1, (c_double * 1)(3.0))
    L.fmi2SetReal(c3, vr(2**32 - 1), 1, (c_double * 1)(3.0))
    L.fmi2ExitInitializationMode(c3)
    out["psi0_after_wrapped_set"] = raw.get_real(c3, ["psi0"])[1][0]
    out["psi0_start"] = float(raw.vars["psi0"].start)
    L.fmi2FreeInstance(c3)
    return out


def case_lifecycle(raw):
    """Calls out of order, NULL/freed components, state misuse: errors without a crash."""
    ref = fresh_reference(raw)
    L = raw.lib
    out = {}
    out["null_component"] = [
        L.fmi2DoStep(None, 0.0, H, 1),
        L.fmi2GetReal(None, (c_uint * 1)(0), 1, (c_double * 1)()),
        L.fmi2Terminate(None),
    ]
    L.fmi2FreeInstance(None)
    c = raw.instantiate(b"life")
    n = len(raw.log)
    out["step_before_init"] = L.fmi2DoStep(c, 0.0, H, 1)
    out["exit_before_enter"] = L.fmi2ExitInitializationMode(c)
    out["terminate_before_init"] = L.fmi2Terminate(c)
    start(raw, c)
    out["setup_after_init"] = L.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)
    out["enter_twice"] = L.fmi2EnterInitializationMode(c)
    out["set_state_bogus"] = L.fmi2SetFMUstate(c, c_void_p(12345))
    out["set_state_null"] = L.fmi2SetFMUstate(c, None)
    s = c_void_p()
    out["get_state"] = L.fmi2GetFMUstate(c, byref(s))
    size = c_size_t()
    out["size"] = L.fmi2SerializedFMUstateSize(c, s, byref(size))
    small = (c_char * 4)()
    out["serialize_small_buffer"] = L.fmi2SerializeFMUstate(c, s, small, 4)
    out["serialize_null_buffer"] = L.fmi2SerializeFMUstate(c, s, None, size.value)
    out["get_state_into_garbage"] = L.fmi2GetFMUstate(c, byref(c_void_p(777)))
    s_copy = c_void_p(s.value)
    out["free_state"] = L.fmi2FreeFMUstate(c, byref(s))
    out["state_nulled"] = s.value is None
    out["free_state_twice"] = L.fmi2FreeFMUstate(c, byref(s_copy))
    out["set_freed_state"] = L.fmi2SetFMUstate(c, s_copy)
    out["free_null_state"] = L.fmi2FreeFMUstate(c, byref(c_void_p()))
    out["cancel_step"] = L.fmi2CancelStep(c)
    out["directional_derivative"] = L.fmi2GetDirectionalDerivative(c, None, 0, None, 0, None, None)
    # another instance's state is not this one's
    c_other = raw.instantiate(b"other")
    s_other = c_void_p()
    L.fmi2GetFMUstate(c_other, byref(s_other))
    out["set_other_instance_state"] = L.fmi2SetFMUstate(c, s_other)
    L.fmi2FreeInstance(c_other)  # frees s_other with it
    out["messages"] = [m for _, _, m in raw.log[n:]]
    # the instance still steps exactly like a fresh one
    rows = steps(raw, c)
    out["still_ok"] = rows == ref
    t = c_double()
    out["last_successful_time"] = (L.fmi2GetRealStatus(c, 2, byref(t)), t.value)
    out["terminate"] = L.fmi2Terminate(c)
    out["step_after_terminate"] = L.fmi2DoStep(c, 1.0, H, 1)
    out["set_after_terminate"] = raw.set_real(c, [SCENARIOS[raw.ident][1]], [0.0])
    out["reset"] = L.fmi2Reset(c)
    start(raw, c)
    out["after_reset_ok"] = steps(raw, c) == ref
    L.fmi2FreeInstance(c)
    out["call_after_free"] = L.fmi2DoStep(c, 0.0, H, 1)
    return out


def _state_blob(raw, c):
    s = c_void_p()
    assert raw.lib.fmi2GetFMUstate(c, byref(s)) == OK
    size = c_size_t()
    assert raw.lib.fmi2SerializedFMUstateSize(c, s, byref(size)) == OK
    buf = (c_char * size.value)()
    assert raw.lib.fmi2SerializeFMUstate(c, s, buf, size.value) == OK
    return s, bytes(buf)


def _deserialize(raw, c, blob):
    state = c_void_p()
    buf = (c_char * max(len(blob), 1)).from_buffer_copy(blob or b"\0")
    status = raw.lib.fmi2DeSerializeFMUstate(c, buf, len(blob), byref(state))
    return status, state


def _crc_fixed(blob):
    return blob[:8] + struct.pack("<I", zlib.crc32(blob[16:])) + blob[12:]


def case_state_bytes(raw, other_dir):
    """Every kind of bad serialized state, and another FMU's valid one: fmi2Error, state pointer
    untouched, instance unchanged; then a valid one restores bit-identically."""
    other = Raw(other_dir)
    L = raw.lib
    c = raw.instantiate(b"st")
    start(raw, c)
    first = steps(raw, c, n=10)
    saved, blob = _state_blob(raw, c)
    cont = steps(raw, c, n=20, t0=10 * H, k0=10)
    co = other.instantiate(b"other")
    start(other, co)
    _, other_blob = _state_blob(other, co)
    ident_len = struct.unpack_from("<H", blob, 6)[0]
    payload = blob[16 + ident_len :]
    ident = blob[16 : 16 + ident_len]
    alien_ident = ident.split(b":")[0] + b":000000000000"
    body = alien_ident + payload
    other_build = struct.pack("<4sHHII", b"AUVS", 1, len(alien_ident), zlib.crc32(body), len(payload)) + body
    flipped = bytearray(blob)
    flipped[-2] ^= 0x01
    cases = {
        "empty": b"",
        "too_short": blob[:10],
        "header_only": blob[:16],
        "bad_magic": b"JSON" + blob[4:],
        "plain_json": payload,
        "version_2": blob[:4] + struct.pack("<H", 2) + blob[6:],
        "truncated": blob[:-1],
        "trailing_byte": blob + b"x",
        "id_length_wrong": blob[:6] + struct.pack("<H", ident_len + 1) + blob[8:],
        "checksum": bytes(flipped),
        "checksum_in_identity": blob[:16] + b"X" + blob[17:],
        "other_fmu_state": other_blob,
        "other_build_state": other_build,
        "garbage": bytes(range(256)) * 3,
    }
    results = {}
    for key, data in cases.items():
        n = len(raw.log)
        status, state = _deserialize(raw, c, data)
        results[key] = {"status": status, "untouched": state.value is None, "messages": [m for _, _, m in raw.log[n:]]}
    # nothing changed: restoring the saved state continues exactly as before
    assert L.fmi2SetFMUstate(c, saved) == OK
    again = steps(raw, c, n=20, t0=10 * H, k0=10)
    status, good = _deserialize(raw, c, blob)
    results_ok = {"status": status, "set": L.fmi2SetFMUstate(c, good)}
    from_blob = steps(raw, c, n=20, t0=10 * H, k0=10)
    # a fresh instance restored from the bytes continues identically too
    c2 = raw.instantiate(b"st2")
    start(raw, c2)
    status2, good2 = _deserialize(raw, c2, blob)
    L.fmi2SetFMUstate(c2, good2)
    from_blob2 = steps(raw, c2, n=20, t0=10 * H, k0=10)
    L.fmi2FreeInstance(c2)
    L.fmi2FreeInstance(c)
    other.lib.fmi2FreeInstance(co)
    return {
        "cases": results,
        "valid": results_ok,
        "restored_equal": again == cont and from_blob == cont and from_blob2 == cont and status2 == OK,
        "first_ok": len(first) == 10,
        "identity": ident.decode(),
    }


def case_fatal(raw):
    """Instances that returned fmi2Fatal (a decoder exception in pythonfmu): every later call
    answered fmi2Fatal by the layer, freeing safe; 20 of them, then a good run."""
    ref = fresh_reference(raw)
    L = raw.lib
    c = raw.instantiate(b"probe")
    start(raw, c)
    _, blob = _state_blob(raw, c)
    L.fmi2FreeInstance(c)
    ident_len = struct.unpack_from("<H", blob, 6)[0]
    if blob[:4] == b"AUVS":  # a well-formed header around a payload the decoder cannot read
        ident = blob[16 : 16 + ident_len]
        body = ident + b"\xff not json"
        poison = struct.pack("<4sHHII", b"AUVS", 1, len(ident), zlib.crc32(body), len(body) - len(ident)) + body
    else:  # the FMU's encoder writes no AUVS header: the layer passes the bytes to the slave, whose decoder raises
        poison = b"\xff not json"
    statuses = []
    for i in range(20):
        c = raw.instantiate(f"fatal{i}".encode())
        start(raw, c)
        st, _ = _deserialize(raw, c, poison)
        after = [
            L.fmi2DoStep(c, 0.0, H, 1),
            raw.get_real(c, [SCENARIOS[raw.ident][2][0]])[0],
            L.fmi2Terminate(c),
            L.fmi2Reset(c),
        ]
        statuses.append([st, *after])
        L.fmi2FreeInstance(c)
    return {"statuses": statuses, "after_ok": fresh_reference(raw) == ref, "last": raw.last()}


def case_many_bad_calls(raw):
    """50 bad calls of mixed kinds in one process, then a good run equal to the first."""
    ref = fresh_reference(raw)
    L = raw.lib
    c = raw.instantiate(b"bad")
    start(raw, c)
    statuses = []
    for i in range(50):
        kind = i % 5
        if kind == 0:
            statuses.append(L.fmi2SetReal(c, (c_uint * 1)(2**31 + i), 1, (c_double * 1)(1.0)))
        elif kind == 1:
            statuses.append(L.fmi2GetInteger(c, (c_uint * 1)(raw.vars["psi0"].valueReference), 1, (c_int * 1)()))
        elif kind == 2:
            statuses.append(_deserialize(raw, c, b"AUVS" + bytes(i))[0])
        elif kind == 3:
            statuses.append(L.fmi2SetFMUstate(c, c_void_p(0x1000 + i)))
        else:
            statuses.append(1 if raw.instantiate(b"x", guid=b"{bad}") is None else 0)
    L.fmi2FreeInstance(c)
    return {"statuses": statuses, "after_ok": fresh_reference(raw) == ref}


def case_pool(raw):
    """Ten instantiate/free cycles of one name and two instances alive at once all give the same
    results, and sys.path grows by the resources folder once."""
    path0 = len(sys.path)
    runs = [fresh_reference(raw) for _ in range(10)]
    a = raw.instantiate(b"a")
    b = raw.instantiate(b"b")
    start(raw, a)
    start(raw, b)
    ra, rb = steps(raw, a), steps(raw, b)
    raw.lib.fmi2FreeInstance(a)
    raw.lib.fmi2FreeInstance(b)
    return {
        "sys_path_growth": len(sys.path) - path0,
        "all_equal": all(r == runs[0] for r in runs) and ra == runs[0] and rb == runs[0],
    }


def case_logging(raw):
    """Logging switches kept by the layer: errors always reach the host; debug messages follow
    loggingOn and the categories; an unknown category is refused."""
    L = raw.lib
    out = {}
    c = raw.instantiate(b"quiet", logging=0)
    n = len(raw.log)
    L.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)
    L.fmi2EnterInitializationMode(c)
    raw.set_real(c, ["c3"], [-1.0])  # a parameter out of range: the glue logs an error at exit
    L.fmi2ExitInitializationMode(c)
    out["quiet_errors"] = [(s, m) for s, _, m in raw.log[n:]]
    cats = (c_char_p * 1)(b"noSuchCategory")
    out["unknown_category"] = L.fmi2SetDebugLogging(c, 1, 1, cats)
    cats = (c_char_p * 1)(b"logStatusError")
    out["known_category"] = L.fmi2SetDebugLogging(c, 1, 1, cats)
    out["instance_names"] = sorted({name for _, name, _ in raw.log})
    L.fmi2FreeInstance(c)
    return out


def case_foreign_resources(raw, *other_dirs):
    """This FMU's GUID with the resources folder of another FMU, or of another build of this FMU: NULL
    and the message, nothing instantiated; this FMU's own folder still works."""
    out = {}
    for d in other_dirs:
        n = len(raw.log)
        c = raw.instantiate(b"foreign", resources=("file://" + os.path.join(d, "resources")).encode())
        out[d] = {"null": c is None, "messages": [m for _, _, m in raw.log[n:]]}
        if c is not None:
            raw.lib.fmi2FreeInstance(c)
    own = raw.instantiate(b"own")
    out["own_ok"] = own is not None
    if own is not None:
        start(raw, own)
        out["own_rows"] = len(steps(raw, own, n=3))
        raw.lib.fmi2FreeInstance(own)
    return out


def _altered_state(blob, change):
    """The serialized state with its JSON payload changed by ``change`` and a correct CRC-32."""
    ident_len = struct.unpack_from("<H", blob, 6)[0]
    ident = blob[16 : 16 + ident_len]
    payload = json.loads(blob[16 + ident_len :])
    change(payload)
    body = ident + json.dumps(payload).encode()
    return struct.pack("<4sHHII", b"AUVS", 1, len(ident), zlib.crc32(body), len(body) - len(ident)) + body


def case_refusals(raw):
    """Refusals the model decides (pythonfmu says fmi2OK): the statuses the layer answers, and the
    messages; a refused state leaves the instance unchanged."""
    L = raw.lib
    out = {}
    for label, params in (("out_of_range", {"c3": -1.0}), ("nan", {"psi0": float("nan")})):
        c = raw.instantiate(label.encode())
        n = len(raw.log)
        out[label] = {
            "statuses": start(raw, c, params=params),
            "step": L.fmi2DoStep(c, 0.0, H, 1),
            "step_again": L.fmi2DoStep(c, 0.0, H, 1),
            "get": raw.get_real(c, [SCENARIOS[raw.ident][2][0]])[0],
            "terminate": L.fmi2Terminate(c),
            "messages": [(st, m) for st, _, m in raw.log[n:]],
        }
        L.fmi2FreeInstance(c)
    # a state whose bytes are well formed (magic, CRC, identity) but whose content is not this model's
    c = raw.instantiate(b"state")
    start(raw, c)
    first = steps(raw, c, n=5)
    saved, blob = _state_blob(raw, c)
    out["format"] = blob[:4].decode("latin-1")
    cont = steps(raw, c, n=10, t0=5 * H, k0=5)
    assert L.fmi2SetFMUstate(c, saved) == OK
    results = {}
    for label, change in (
        ("wrong_type", lambda p: p["vars"].update(c3="fast")),
        ("missing_key", lambda p: p.pop("model")),
    ):
        bad = _altered_state(blob, change) if blob[:4] == b"AUVS" else json.dumps(change(json.loads(blob)) or {})
        n = len(raw.log)
        status, state = _deserialize(raw, c, bad)
        set_status = L.fmi2SetFMUstate(c, state) if status == OK else None
        results[label] = {"deserialize": status, "set": set_status, "messages": [(st, m) for st, _, m in raw.log[n:]]}
        if state.value:
            L.fmi2FreeFMUstate(c, byref(state))
    out["states"] = results
    out["unchanged"] = steps(raw, c, n=10, t0=5 * H, k0=5) == cont and len(first) == 5
    L.fmi2FreeInstance(c)
    return out


def case_stale_handles(raw):
    """Every entry point that takes a component, given a freed handle, the freed handle of an instance
    whose memory a new one reuses, and made-up ones: fmi2Error (fmi2FreeInstance: nothing), and the
    live instance is untouched."""
    L = raw.lib
    d, i, b = (c_double * 4)(), (c_int * 4)(), (c_char * 64)()
    vr = (c_uint * 1)(0)
    s = c_void_p()
    size = c_size_t()
    for name in ("GetStatus", "GetIntegerStatus", "GetStringStatus"):
        getattr(L, "fmi2" + name).argtypes = [c_void_p, c_int, c_void_p]
    L.fmi2SetRealInputDerivatives.argtypes = [c_void_p, POINTER(c_uint), c_size_t, POINTER(c_int), POINTER(c_double)]
    L.fmi2GetRealOutputDerivatives.argtypes = [c_void_p, POINTER(c_uint), c_size_t, POINTER(c_int), POINTER(c_double)]
    calls = {
        "SetDebugLogging": lambda c: L.fmi2SetDebugLogging(c, 1, 0, None),
        "SetupExperiment": lambda c: L.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0),
        "EnterInitializationMode": lambda c: L.fmi2EnterInitializationMode(c),
        "ExitInitializationMode": lambda c: L.fmi2ExitInitializationMode(c),
        "Terminate": lambda c: L.fmi2Terminate(c),
        "Reset": lambda c: L.fmi2Reset(c),
        "GetReal": lambda c: L.fmi2GetReal(c, vr, 1, d),
        "GetInteger": lambda c: L.fmi2GetInteger(c, vr, 1, i),
        "GetBoolean": lambda c: L.fmi2GetBoolean(c, vr, 1, i),
        "GetString": lambda c: L.fmi2GetString(c, vr, 1, (c_char_p * 1)()),
        "SetReal": lambda c: L.fmi2SetReal(c, vr, 1, d),
        "SetInteger": lambda c: L.fmi2SetInteger(c, vr, 1, i),
        "SetBoolean": lambda c: L.fmi2SetBoolean(c, vr, 1, i),
        "SetString": lambda c: L.fmi2SetString(c, vr, 1, (c_char_p * 1)(b"x")),
        "GetFMUstate": lambda c: L.fmi2GetFMUstate(c, byref(s)),
        "SetFMUstate": lambda c: L.fmi2SetFMUstate(c, c_void_p(1)),
        "FreeFMUstate": lambda c: L.fmi2FreeFMUstate(c, byref(c_void_p(1))),
        "SerializedFMUstateSize": lambda c: L.fmi2SerializedFMUstateSize(c, c_void_p(1), byref(size)),
        "SerializeFMUstate": lambda c: L.fmi2SerializeFMUstate(c, c_void_p(1), b, 64),
        "DeSerializeFMUstate": lambda c: L.fmi2DeSerializeFMUstate(c, b, 64, byref(c_void_p())),
        "GetDirectionalDerivative": lambda c: L.fmi2GetDirectionalDerivative(c, None, 0, None, 0, None, None),
        "SetRealInputDerivatives": lambda c: L.fmi2SetRealInputDerivatives(c, vr, 1, i, d),
        "GetRealOutputDerivatives": lambda c: L.fmi2GetRealOutputDerivatives(c, vr, 1, i, d),
        "DoStep": lambda c: L.fmi2DoStep(c, 0.0, H, 1),
        "CancelStep": lambda c: L.fmi2CancelStep(c),
        "GetStatus": lambda c: L.fmi2GetStatus(c, 0, byref(c_int())),
        "GetRealStatus": lambda c: L.fmi2GetRealStatus(c, 2, byref(c_double())),
        "GetIntegerStatus": lambda c: L.fmi2GetIntegerStatus(c, 0, byref(c_int())),
        "GetBooleanStatus": lambda c: L.fmi2GetBooleanStatus(c, 3, byref(c_int())),
        "GetStringStatus": lambda c: L.fmi2GetStringStatus(c, 0, byref(c_char_p())),
    }
    ref = fresh_reference(raw)
    old = raw.instantiate(b"same")
    L.fmi2FreeInstance(old)
    new = raw.instantiate(b"same")  # the reuse pool hands the freed instance's memory back
    start(raw, new)
    handles = {"freed": old, "one": 1, "small": 0x10000, "huge": 2**64 - 1, "neighbour": new ^ 0x10000}
    out = {"handles_differ": old != new, "calls": {}}
    for label, h in handles.items():
        out["calls"][label] = {name: call(h) for name, call in calls.items()}
        L.fmi2FreeInstance(h)
    out["new_runs"] = steps(raw, new) == ref
    L.fmi2FreeInstance(new)
    out["names"] = sorted(calls)
    return out


CASES = {
    "stale_handles": case_stale_handles,
    "foreign_resources": case_foreign_resources,
    "refusals": case_refusals,
    "instantiate": case_instantiate,
    "value_references": case_value_references,
    "lifecycle": case_lifecycle,
    "state_bytes": case_state_bytes,
    "fatal": case_fatal,
    "many_bad_calls": case_many_bad_calls,
    "pool": case_pool,
    "logging": case_logging,
}


if __name__ == "__main__":
    case, args = sys.argv[1], sys.argv[2:]
    library = os.environ.get("LAYER_CASES_LIBRARY")
    result = CASES[case](Raw(args[0], library), *args[1:])
    print(json.dumps(result))
