"""The C FMI layer under the pythonfmu FMUs (src/auvcosim/native/fmi, python backend), at the FMU level.

Each fault case runs in its own process (tests/layer_cases.py) so that a segmentation fault fails
the test instead of ending the session; the cases call the FMU's binary through raw ctypes and
leave the process normally (the exit itself is checked). Two kinds of FMU are used: the project's
FMUs as built, and a plant and an actuator whose bundled glue carries a test-only encoder of the
AUVS state format (so the layer's state checks are on whatever the glue's own encoder writes yet).
"""

import json
import os
import struct
import subprocess
import sys
import zlib
from pathlib import Path

import pytest
from fmpy import extract, read_model_description
from fmu_util import Instance, state_round_trip

from auvcosim.build import build_fmu
from auvcosim.fmi import layer

HERE = Path(__file__).resolve().parent
CASES = HERE / "layer_cases.py"
OK, WARNING, DISCARD, ERROR, FATAL = range(5)

# test-only: the AUVS serialized-state format of docs/interop.md, appended to the bundled glue
AUVS_ENCODER = b"""

# --- appended by tests/test_layer_faults.py: AUVS serialized states (docs/interop.md) ---
import json as _auvs_json
import struct as _auvs_struct
import zlib as _auvs_zlib


def _auvs_identity(cls):  # the model identifier and the hash in the bundle package's name auvcosim_<hash>
    return cls.__name__ + ":" + __name__.split(".")[0].split("_")[1]


def _auvs_to_bytes(cls, state):
    ident = _auvs_identity(cls).encode("ascii")
    payload = _auvs_json.dumps(state).encode("utf-8")
    body = ident + payload
    head = _auvs_struct.pack("<4sHHII", b"AUVS", 1, len(ident), _auvs_zlib.crc32(body), len(payload))
    return head + body


def _auvs_from_bytes(cls, data):
    n = _auvs_struct.unpack_from("<H", data, 6)[0]
    return _auvs_json.loads(bytes(data[16 + n :]).decode("utf-8"))


ModelSlave._fmu_state_to_bytes = classmethod(_auvs_to_bytes)
ModelSlave._fmu_state_from_bytes = classmethod(_auvs_from_bytes)
"""


def _with_encoder(rel, data):
    return data + AUVS_ENCODER if rel.endswith("/fmi/base.py") else data


@pytest.fixture(scope="session")
def auvs_fmus(tmp_path_factory):
    """Plant and actuator built with the test encoder: {name: (BuiltFmu, unzip dir)}."""
    out = tmp_path_factory.mktemp("auvs")
    result = {}
    for name in ("AuvHeadingPlant", "RudderActuator"):
        fmu = build_fmu(name, out / "fmus", patch=_with_encoder, platforms=("linux64",))
        result[name] = (fmu, extract(str(fmu.path), unzipdir=str(out / name)))
    return result


def run_case(case, *dirs, env=None, timeout=120):
    """Run one case of tests/layer_cases.py in a fresh process; its JSON result."""
    proc = subprocess.run(
        [sys.executable, str(CASES), case, *map(str, dirs)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, **(env or {})},
    )
    assert proc.returncode == 0, f"case {case} exited with {proc.returncode}: {proc.stderr[-3000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_wrong_guid_model_exchange_and_bad_arguments_refuse_instantiation(unzipped):
    r = run_case("instantiate", unzipped["AuvHeadingPlant"])
    guid = read_model_description(unzipped["AuvHeadingPlant"]).guid
    for key in (
        "guid",
        "guid_null",
        "model_exchange",
        "kind_7",
        "name_null",
        "name_blank",
        "resources_null",
        "resources_http",
        "resources_empty",
        "resources_missing",
        "resources_not_fmu",
        "resources_remote_host",
        "callbacks_null",
        "logger_null",
    ):
        assert r[key]["null"], key
    (msg,) = r["guid"]["messages"]
    assert "{00000000-1111-4222-8333-444444444444}" in msg and guid in msg  # both GUIDs
    assert "fmi2ModelExchange" in r["model_exchange"]["messages"][0]
    assert "Co-Simulation only" in r["model_exchange"]["messages"][0]
    assert "instance name is NULL" in r["name_null"]["messages"][0]
    assert "scheme other than file" in r["resources_http"]["messages"][0]
    assert "slavemodule.txt" in r["resources_missing"]["messages"][0]
    assert "host other than localhost" in r["resources_remote_host"]["messages"][0]
    assert r["plain_path_ok"] and r["after_ok"]


