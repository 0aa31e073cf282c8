"""FMU-level fault scenarios, run by tests/test_fmu_faults.py in a child process: a crash of the
host then fails the calling test instead of killing the test session.

    python fmu_faults.py SCENARIO JSON_ARGS

prints one line of JSON with what it saw, then leaves with ``os._exit(0)`` (pythonfmu's exit
handler reads freed memory, see auvcosim.cli.entry). Every FMI status is recorded, never assumed:
the Python side returns fmi2OK and logs; the C library that forwards to pythonfmu's (another
part of the build) turns refusals into fmi2Error.
"""

import json
import math
import os
import random
import struct
import sys
import zlib

from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

LOG = []  # (instance name, status, message) of every message any instance sent


@fmi2CallbackLoggerTYPE
def _logger(env, name, status, category, message):
    LOG.append(((name or b"").decode(), int(status), (message or b"").decode("utf-8", "replace").replace("%%", "%")))


CALLBACKS = fmi2CallbackFunctions()
CALLBACKS.logger = _logger
CALLBACKS.allocateMemory = defaultCallbacks.allocateMemory
CALLBACKS.freeMemory = defaultCallbacks.freeMemory


class Fmu:
    """One instance, initialized with ``params``; variables by name."""

    def __init__(self, unzipdir, name, params=None):
        self.md = read_model_description(unzipdir)
        self.var = {v.name: v for v in self.md.modelVariables}
        self.name = name
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate(callbacks=CALLBACKS, loggingOn=True)
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for k, v in (params or {}).items():
            self.set(k, v)
        self.fmu.exitInitializationMode()

    def vr(self, name):
        return self.var[name].valueReference

    def set(self, name, value):
        var = self.var[name]
        if var.type == "Real":
            self.fmu.setReal([var.valueReference], [float(value)])
        elif var.type == "Integer":
            self.fmu.setInteger([var.valueReference], [int(value)])
        else:
            self.fmu.setBoolean([var.valueReference], [bool(value)])

    def outputs(self):
        return self.fmu.getReal([v.valueReference for v in self.md.modelVariables if v.causality == "output"])


def drive(inst, k0, n, h=1e-3):
    """``n`` steps from step ``k0`` with inputs that change every step; the outputs read at each step."""
    ins = [v.name for v in inst.md.modelVariables if v.causality == "input" and v.type == "Real"]
    rows = []
    for k in range(k0, k0 + n):
        for j, name in enumerate(ins):
            inst.set(name, 0.01 * math.sin(0.01 * k + j))
        rows.append(inst.outputs())
        inst.fmu.doStep(currentCommunicationPoint=k * h, communicationStepSize=h)
    return rows


def status_of(call):
    """0 (fmi2OK) or the status of the FMICallException fmpy raised."""
    try:
        call()
        return 0
    except FMICallException as exc:
        return int(exc.status)


def messages(since):
    return [m for _, status, m in LOG[since:] if status != 0]


def reframe(blob, payload=None, version=None, ident=None):
    """The state format of src/auvcosim/fmi/state.py rebuilt independently: change one field and
    recompute the lengths and the CRC-32, so that only the changed field is wrong."""
    magic, ver, l_id, _crc, l_p = struct.unpack_from("<4sHHII", blob)
    old_ident = blob[16 : 16 + l_id]
    old_payload = blob[16 + l_id : 16 + l_id + l_p]
    ident = old_ident if ident is None else ident
    payload = old_payload if payload is None else payload
    rest = ident + payload
    ver = ver if version is None else version
    return struct.pack("<4sHHII", magic, ver, len(ident), zlib.crc32(rest), len(payload)) + rest


