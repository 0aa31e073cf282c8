"""The C FMI layer's fast path (src/auvcosim/native/fmi/backend_python.c): fmi2DoStep and
fmi2Get/Set of inputs and outputs served by reading and writing the ModelSlave's value list through
the CPython stable ABI instead of calling its get_real / set_real / do_step by name. Whatever it
serves must be exactly what the method calls give: the same bits, statuses and log messages.
``AUVCOSIM_FMU_FAST=0`` (read at fmi2Instantiate and fmi2Reset) makes the layer call the methods;
both paths are compared here, in one process where possible. ``AUVCOSIM_FMU_TRACE=1`` makes the
layer say on stderr which path each instance takes.
"""

import ctypes
import json
import math
import os
import shutil
import subprocess
import sys
import threading
from ctypes import c_double, c_int, c_uint
from pathlib import Path

import pytest
from fmpy import read_model_description
from layer_cases import DISCARD, ERROR, FATAL, OK, SCENARIOS, Raw, start, steps
from test_c_host import libpython

ROOT = Path(__file__).resolve().parents[1]
N = 200  # communication steps per comparison


@pytest.fixture
def fast_env(monkeypatch, capfd):
    """set_mode("1") / set_mode("0"): the fast path on or off for the next fmi2Instantiate."""
    monkeypatch.setenv("AUVCOSIM_FMU_TRACE", "1")

    def set_mode(mode):
        monkeypatch.setenv("AUVCOSIM_FMU_FAST", mode)

    set_mode.capfd = capfd
    return set_mode


def claims(set_mode):
    """How many instances took the fast path since the last call (the layer's trace lines on stderr)."""
    return set_mode.capfd.readouterr().err.count(": fast path on")


def instantiate(raw, name, set_mode):
    """(component, 1 if the instance is on the fast path else 0)."""
    claims(set_mode)
    c = raw.instantiate(name)
    assert c is not None
    return c, claims(set_mode)


def run(raw, name, mode, set_mode, n=N):
    """Instantiate with the fast path on ("1") or off ("0"), initialize, step n times; (flag, rows)."""
    set_mode(mode)
    c, flag = instantiate(raw, name, set_mode)
    assert set(start(raw, c)) == {OK}
    rows = steps(raw, c, n=n)
    raw.lib.fmi2FreeInstance(c)
    return flag, rows


@pytest.mark.parametrize("fmu", sorted(SCENARIOS))
def test_each_fmu_gives_the_same_bits_on_both_paths(fmu, unzipped, fast_env):
    raw = Raw(unzipped[fmu])
    fast, rows_fast = run(raw, b"a", "1", fast_env)
    slow, rows_slow = run(raw, b"b", "0", fast_env)
    assert (fast, slow) == (1, 0)
    assert rows_fast == rows_slow  # exact floats
    assert all(math.isfinite(x) for row in rows_fast for x in row)
    assert not any(status >= ERROR for status, _, _ in raw.log), raw.log


def test_integer_and_boolean_gets_and_parameter_sets_agree(unzipped, fast_env):
    """Parameters are set through set_integer / set_boolean on both paths; Integer and Boolean gets may be fast."""
    raw = Raw(unzipped["AuvHeadingPlant"])
    seen = {}
    for mode in ("1", "0"):
        fast_env(mode)
        c, flag = instantiate(raw, b"p" + mode.encode(), fast_env)
        L = raw.lib
        assert L.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
        assert L.fmi2EnterInitializationMode(c) == OK
        ivr = (c_uint * 1)(raw.vars["n_substeps"].valueReference)
        bvr = (c_uint * 1)(raw.vars["disturbance"].valueReference)
        assert L.fmi2SetInteger(c, ivr, 1, (c_int * 1)(3)) == OK
        assert L.fmi2SetBoolean(c, bvr, 1, (c_int * 1)(0)) == OK
        assert L.fmi2ExitInitializationMode(c) == OK
        i_out, b_out = (c_int * 1)(), (c_int * 1)(7)
        assert L.fmi2GetInteger(c, ivr, 1, i_out) == OK and L.fmi2GetBoolean(c, bvr, 1, b_out) == OK
        rows = steps(raw, c, n=50)
        seen[mode] = (flag, i_out[0], b_out[0], rows)
        L.fmi2FreeInstance(c)
    assert seen["1"][0] == 1 and seen["0"][0] == 0
    assert seen["1"][1:3] == (3, 0) and seen["1"][1:] == seen["0"][1:]