@pytest.mark.parametrize("kind", ["project", "auvs"])
def test_bad_value_references_fail_and_change_nothing(kind, unzipped, auvs_fmus):
    unzip = unzipped["AuvHeadingPlant"] if kind == "project" else auvs_fmus["AuvHeadingPlant"][1]
    r = run_case("value_references", unzip)
    calls = r["calls"]
    assert len(calls) == 44
    for label, res in calls.items():
        assert res["status"] == ERROR, label
        assert len(res["messages"]) == 1, label
    for unknown in (18, 1000, 2**31, 2**31 + 10, 2**32 - 1):
        for fn in ("GetReal", "SetReal", "GetInteger", "SetInteger", "GetBoolean", "SetBoolean"):
            msg = calls[f"{fn} {unknown}"]["messages"][0]
            typ = {"Real": "a Real", "Integer": "an Integer", "Boolean": "a Boolean"}[fn[3:]]
            assert f"value reference {unknown} is not {typ} variable of AuvHeadingPlant" in msg, msg
    msg = calls["GetInteger of a Real"]["messages"][0]
    assert "value reference 10 is the Real variable 'psi0', not an Integer variable" in msg
    assert "variable 'psi') may not be set" in calls["SetReal of an output"]["messages"][0]
    assert "value reference 2147483648" in calls["good then bad in one call"]["messages"][0]
    assert "NULL value array" in calls["SetReal NULL values"]["messages"][0]
    assert r["unchanged"], "a refused call changed the results"
    assert r["after_ok"]
    assert r["psi0_after_wrapped_set"] == r["psi0_start"]  # 2^32 - 2^31 + 10 did not wrap onto psi0


def test_lifecycle_misuse_is_refused_without_a_crash(unzipped):
    r = run_case("lifecycle", unzipped["AuvHeadingPlant"])
    refused = [
        "step_before_init",
        "exit_before_enter",
        "terminate_before_init",
        "setup_after_init",
        "enter_twice",
        "set_state_bogus",
        "set_state_null",
        "serialize_small_buffer",
        "serialize_null_buffer",
        "get_state_into_garbage",
        "free_state_twice",
        "set_freed_state",
        "cancel_step",
        "directional_derivative",
        "set_other_instance_state",
        "step_after_terminate",
        "set_after_terminate",
        "call_after_free",
    ]
    for key in refused:
        assert r[key] == ERROR, key
    assert r["null_component"] == [ERROR] * 3
    assert r["get_state"] == r["size"] == r["free_state"] == r["free_null_state"] == OK
    assert r["state_nulled"]
    assert len(r["messages"]) == 15
    assert r["still_ok"] and r["after_reset_ok"]
    assert r["terminate"] == r["reset"] == OK
    assert r["last_successful_time"][0] == OK and abs(r["last_successful_time"][1] - 0.03) < 1e-12


def test_bad_state_bytes_of_every_kind_are_refused_and_leave_the_instance_unchanged(auvs_fmus):
    plant, actuator = auvs_fmus["AuvHeadingPlant"], auvs_fmus["RudderActuator"]
    assert plant[0].state_check and actuator[0].state_check
    r = run_case("state_bytes", plant[1], actuator[1])
    expect = {
        "empty": "too short: 0 bytes",
        "too_short": "too short: 10 bytes",
        "header_only": "length mismatch",
        "bad_magic": "bad magic 'JSON'",
        "plain_json": "bad magic '{\"va'",
        "version_2": "format version 2",
        "truncated": "length mismatch",
        "trailing_byte": "length mismatch",
        "id_length_wrong": "length mismatch",
        "checksum": "checksum mismatch",
        "checksum_in_identity": "checksum mismatch",
        "other_fmu_state": "belongs to 'RudderActuator:",
        "other_build_state": "belongs to 'AuvHeadingPlant:000000000000'",
        "garbage": "bad magic '\\x00\\x01\\x02\\x03'",
    }
    assert set(r["cases"]) == set(expect)
    for key, words in expect.items():
        res = r["cases"][key]
        assert res["status"] == ERROR, key
        assert res["untouched"], key
        (msg,) = res["messages"]
        assert msg.startswith("fmi2DeSerializeFMUstate refused: ") and words in msg, (key, msg)
        assert msg.endswith("the instance is unchanged"), msg
    assert r["valid"] == {"status": OK, "set": OK}
    assert r["restored_equal"]
    assert r["identity"] == "AuvHeadingPlant:" + _source_hash(plant[1])  # the build's source hash


