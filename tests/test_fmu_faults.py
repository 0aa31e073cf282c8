"""FMU-level faults through fmpy, each in a child process (tests/fmu_faults.py): a crash of the
host fails the test instead of killing the test session.

Until the C library that forwards to pythonfmu's lands, the Python side answers every refusal
with fmi2OK and a log message; the tests accept fmi2OK with the message, or fmi2Error (the
library's answer), and never fmi2Fatal or a crash.
"""

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
OK, ERROR = 0, 3


def run_scenario(name, args, tmp_path):
    out = subprocess.run(
        [sys.executable, str(HERE / "fmu_faults.py"), name, json.dumps(args)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=300,
    )
    assert out.returncode == 0, f"the host process died ({out.returncode}): {out.stderr[-2000:]}"
    return json.loads(out.stdout.strip().splitlines()[-1])


def bundle_hash(unzipdir):
    (pkg,) = [p.name for p in (Path(unzipdir) / "resources").iterdir() if p.name.startswith("auvcosim_")]
    return pkg[len("auvcosim_") :]


EXPECTED_REASON = {
    "garbage": "bad magic",
    "empty": "too short: 0 bytes",
    "header only": "length mismatch",
    "truncated": "length mismatch",
    "padded": "length mismatch",
    "bad magic": "bad magic b'XXXX'",
    "wrong version": "unsupported state format version 2",
    "flipped byte": "checksum mismatch",
    "another FMU": "state of another FMU: 'AuvHeadingPlant:",
    "another build": "state of another build of AttitudeController (source hash 0123456789ab",
    "invalid JSON": "not valid UTF-8 JSON",
    "not UTF-8": "not valid UTF-8 JSON",
    "wrong keys": "missing keys ['t0'], unknown keys ['extra']",
    "wrong types": "state.model.x[0] must be a number",
    "wrong length": "state.model.x must have 13 entries, got 12",
}


@pytest.fixture(scope="module")
def state_run(unzipped, tmp_path_factory):
    args = {"controller": str(unzipped["AttitudeController"]), "plant": str(unzipped["AuvHeadingPlant"])}
    return run_scenario("state", args, tmp_path_factory.mktemp("faults"))


def test_serialized_state_has_the_documented_format(state_run, unzipped):
    h = state_run["header"]
    assert (h["magic"], h["version"], h["crc_ok"]) == ("AUVS", 1, True)
    assert h["size"] == 16 + h["l_id"] + h["l_p"]
    assert h["identity"] == "AttitudeController:" + bundle_hash(unzipped["AttitudeController"])
    assert re.fullmatch(r"AttitudeController:[0-9a-f]{12}", h["identity"])
    payload = h["payload"]
    assert set(payload) == {"vars", "t0", "error", "initialized", "model"}
    assert payload["initialized"] is True and payload["error"] is None
    assert len(payload["model"]["x"]) == 13 and payload["model"]["n"] == 100
    assert state_run["round_trip_equal"] and state_run["good_log"] == []


def test_bad_states_are_refused_logged_and_change_nothing(state_run):
    attempts = state_run["attempts"]
    assert len(attempts) >= 20  # 20 bad attempts in one process, and the process lived
    assert {a["label"] for a in attempts} == set(EXPECTED_REASON)
    for a in attempts:
        assert a["deserialize"] in (OK, ERROR) and a["set"] in (OK, ERROR, None), a
        if a["deserialize"] == OK and a["set"] == OK:  # the Python side refused and logged
            text = " | ".join(a["log"])
            assert "fmi2SetFMUstate refused, the instance is unchanged" in text, a
            assert EXPECTED_REASON[a["label"]] in text, a
        else:  # the C library refused: it logs too
            assert a["log"], a
    other = state_run["in_memory_other"]  # another FMU's state pointer, never serialized
    assert other["set"] in (OK, ERROR)
    if other["set"] == OK:
        assert "state of 'AuvHeadingPlant:" in " | ".join(other["log"])
    assert state_run["twin_equal"] and state_run["twin_rows"] == 50  # continues like the untouched twin


@pytest.mark.parametrize(
    "fmu,target,params",
    [
        ("AuvHeadingPlant", "psi0", {}),
        ("AttitudeController", "c3_hat_0", {"law": 3}),
        ("RudderActuator", "delta_max", {}),
    ],
)
def test_wrong_value_references_change_nothing(unzipped, tmp_path, fmu, target, params):
    r = run_scenario("refs", {"unzipdir": str(unzipped[fmu]), "params": params, "wrap_target": target}, tmp_path)
    for case in r["sets"]:
        assert case["status"] in (OK, ERROR), case
        assert case["unchanged"], case  # not one value changed, the good reference of a mixed call neither
        text = " | ".join(case["log"])
        assert "refused, nothing was set" in text or case["status"] == ERROR, case
        if case["status"] == OK:
            bad = [v for v in case["refs"] if v >= r["n"]]
            assert all(str(v) in text for v in bad), case  # names the reference as the importer sent it
    by_label = {c["label"]: " | ".join(c["log"]) for c in r["sets"]}
    if r["sets"][0]["status"] == OK:
        assert "does not exist (this FMU has 0 to" in by_label["one past the end"]
        assert "4294967295 (received as -1)" in by_label["2^32 - 1"]
        assert "which cannot be set" in by_label["an output"]
        assert "cannot be set after initialization" in by_label["a parameter after initialization"]
        assert "not of type Integer" in by_label["Real reference via setInteger"]
    for g in r["gets"]:
        assert g["status"] in (OK, ERROR), g
        if g["status"] == OK:
            assert all(v == 0 for v in g["values"]) and g["log"], g  # zeros, and why
    assert r["wrapped_target"][0] == r["wrapped_target"][1]
    assert r["twin_equal"]