def test_a_second_python_thread_and_two_threads_at_once(unzipped, fast_env):
    raw = Raw(unzipped["AttitudeController"])
    fast_env("1")
    _, reference = run(raw, b"main", "1", fast_env)
    results = {}

    def worker(key, name):
        c = raw.instantiate(name)
        start(raw, c)
        results[key] = steps(raw, c, n=N)
        raw.lib.fmi2FreeInstance(c)

    claims(fast_env)
    t = threading.Thread(target=worker, args=("alone", b"t1"))
    t.start()
    t.join(timeout=120)
    assert not t.is_alive() and claims(fast_env) == 1
    assert results["alone"] == reference
    pair = [threading.Thread(target=worker, args=(k, k.encode())) for k in ("x", "y")]
    for t in pair:
        t.start()
    for t in pair:
        t.join(timeout=120)
    assert claims(fast_env) == 2  # each thread's instance is on the fast path
    assert results["x"] == results["y"] == reference


def test_a_failing_input_fails_the_same_way_on_both_paths(unzipped, fast_env):
    """NaN input: fmi2Discard with the glue's message (status error, never fatal), state unchanged;
    a bad value reference: fmi2Error from the C checks, nothing set; then the run goes on."""
    raw = Raw(unzipped["RudderActuator"])
    outcome = {}
    for mode in ("1", "0"):
        fast_env(mode)
        c, flag = instantiate(raw, b"pct%", fast_env)  # a "%" in the name: the messages carry it doubled
        start(raw, c)
        before = steps(raw, c, n=10)
        n_log = len(raw.log)
        assert raw.set_real(c, ["delta_r_cmd"], [float("nan")]) == OK
        s_nan = raw.lib.fmi2DoStep(c, 10 * 1e-3, 1e-3, 1)
        s_get, after_nan = raw.get_real(c, ["delta_r", "fin1", "du_r"])
        bad = (c_uint * 1)(9999)
        s_bad = raw.lib.fmi2SetReal(c, bad, 1, (c_double * 1)(1.0))
        s_out = raw.set_real(c, ["delta_r"], [1.0])  # an output: may not be set
        log = [(st, m) for st, _, m in raw.log[n_log:]]
        rest = steps(raw, c, n=20, t0=10 * 1e-3, k0=10)
        outcome[mode] = (flag, s_nan, s_get, s_bad, s_out, before, after_nan, log, rest)
        raw.lib.fmi2FreeInstance(c)
    fast, slow = outcome["1"], outcome["0"]
    assert fast[0] == 1 and slow[0] == 0
    assert fast[1:5] == (DISCARD, OK, ERROR, ERROR)
    assert fast[6] == fast[5][-1]  # the refused step changed nothing
    assert fast[1:] == slow[1:]  # statuses, values, messages, the continued run: all the same
    statuses = [st for st, _ in fast[7]]
    assert FATAL not in statuses and statuses.count(ERROR) == 3
    nan_msg = fast[7][0][1]
    assert "input delta_r_cmd = nan" in nan_msg and "pct%%: input" in nan_msg and "step not taken" in nan_msg
    assert "value reference 9999" in fast[7][1][1] and "delta_r" in fast[7][2][1]


def test_reset_and_reuse_then_run_equal_a_fresh_instance(unzipped, fast_env):
    raw = Raw(unzipped["AuvHeadingPlant"])
    _, fresh = run(raw, b"fresh", "1", fast_env)
    fast_env("1")
    c, flag = instantiate(raw, b"r", fast_env)
    assert flag == 1
    start(raw, c, params={"psi0": 0.5, "w0": 0.1})
    steps(raw, c, n=37)
    claims(fast_env)
    assert raw.lib.fmi2Reset(c) == OK
    assert claims(fast_env) == 1  # the new Python instance is on the fast path again
    start(raw, c)
    assert steps(raw, c, n=N) == fresh
    # off at fmi2Reset: the instance's methods are called by name, same bits
    fast_env("0")
    assert raw.lib.fmi2Reset(c) == OK and claims(fast_env) == 0
    start(raw, c)
    assert steps(raw, c, n=N) == fresh
    raw.lib.fmi2FreeInstance(c)
    # freed and instantiated again under the same name
    fast_env("1")
    c, flag = instantiate(raw, b"r", fast_env)
    assert flag == 1
    start(raw, c)
    assert steps(raw, c, n=N) == fresh
    raw.lib.fmi2FreeInstance(c)