def test_fatal_instances_are_quarantined_and_the_process_survives(auvs_fmus):
    # the test-only decoder raises on a well-formed header around an unreadable payload: an exception
    # escaping the FMU's Python code, which the layer answers fmi2Fatal: 20 such instances, every later
    # call refused by the layer, then a good run
    r = run_case("fatal", auvs_fmus["AuvHeadingPlant"][1])
    assert r["statuses"] == [[FATAL] * 5] * 20
    assert r["after_ok"]
    assert "only fmi2FreeInstance is allowed" in r["last"]


def test_the_project_decoder_never_lets_a_bad_payload_go_fatal(unzipped):
    # the same poisoned state for the project's FMU: its decoder reports it and raises nothing, so
    # the instance stays usable (doStep, get, terminate, reset all OK) in each of the 20 rounds
    r = run_case("fatal", unzipped["AuvHeadingPlant"])
    assert r["statuses"] == [[OK] * 5] * 20
    assert r["after_ok"]


def test_fifty_bad_calls_then_a_good_run(auvs_fmus):
    r = run_case("many_bad_calls", auvs_fmus["AuvHeadingPlant"][1])
    # SetReal >= 2^31, GetInteger of a Real, bad state bytes, a foreign state pointer: fmi2Error;
    # a wrong GUID: no instance (1 here)
    assert r["statuses"] == [ERROR, ERROR, ERROR, ERROR, 1] * 10
    assert r["after_ok"]


def test_freed_and_new_instances_give_the_same_results_and_sys_path_does_not_grow(unzipped):
    r = run_case("pool", unzipped["AuvHeadingPlant"])
    assert r["all_equal"]
    assert r["sys_path_growth"] == 1  # the resources folder, once


def test_errors_reach_the_host_with_logging_off_and_categories_are_checked(unzipped):
    r = run_case("logging", unzipped["AuvHeadingPlant"])
    (status, msg), *_ = r["quiet_errors"]
    assert status == ERROR and "c3 = -1.0" in msg
    assert r["unknown_category"] == ERROR and r["known_category"] == OK
    assert r["instance_names"] == ["quiet"]


def _fmpy_round_trip(unzip):
    inst = Instance(unzip, name="rt", params={"psi0": 0.05})
    inst.exit_init()

    def run():
        rows = []
        for k in range(20):
            inst.set("delta_r", 0.01 * (k % 7))
            inst.step(k * 1e-3, 1e-3)
            rows.append(inst.get(["psi", "w", "beta"]))
        return rows

    first, second, third = state_round_trip(inst, run)
    inst.free()
    return first, second, third


def test_state_serialized_through_fmpy_round_trips_through_the_checker(auvs_fmus):
    """fmpy's get/serialize/deserialize/set through the layer's format check: bit-identical."""
    first, second, third = _fmpy_round_trip(auvs_fmus["AuvHeadingPlant"][1])
    assert first == second == third and len(first) == 20


def test_project_fmu_state_round_trips_through_the_checker(fmu_dir, unzipped):
    """The same with the project's own FMU, once its glue encodes the AUVS format (docs/interop.md)."""
    probe = Instance(unzipped["AuvHeadingPlant"], name="probe")
    probe.exit_init()
    blob = probe.fmu.serializeFMUstate(probe.fmu.getFMUstate())
    probe.free()
    if bytes(blob[:4]) != layer.STATE_MAGIC:
        pytest.skip("the project's FMUs still serialize plain JSON: the glue's AUVS encoder is not merged yet")
    assert layer.state_problem(bytes(blob), "AuvHeadingPlant:" + _source_hash(unzipped["AuvHeadingPlant"])) is None
    first, second, third = _fmpy_round_trip(unzipped["AuvHeadingPlant"])
    assert first == second == third and len(first) == 20


