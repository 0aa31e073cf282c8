"""The serialized-state format of src/auvcosim/fmi/state.py: layout, every refusal, no exception."""

import json
import math
import random
import struct
import zlib

import pytest

from auvcosim.fmi import state as S

IDENT = "AttitudeController:0123456789ab"
SCHEMA = {"x": [float, 3], "n": int, "held": (None, [float, 2]), "on": bool, "error": (None, str)}
PAYLOAD = {"x": [0.1, -1e-300, 2.0 / 3.0], "n": 7, "held": None, "on": True, "error": None}


def test_layout_is_the_documented_one():
    blob = S.encode(IDENT, PAYLOAD)
    magic, version, l_id, crc, l_p = struct.unpack_from("<4sHHII", blob)
    assert (magic, version, l_id) == (b"AUVS", 1, len(IDENT))
    assert len(blob) == 16 + l_id + l_p and crc == zlib.crc32(blob[16:])
    assert blob[16 : 16 + l_id].decode("ascii") == IDENT
    assert json.loads(blob[16 + l_id :].decode("utf-8")) == PAYLOAD


def test_round_trip_keeps_every_float_bit():
    payload = dict(PAYLOAD, x=[math.pi, 1e308, 5e-324], held=[-0.0, float("inf")])
    got, reason = S.decode(S.encode(IDENT, payload), IDENT, SCHEMA)
    assert reason is None
    assert [repr(v) for v in got["x"] + got["held"]] == [repr(v) for v in payload["x"] + payload["held"]]


def test_identity_from_the_bundle_package_name():
    assert S.identity("AuvHeadingPlant", "auvcosim_0123456789ab.fmi.base") == "AuvHeadingPlant:0123456789ab"
    assert S.identity("AuvHeadingPlant", "auvcosim.fmi.base") == "AuvHeadingPlant:000000000000"  # not a bundle


def _reframe(blob, **change):
    _, _, l_id, _, l_p = struct.unpack_from("<4sHHII", blob)
    ident = change.get("ident", blob[16 : 16 + l_id])
    body = change.get("body", blob[16 + l_id :])
    rest = ident + body
    return struct.pack("<4sHHII", b"AUVS", change.get("version", 1), len(ident), zlib.crc32(rest), len(body)) + rest


GOOD = S.encode(IDENT, PAYLOAD)


@pytest.mark.parametrize(
    "data,reason",
    [
        ("not bytes", "not bytes but str"),
        (b"", "too short: 0 bytes, the header alone has 16"),
        (GOOD[:15], "too short: 15 bytes"),
        (b"ABCD" + GOOD[4:], "bad magic b'ABCD'"),
        (GOOD[:4] + struct.pack("<H", 9) + GOOD[6:], "unsupported state format version 9 (this FMU reads version 1)"),
        (GOOD[:-1], "length mismatch"),
        (GOOD + b"x", "length mismatch"),
        (GOOD[:40] + bytes([GOOD[40] ^ 1]) + GOOD[41:], "checksum mismatch"),
        (_reframe(GOOD, ident=b"RudderActuator:0123456789ab"), "state of another FMU: 'RudderActuator:0123456789ab'"),
        (_reframe(GOOD, ident=b"AttitudeController:ffffffffffff"), "another build of AttitudeController"),
        (_reframe(GOOD, ident=b"Attitude\xffController"), "the identity is not ASCII"),
        (_reframe(GOOD, body=b"[1, 2"), "not valid UTF-8 JSON"),
        (_reframe(GOOD, body=b"\xc3\x28"), "not valid UTF-8 JSON"),
        (_reframe(GOOD, body=b"[" * 100000 + b"]" * 100000), "cannot decode the state: RecursionError"),
        (_reframe(GOOD, body=json.dumps(dict(PAYLOAD, n=1.5)).encode()), "state.n must be an integer"),
        (_reframe(GOOD, body=json.dumps(dict(PAYLOAD, n=True)).encode()), "state.n must be an integer"),
        (_reframe(GOOD, body=json.dumps(dict(PAYLOAD, x=[1, 2])).encode()), "state.x must have 3 entries, got 2"),
        (_reframe(GOOD, body=json.dumps(dict(PAYLOAD, held=[1, "a"])).encode()), "state.held[1] must be a number"),
        (_reframe(GOOD, body=json.dumps({"x": [1, 2, 3]}).encode()), "missing keys ['error', 'held', 'n', 'on']"),
        (_reframe(GOOD, body=b"null"), "state must be an object, got null"),
    ],
)
def test_every_defect_is_named(data, reason):
    got, why = S.decode(data, IDENT, SCHEMA)
    assert got is None and reason in why


def test_fuzzed_bytes_never_raise():
    rng = random.Random(11)
    for i in range(3000):
        blob = bytearray(GOOD)
        for _ in range(rng.randint(1, 4)):
            op = rng.randrange(3)
            pos = rng.randrange(len(blob) + 1)
            if op == 0 and blob:
                blob[min(pos, len(blob) - 1)] = rng.randrange(256)
            elif op == 1:
                del blob[pos : pos + rng.randint(1, 30)]
            else:
                blob[pos:pos] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 30)))
        if i % 3 == 0 and len(blob) >= 47:
            blob = bytearray(_reframe(bytes(blob[:16]) + bytes(blob[16:]), body=bytes(blob[47:])))
        got, why = S.decode(bytes(blob), IDENT, SCHEMA)
        assert (got is None) != (why is None)