def test_fmu_states_on_the_fast_path_round_trip_bit_identically(unzipped, fast_env):
    raw = Raw(unzipped["AttitudeController"])
    L = raw.lib
    fast_env("1")
    c, flag = instantiate(raw, b"s", fast_env)
    assert flag == 1
    start(raw, c)
    steps(raw, c, n=50)
    state = ctypes.c_void_p()
    assert L.fmi2GetFMUstate(c, ctypes.byref(state)) == OK
    first = steps(raw, c, n=60, t0=0.05, k0=50)
    assert L.fmi2SetFMUstate(c, state) == OK
    second = steps(raw, c, n=60, t0=0.05, k0=50)
    assert L.fmi2FreeFMUstate(c, ctypes.byref(state)) == OK
    L.fmi2FreeInstance(c)
    _, straight = run(raw, b"s2", "0", fast_env, n=110)
    assert first == second == straight[50:]


def build_c_host(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    exe = tmp_path_factory.mktemp("chost") / "c_host"
    cmd = ["gcc", "-O2", "-Wall", "-Wextra", "-Werror", "-o", str(exe), str(ROOT / "tests" / "c_host.c"), "-ldl", "-lm"]
    subprocess.run(cmd, check=True, capture_output=True)
    return exe


SYSTEMS = r"""
import json, sys
from auvcosim.master import simulate
heading, climb = sys.argv[1], sys.argv[2]
rec_h = ["plant.psi", "plant.w", "actuator.delta_r", "controller.u"]
h = simulate(heading, parameter_set="C-asmc-do-aw-robust-bl", stop_time=3.0, record=rec_h)
rec_c = ["plant.theta", "plant.psi", "plant.z"]
c = simulate(climb, stop_time=4.0, record=rec_c)
out = {"heading": {k: [float(x).hex() for x in h[k]] for k in rec_h},
       "climb": {k: [float(x).hex() for x in c[k]] for k in rec_c}}
print(json.dumps(out))
"""


def test_heading_and_climb_systems_are_bit_identical_on_both_paths(ssp_dir):
    """Our master (PyDLL for these FMUs) on the Section 5 heading and Section 6 climb systems."""
    out = {}
    for mode in ("1", "0"):
        env = dict(os.environ, AUVCOSIM_FMU_FAST=mode, AUVCOSIM_FMU_TRACE="1")
        args = [sys.executable, "-c", SYSTEMS, str(ssp_dir / "heading.ssp"), str(ssp_dir / "climb.ssp")]
        proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=300, cwd=ROOT)
        assert proc.returncode == 0, proc.stderr[-3000:]
        out[mode] = json.loads(proc.stdout.strip().splitlines()[-1])
        out[mode]["paths"] = [
            line.split(": fast path ")[1] for line in proc.stderr.splitlines() if ": fast path " in line
        ]
    assert out["1"]["paths"] and set(out["1"]["paths"]) == {"on"}
    assert set(out["0"]["paths"]) == {"off: AUVCOSIM_FMU_FAST=0"}
    assert len(out["1"]["heading"]["plant.psi"]) == 3001
    assert out["1"]["heading"] == out["0"]["heading"]
    assert out["1"]["climb"] == out["0"]["climb"]
    assert len(set(out["1"]["heading"]["plant.psi"])) > 100  # it moved


@pytest.mark.parametrize("mode", ["1", "0"])
def test_a_c_host_without_python_of_its_own_gets_the_same_bits(mode, unzipped, tmp_path_factory):
    """The C host (tests/c_host.c), no Python of its own: the layer loads and starts the interpreter
    (AUVCOSIM_LIBPYTHON), each path serves the instance (AUVCOSIM_FMU_TRACE=1 makes the layer say which)
    and the outputs equal a Python host's."""
    lib = libpython()
    if lib is None:
        pytest.skip("this interpreter has no shared libpython")
    exe = build_c_host(tmp_path_factory)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "LD_PRELOAD")}
    env.update(AUVCOSIM_LIBPYTHON=str(lib), AUVCOSIM_FMU_FAST=mode, AUVCOSIM_FMU_TRACE="1")
    name = "AttitudeController"
    unzip = unzipped[name]
    md = read_model_description(unzip)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    _, inp, outs = SCENARIOS[name]
    args = [
        str(exe),
        str(Path(unzip, "binaries", "linux64", f"{name}.so")),
        md.guid,
        Path(unzip, "resources").as_uri(),
        "30",
        repr(1e-3),
        str(vr[inp]),
        ",".join(str(vr[o]) for o in outs),
        "-",
    ]
    proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    said = "fast path on" if mode == "1" else "fast path off: AUVCOSIM_FMU_FAST=0"
    assert f"AttitudeController: instance 'chost': {said}" in proc.stderr, proc.stderr
    rows = [[float(x) for x in line.split()] for line in proc.stdout.splitlines()]
    raw = Raw(unzip)
    c = raw.instantiate(b"py")
    start(raw, c)
    expected = steps(raw, c, n=30)
    raw.lib.fmi2FreeInstance(c)
    assert rows == expected