def _source_hash(unzip):
    (package,) = [p.name for p in Path(unzip, "resources").iterdir() if p.name.startswith("auvcosim_")]
    return package.split("_")[1]


def test_state_format_reference_implementation():
    """layer.pack_state / layer.state_problem (the build's probe of the encoder) follow the documented layout."""
    ident = "AuvHeadingPlant:" + "0" * 12
    good = layer.pack_state(ident, b'{"a": 1}')
    assert layer.state_problem(good, ident) is None
    assert good[:4] == b"AUVS" and struct.unpack_from("<HHII", good, 4) == (1, len(ident), zlib.crc32(good[16:]), 8)
    assert "too short" in layer.state_problem(good[:15], ident)
    assert "bad magic" in layer.state_problem(b"XXXX" + good[4:], ident)
    assert "format version 2" in layer.state_problem(layer.pack_state(ident, b"{}", version=2), ident)
    assert "length mismatch" in layer.state_problem(good + b"!", ident)
    assert "checksum" in layer.state_problem(good[:-1] + b"2", ident)
    assert "belongs to" in layer.state_problem(layer.pack_state("RudderActuator:" + "0" * 12, b"{}"), ident)


def test_resources_of_another_fmu_or_build_are_refused_at_instantiation(unzipped, auvs_fmus):
    # this GUID with RudderActuator's folder, or with the folder of another build of AuvHeadingPlant
    # (other bundled sources: another slave module), would have pythonfmu serve that other model
    others = [str(unzipped["RudderActuator"]), str(auvs_fmus["AuvHeadingPlant"][1])]
    r = run_case("foreign_resources", unzipped["AuvHeadingPlant"], *others)
    for d in others:
        assert r[d]["null"], d
        (msg,) = r[d]["messages"]
        assert "resources folder of '" in msg and "another FMU or another build" in msg, msg
        assert "this FMU is 'auvheadingplant_" in msg, msg
    assert "rudderactuator_" in r[others[0]]["messages"][0]
    assert r["own_ok"] and r["own_rows"] == 3


@pytest.mark.parametrize("fast", ["1", "0"])
def test_refusals_decided_by_the_model_are_answered_fmi2error(unzipped, fast):
    # the model can only log them (status fmi2Error during the call): the layer answers the call fmi2Error
    r = run_case("refusals", unzipped["AuvHeadingPlant"], env={"AUVCOSIM_FMU_FAST": fast})
    for label, words in (("out_of_range", "c3 = -1.0 1/s2 is out of range"), ("nan", "psi0 = nan is not allowed")):
        res = r[label]
        assert res["statuses"] == [OK, OK, OK, ERROR], label  # setup, enter, set, exit: exit refuses
        # then, as documented, every step is refused with fmi2Discard and the message again
        assert res["step"] == res["step_again"] == DISCARD and res["get"] == OK and res["terminate"] == OK
        assert [st for st, _ in res["messages"]] == [ERROR] * 3 and all(words in m for _, m in res["messages"])
    assert r["format"] == "AUVS"
    for label, res in r["states"].items():
        assert res["deserialize"] == OK and res["set"] == ERROR, label  # the content is checked at set
        ((status, msg),) = res["messages"]
        assert status == ERROR and "fmi2SetFMUstate refused, the instance is unchanged" in msg
    assert r["unchanged"]


def test_every_entry_point_refuses_freed_stale_and_made_up_handles(unzipped):
    r = run_case("stale_handles", unzipped["AuvHeadingPlant"])
    assert len(r["names"]) == 30  # the 34 FMI functions but Instantiate, FreeInstance and the two without a component
    assert r["handles_differ"]
    for label, calls in r["calls"].items():
        assert calls == dict.fromkeys(r["names"], ERROR), label
    assert r["new_runs"]  # the instance that reuses the freed one's memory was not touched