def scenario_state(args):
    """Bad serialized states into an instance: each refused, logged, the instance unchanged."""
    ctl, plant = args["controller"], args["plant"]
    params = args.get("params", {})
    a = Fmu(ctl, "a", params)
    b = Fmu(ctl, "b", params)  # the untouched twin
    p = Fmu(plant, "p")
    drive(a, 0, 100)
    drive(b, 0, 100)
    drive(p, 0, 10)
    saved = a.fmu.getFMUstate()
    good = a.fmu.serializeFMUstate(saved)
    other = p.fmu.serializeFMUstate(p.fmu.getFMUstate())
    magic, version, l_id, crc, l_p = struct.unpack_from("<4sHHII", good)
    header = {
        "magic": magic.decode(),
        "version": version,
        "l_id": l_id,
        "l_p": l_p,
        "size": len(good),
        "crc_ok": zlib.crc32(good[16:]) == crc,
        "identity": good[16 : 16 + l_id].decode(),
        "payload": json.loads(good[16 + l_id :].decode()),
    }
    # a good round trip first: continue, restore the deserialized copy, continue again
    first = drive(a, 100, 50)
    since = len(LOG)
    restored = a.fmu.deSerializeFMUstate(good)
    a.fmu.setFMUstate(restored)
    second = drive(a, 100, 50)
    good_log = messages(since)
    drive(b, 100, 50)
    payload = good[16 + l_id :]
    flipped = bytearray(good)
    flipped[16 + l_id + l_p // 2] ^= 0x20
    decoded = json.loads(payload)
    wrong_keys = dict(decoded, extra=1)
    del wrong_keys["t0"]
    wrong_types = json.loads(payload)
    wrong_types["model"]["x"] = ["a"] * len(wrong_types["model"]["x"])
    short_x = json.loads(payload)
    short_x["model"]["x"] = short_x["model"]["x"][:-1]
    rng = random.Random(3)
    bad = [
        ("garbage", bytes(rng.randrange(256) for _ in range(400))),
        ("empty", b""),
        ("header only", good[:16]),
        ("truncated", good[: len(good) // 2]),
        ("padded", good + b"\0\0"),
        ("bad magic", b"XXXX" + good[4:]),
        ("wrong version", good[:4] + struct.pack("<H", 2) + good[6:]),
        ("flipped byte", bytes(flipped)),
        ("another FMU", other),
        ("another build", reframe(good, ident=header["identity"].split(":")[0].encode() + b":0123456789ab")),
        ("invalid JSON", reframe(good, payload=b'{"vars": [1, 2')),
        ("not UTF-8", reframe(good, payload=b"\xff\xfe{}")),
        ("wrong keys", reframe(good, payload=json.dumps(wrong_keys).encode())),
        ("wrong types", reframe(good, payload=json.dumps(wrong_types).encode())),
        ("wrong length", reframe(good, payload=json.dumps(short_x).encode())),
    ]
    attempts = []
    for i in range(max(20, len(bad))):
        label, blob = bad[i % len(bad)]
        since = len(LOG)
        holder = {}
        st1 = status_of(lambda blob=blob, h=holder: h.setdefault("s", a.fmu.deSerializeFMUstate(blob)))
        st2 = status_of(lambda h=holder: a.fmu.setFMUstate(h["s"])) if "s" in holder else None
        if "s" in holder:
            status_of(lambda h=holder: a.fmu.freeFMUstate(h["s"]))
        attempts.append({"label": label, "deserialize": st1, "set": st2, "log": messages(since)})
    # a state pointer of another FMU's instance, not serialized (the same process)
    since = len(LOG)
    p_state = p.fmu.getFMUstate()
    in_memory = {"set": status_of(lambda: a.fmu.setFMUstate(p_state)), "log": messages(since)}
    after_a = drive(a, 150, 50)
    after_b = drive(b, 150, 50)
    return {
        "in_memory_other": in_memory,
        "header": header,
        "round_trip_equal": first == second,
        "good_log": good_log,
        "attempts": attempts,
        "twin_equal": after_a == after_b,
        "twin_rows": len(after_a),
    }


def scenario_refs(args):
    """Value references that do not exist, are of another type, or may not be set now."""
    unz, params = args["unzipdir"], args.get("params", {})
    a = Fmu(unz, "a", params)
    b = Fmu(unz, "b", params)
    drive(a, 0, 20)
    drive(b, 0, 20)
    n = len(a.md.modelVariables)
    first_real_input = next(v for v in a.md.modelVariables if v.causality == "input" and v.type == "Real")
    param = next(v for v in a.md.modelVariables if v.causality == "parameter" and v.type == "Real")
    integer = next((v for v in a.md.modelVariables if v.type == "Integer"), None)
    output = next(v for v in a.md.modelVariables if v.causality == "output")
    target = a.var[args["wrap_target"]]  # the variable a wrapped reference 2^32 - k would hit
    wrap = 2**32 - (n - target.valueReference)
    good = first_real_input.valueReference
    cases = [
        ("one past the end", "setReal", [n]),
        ("2^31", "setReal", [2**31]),
        ("2^32 - 1", "setReal", [2**32 - 1]),
        (f"wraps onto {target.name}", "setReal", [wrap]),
        ("good then unknown", "setReal", [good, n + 5]),
        ("an output", "setReal", [output.valueReference]),
        ("a parameter after initialization", "setReal", [param.valueReference]),
        ("Real reference via setInteger", "setInteger", [good]),
        ("Real reference via setBoolean", "setBoolean", [good]),
    ]
    if integer is not None:
        cases.append(("Integer reference via setReal", "setReal", [integer.valueReference]))
    reals = [v.valueReference for v in a.md.modelVariables if v.type == "Real" and v.causality != "output"]
    ints = [v.valueReference for v in a.md.modelVariables if v.type == "Integer"]

    def snapshot():
        return a.fmu.getReal(reals), a.fmu.getInteger(ints) if ints else []

    results = []
    for label, fn, refs in cases:
        before = snapshot()
        since = len(LOG)
        value = {"setReal": 123.0, "setInteger": 7, "setBoolean": True}[fn]
        st = status_of(lambda fn=fn, refs=refs, value=value: getattr(a.fmu, fn)(refs, [value] * len(refs)))
        log = messages(since)
        results.append({"label": label, "refs": refs, "status": st, "log": log, "unchanged": snapshot() == before})
    gets = []
    for label, fn, refs in [
        ("get unknown", "getReal", [n]),
        ("get 2^31", "getReal", [2**31]),
        ("get good and unknown", "getReal", [output.valueReference, n]),
        ("get Real via getInteger", "getInteger", [output.valueReference]),
    ]:
        since = len(LOG)
        holder = {}
        st = status_of(lambda fn=fn, refs=refs, h=holder: h.setdefault("v", getattr(a.fmu, fn)(refs)))
        gets.append({"label": label, "status": st, "values": holder.get("v"), "log": messages(since)})
    wrapped_value = a.fmu.getReal([target.valueReference])[0]
    twin_value = b.fmu.getReal([target.valueReference])[0]
    after_a = drive(a, 20, 30)
    after_b = drive(b, 20, 30)
    return {
        "n": n,
        "sets": results,
        "gets": gets,
        "wrapped_target": [wrapped_value, twin_value],
        "twin_equal": after_a == after_b,
    }


if __name__ == "__main__":
    scenario, raw = sys.argv[1], sys.argv[2]
    result = {"state": scenario_state, "refs": scenario_refs}[scenario](json.loads(raw))
    print(json.dumps(result))
    sys.stdout.flush()
    os._exit(0)
