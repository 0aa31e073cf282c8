"""The five FMI 3.0 model FMUs through fmpy: validation, FMU == pure model bit for bit, the fin array,
the start time, state save/restore, the bad-input policy, the readmes."""

import math
import subprocess
import sys
import textwrap

import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from fmu3_util import Instance3

from auvcosim.build import FMU_SOURCES
from auvcosim.build3 import FMU3_SOURCES, ROOT, build_fmu3, load_class3
from auvcosim.fmi3.description import render_readme
from auvcosim.models import actuator as A
from auvcosim.models import controller as C
from auvcosim.models import guidance as G
from auvcosim.models import heading as H
from auvcosim.models import sixdof as S
from auvcosim.models.params import fmu_defaults

DEG = math.pi / 180
H_STEP = 1e-3
FINS = ("fin1", "fin2", "fin3", "fin4")
ACT_OUTS = ("delta_r", "delta_e", "delta_d", "du_r", "du_e", "du_d")


def get_all(inst, names):
    """The values of ``names`` in one fmi3GetFloat64 call, arrays flattened."""
    vrs = [inst.vars[n].valueReference for n in names]
    n = sum(math.prod(inst.vars[x].shape) if inst.vars[x].shape else 1 for x in names)
    return list(inst.fmu.getFloat64(vrs, nValues=n))


def step_ok(inst, t, h):
    """fmi3DoStep; True, or False when the FMU returned fmi3Discard (fmpy raises on it)."""
    try:
        inst.step(t, h)
    except FMICallException as exc:
        assert exc.status == 2, exc  # discard, never error or fatal
        return False
    return True


def test_the_five_models_are_built_with_the_fmi2_identifiers_and_validate(models3_dir):
    assert sorted(FMU3_SOURCES) == sorted(FMU_SOURCES)
    for name in FMU3_SOURCES:
        path = models3_dir / f"{name}.fmu"
        assert validate_fmu(str(path)) == [], name
        md = read_model_description(str(path))
        assert md.fmiVersion == "3.0" and md.coSimulation.modelIdentifier == name


def test_a_second_build_is_byte_identical(models3_dir, tmp_path):
    again = build_fmu3("RudderActuator", tmp_path, validate=False)
    assert again.path.read_bytes() == (models3_dir / "RudderActuator.fmu").read_bytes()


def test_actuator_declares_the_fin_array_beside_the_scalar_deflections(models3_dir):
    md = read_model_description(str(models3_dir / "RudderActuator.fmu"))
    v = {x.name: x for x in md.modelVariables}
    assert v["fin"].type == "Float64" and v["fin"].shape == (4,) and v["fin"].unit == "rad"
    assert v["fin"].declaredType is None and v["fin"].displayUnit == "deg"
    assert not any(n in v for n in FINS)
    assert all(v[n].shape == () for n in ACT_OUTS)
    deps = {o.variable.name: sorted(d.name for d in o.dependencies) for o in md.outputs}
    assert deps["fin"] == deps["delta_r"] == ["delta_d_cmd", "delta_e_cmd", "delta_r_cmd"]
    assert v["time"].causality == "independent" and v["time"].valueReference == len(md.modelVariables) - 1


def _plant_inputs(k):
    t = k * H_STEP
    return t, 0.05 * math.sin(3 * t) + 0.02, 0.3 * math.cos(2 * t)


def test_plant_fmu_equals_model_bit_for_bit(unzipped_models3):
    params = dict(psi0=10 * DEG, w0=3 * DEG, beta0=0.01, disturbance=True, n_substeps=2)
    inst = Instance3(unzipped_models3["AuvHeadingPlant"], params=params)
    inst.exit_init()
    model = H.HeadingPlant(H.HeadingParams(disturbance=True), 10 * DEG, 3 * DEG, 0.01, substeps=2)
    names = ["psi", "w", "beta", "d"]
    for k in range(500):
        t, u, d = _plant_inputs(k)
        inst.set("delta_r", u)
        inst.set("D", d)
        ref = model.outputs()
        assert get_all(inst, names) == [ref[n] for n in names], k
        inst.step(t, H_STEP)
        model.step(t, H_STEP, u, d)
        assert inst.get("time") == t + H_STEP
    assert abs(model.outputs()["psi"] - 10 * DEG) > 1e-3  # the run went somewhere
    inst.free()


def test_plant_takes_the_start_time_from_the_first_step(unzipped_models3):
    """pythonfmu3 drops fmi3EnterInitializationMode's startTime: the first doStep gives it (d(t) shows it)."""
    t0 = 0.75
    inst = Instance3(unzipped_models3["AuvHeadingPlant"], start=t0, params=dict(disturbance=True))
    inst.exit_init()
    model = H.HeadingPlant(H.HeadingParams(disturbance=True), 10 * DEG, 3 * DEG, 0.0, t0=t0)
    names = ["psi", "w", "beta", "d"]
    for k in range(200):
        t = t0 + k * H_STEP
        inst.set("delta_r", 0.01)
        inst.step(t, H_STEP)
        model.step(t, H_STEP, 0.01, 0.0)
        ref = model.outputs()
        assert get_all(inst, names) == [ref[n] for n in names], k
    inst.free()


@pytest.mark.parametrize("layout,allocation,tau", [(0, 0, 0.0), (1, 1, 0.0), (1, 0, 0.02)])
def test_actuator_fmu_equals_model_bit_for_bit(unzipped_models3, layout, allocation, tau):
    inst = Instance3(
        unzipped_models3["RudderActuator"], params=dict(layout=layout, allocation=allocation, tau_servo=tau)
    )
    inst.exit_init()
    model = A.Actuator(A.ActuatorParams(layout=layout, allocation=allocation, tau_servo=tau))
    for k in range(300):
        t = k * H_STEP
        cmd = (0.4 * math.sin(5 * t), 0.3 * math.cos(3 * t), 0.1 * math.sin(t))
        for n, v in zip(("delta_r_cmd", "delta_e_cmd", "delta_d_cmd"), cmd):
            inst.set(n, v)
        ref = model.outputs(*cmd)
        assert get_all(inst, ["fin", *ACT_OUTS]) == [ref[n] for n in FINS + ACT_OUTS], k
        inst.step(t, H_STEP)
        model.step(t, H_STEP, *cmd)
    inst.free()


def test_fin_array_is_the_x_fin_mixing_of_the_model(unzipped_models3):
    """layout = 1: fin = sat(DZ(M [d e r]')) per fin, M the X-fin matrix (paper notes §3)."""
    inst = Instance3(unzipped_models3["RudderActuator"], params=dict(layout=1))
    inst.exit_init()
    p = A.ActuatorParams(layout=1)
    seen = set()
    for r, e, d in [(0.1, 0.0, 0.0), (0.0, 0.1, 0.0), (0.0, 0.0, 0.1), (0.05, -0.08, 0.03), (0.5, 0.5, -0.5)]:
        inst.set("delta_r_cmd", r)
        inst.set("delta_e_cmd", e)
        inst.set("delta_d_cmd", d)
        fins, _ = A.static_fins(p, d, e, r)
        got = inst.get("fin")
        assert got == list(fins)
        seen.add(tuple(x > 0 for x in got))
    # the pure yaw command: fins 2 and 3 (+r in M) positive, fins 1 and 4 (-r) negative
    inst.set("delta_r_cmd", 0.1)
    inst.set("delta_e_cmd", 0.0)
    inst.set("delta_d_cmd", 0.0)
    f1, f2, f3, f4 = inst.get("fin")
    assert f2 > 0 and f3 > 0 and f1 < 0 and f4 < 0
    assert len(seen) >= 4  # the commands drove the fins into different sign patterns
    inst.free()


def _controller_inputs(k):
    return (
        0.2 * math.sin(k * H_STEP),
        0.2 * math.cos(k * H_STEP),
        0.01 * math.sin(7 * k * H_STEP),
        0.05 * math.sin(2 * k * H_STEP),
        -0.01 * (k % 3 == 0),
        0.5,
    )


@pytest.mark.parametrize(
    "law,mode,switching,period,t0", [(0, 0, 0, 1e-3, 0.0), (3, 1, 1, 5e-3, 0.0), (2, 1, 0, 2e-3, 0.3)]
)
def test_controller_fmu_equals_model_bit_for_bit(unzipped_models3, law, mode, switching, period, t0):
    params = dict(law=law, mode=mode, switching=switching, sample_period=period, setpoint_source=int(period > 2e-3))
    inst = Instance3(unzipped_models3["AttitudeController"], start=t0, params=params)
    inst.exit_init()
    model = C.Controller(C.ControllerParams(**dict(fmu_defaults()["controller"], **params)), t0=t0)
    names = list(C.OUTPUT_NAMES)
    for k in range(400):
        t = t0 + k * H_STEP
        y = _controller_inputs(k)
        for n, v in zip(C.INPUT_NAMES, y):
            inst.set(n, v)
        ref = model.outputs(y)
        if k > 0 or t0 == 0.0:  # before the first step the FMU's model starts at 0 s (docs/fmi3.md)
            assert get_all(inst, names) == [ref[n] for n in names], k
        inst.step(t, H_STEP)
        model.step(t, H_STEP, y)
    inst.free()


def _sixdof_inputs(k):
    t = k * H_STEP
    u = (0.05 * math.sin(3 * t), -0.01 + 0.04 * math.cos(2 * t), 0.02 * math.sin(7 * t), 540.0 + 60.0 * math.sin(t))
    return t, u


def test_sixdof_fmu_equals_model_bit_for_bit(unzipped_models3):
    import dataclasses

    from auvcosim.models.sixdof_params import SixDofParams

    p = dataclasses.replace(SixDofParams(), y_c=-0.02, m_x_delta_r=0.01)
    x0 = [1.0, -25.0, 0.5, 0.1, 0.05, -0.03, 8.0, 0.1, -0.05, 0.02, 0.01, -0.02]
    params = {"y_c": -0.02, "m_x_delta_r": 0.01, "n_substeps": 2}
    params.update({n + "0": v for n, v in zip(S.STATE_NAMES, x0)})
    inst = Instance3(unzipped_models3["Auv6DofPlant"], params=params)
    inst.exit_init()
    model = S.SixDofPlant(p, x0, substeps=2)
    names = list(S.SixDofPlant.OUTPUT_NAMES)
    for k in range(300):
        t, u = _sixdof_inputs(k)
        for n, v in zip(S.INPUT_NAMES, u):
            inst.set(n, v)
        ref = model.outputs()
        assert get_all(inst, names) == [float(ref[n]) for n in names], k
        inst.step(t, H_STEP)
        model.step(t, H_STEP, *u)
    assert model.outputs()["depth"] < 25.0 - 0.05
    inst.free()


def test_guidance_fmu_equals_model_bit_for_bit_from_a_later_start(unzipped_models3):
    t0 = 0.5
    inst = Instance3(unzipped_models3["ClimbGuidance"], start=t0)
    inst.exit_init()
    model = G.ClimbGuidance(t0=t0)
    names = list(G.OUTPUT_NAMES)
    h = 0.01
    for k in range(600):  # 6 s: through the phase switch at 4 s
        t = t0 + k * h
        u = (-30.0 + 0.5 * math.sin(t), 0.1 * math.cos(t), 0.01, -0.02 * math.sin(3 * t), 0.0, 0.01, 0.0, 0.0)
        for n, v in zip(G.INPUT_NAMES, u):
            inst.set(n, v)
        ref = model.outputs(u)
        if k > 0:
            assert get_all(inst, names) == [float(ref[n]) for n in names], k
        inst.step(t, h)
        model.step(t, h, u)
    assert model.outputs(u)["phase"] == 1.0  # the run reached the climb
    inst.free()


def _continue(inst, k0, n=150):
    out = []
    for k in range(k0, k0 + n):
        y = _controller_inputs(k)
        for name, v in zip(C.INPUT_NAMES, y):
            inst.set(name, v)
        inst.step(k * H_STEP, H_STEP)
        out.append(tuple(get_all(inst, list(C.OUTPUT_NAMES))))
    return out


def test_state_get_set_and_serialize_continue_bit_identically(unzipped_models3):
    params = dict(law=3, mode=1, switching=1, sample_period=2e-3)
    inst = Instance3(unzipped_models3["AttitudeController"], params=params)
    inst.exit_init()
    _continue(inst, 0, 101)
    saved = inst.fmu.getFMUState()
    blob = bytes(inst.fmu.serializeFMUState(saved))
    first = _continue(inst, 101)
    inst.fmu.setFMUState(saved)
    second = _continue(inst, 101)
    inst.fmu.setFMUState(inst.fmu.deserializeFMUState(blob))
    third = _continue(inst, 101)
    inst.fmu.freeFMUState(saved)
    assert first == second == third
    assert len(set(first)) > 50  # the outputs moved
    assert not [m for s, m in inst.messages if s != 0]
    inst.free()


def test_state_of_the_actuator_with_servo_lag_and_fin_array(unzipped_models3):
    inst = Instance3(unzipped_models3["RudderActuator"], params=dict(layout=1, tau_servo=0.02))
    inst.exit_init()

    def run(k0):
        out = []
        for k in range(k0, k0 + 50):
            inst.set("delta_r_cmd", 0.2 * math.sin(k * 0.01))
            inst.step(k * H_STEP, H_STEP)
            out.append(tuple(inst.get("fin")))
        return out

    run(0)
    blob = bytes(inst.fmu.serializeFMUState(inst.fmu.getFMUState()))
    first = run(50)
    inst.fmu.setFMUState(inst.fmu.deserializeFMUState(blob))
    assert run(50) == first
    inst.free()


def _states_refused(inst, blob):
    """The layer refuses the bytes at fmi3DeserializeFMUState (fmi3Error) and the instance is unchanged."""
    before = get_all(inst, list(C.OUTPUT_NAMES))
    with pytest.raises(FMICallException, match="status 3"):
        inst.fmu.deserializeFMUState(blob)
    assert get_all(inst, list(C.OUTPUT_NAMES)) == before
    return inst.messages[-1]


def test_foreign_and_corrupted_states_are_refused_without_change(unzipped_models3, unzipped, capsys):
    from fmu_util import Instance

    params = dict(law=3, sample_period=2e-3)
    inst = Instance3(unzipped_models3["AttitudeController"], params=params)
    inst.exit_init()
    _continue(inst, 0, 20)
    blob = bytes(inst.fmu.serializeFMUState(inst.fmu.getFMUState()))
    fmi2 = Instance(unzipped["AttitudeController"], params=params)
    fmi2.exit_init()
    fmi2_blob = bytes(fmi2.fmu.serializeFMUstate(fmi2.fmu.getFMUstate()))
    # and the other way round: the FMI 2.0 build refuses the FMI 3.0 state (its C layer: fmi2Error)
    with pytest.raises(FMICallException, match="status 3"):
        fmi2.fmu.deSerializeFMUstate(blob)
    assert "the state belongs to 'AttitudeController@fmi3:" in capsys.readouterr().out
    fmi2.step(0.0, H_STEP)  # unchanged and usable
    fmi2.free()
    other = Instance3(unzipped_models3["AuvHeadingPlant"])
    other.exit_init()
    plant_blob = bytes(other.fmu.serializeFMUState(other.fmu.getFMUState()))
    other.free()
    _continue(inst, 20, 10)
    cases = {
        "fmi2": (fmi2_blob, "the state belongs to 'AttitudeController:"),
        "plant": (plant_blob, "the state belongs to 'AuvHeadingPlant@fmi3:"),
        "flipped": (blob[:-5] + bytes([blob[-5] ^ 1]) + blob[-4:], "checksum mismatch"),
        "truncated": (blob[:-1], "length mismatch"),
        "garbage": (b"not a state", "too short"),
    }
    for what, (data, reason) in cases.items():
        status, message = _states_refused(inst, data)
        assert status == 3 and message.startswith("fmi3DeserializeFMUState refused: "), (what, message)
        assert reason in message and message.endswith("the instance is unchanged"), (what, message)
    assert all(s != 4 for s, _ in inst.messages)
    inst.fmu.setFMUState(inst.fmu.deserializeFMUState(blob))  # its own state still restores
    assert step_ok(inst, 20 * H_STEP, H_STEP)
    inst.free()


def test_nan_input_is_refused_with_discard_and_the_state_is_unchanged(unzipped_models3):
    runs = []
    for poke in (False, True):
        inst = Instance3(unzipped_models3["AuvHeadingPlant"])
        inst.exit_init()
        out = []
        for k in range(30):
            if poke and k == 10:
                inst.set("delta_r", float("nan"))
                assert not step_ok(inst, k * H_STEP, H_STEP)
                assert inst.get("time") == 9 * H_STEP + H_STEP  # the end of the last step taken
            inst.set("delta_r", 0.01)
            assert step_ok(inst, k * H_STEP, H_STEP)
            out.append(get_all(inst, ["psi", "w", "beta"]))
        runs.append(out)
        if poke:
            status, message = inst.messages[-1]
            assert status == 3
            assert message == (
                "inst: input delta_r = nan at t = 0.01 s is not allowed: it must be a finite real number; "
                "step not taken"
            )
        inst.free()
    assert runs[0] == runs[1]


def test_out_of_range_parameter_names_variable_value_and_range(unzipped_models3):
    inst = Instance3(unzipped_models3["RudderActuator"], params=dict(delta_max=2.0))
    with pytest.raises(FMICallException, match="status 3"):  # the model's refusal: fmi3Error
        inst.exit_init()
    status, message = inst.messages[-1]
    assert status == 3 and "delta_max" in message and "2.0" in message and "the instance cannot be used" in message
    assert not step_ok(inst, 0.0, H_STEP)
    assert "delta_max" in inst.messages[-1][1]
    inst.free()


def test_bad_value_references_are_refused_without_a_fatal(unzipped_models3):
    """The C layer refuses each bad call with fmi3Error and a message naming what is wrong; nothing changes."""
    inst = Instance3(unzipped_models3["RudderActuator"])
    inst.exit_init()
    inst.set("delta_r_cmd", 0.1)
    before = inst.get("fin")
    fin = inst.vars["fin"].valueReference
    calls = [
        lambda: inst.fmu.getFloat64([999]),
        lambda: inst.fmu.getInt32([0]),
        lambda: inst.fmu.setFloat64([fin], [1.0, 2.0, 3.0, 4.0]),  # an output
        lambda: inst.fmu.setFloat64([0], [1.0, 2.0]),  # two values for a scalar
        lambda: inst.fmu.setFloat64([inst.vars["time"].valueReference], [5.0]),
        lambda: inst.fmu.setInt32([inst.vars["layout"].valueReference], [1]),  # a parameter after initialization
        lambda: inst.fmu.setFloat64([2**32 - 1], [0.0]),
    ]
    for call in calls:
        with pytest.raises(FMICallException, match="status 3"):
            call()
    msgs = [m for _, m in inst.messages]
    assert len(msgs) == len(calls)
    expect = [
        "fmi3GetFloat64 refused: value reference 999 is not a variable of RudderActuator (it has 0 to 19)",
        "fmi3GetInt32 refused: value reference 0 is the Float64 variable 'delta_r_cmd', not a Int32 variable",
        f"fmi3SetFloat64 refused: value reference {fin} (Float64 variable 'fin[1]') may not be set in step mode",
        "fmi3SetFloat64 refused: the 1 value references have 1 values, nValues = 2",
        "fmi3SetFloat64 refused: value reference 19 (Float64 variable 'time') may not be set in step mode (FMI 3.0: "
        "the independent variable is read only)",
        "fmi3SetInt32 refused: value reference 3 (Int32 variable 'layout') may not be set in step mode (FMI 3.0: "
        "after initialization only inputs and tunable parameters)",
        "fmi3SetFloat64 refused: value reference 4294967295 is not a variable of RudderActuator (it has 0 to 19)",
    ]
    for got, want in zip(msgs, expect):
        assert got.startswith(want), (got, want)
    assert {s for s, _ in inst.messages} == {3}
    assert inst.get("fin") == before and inst.get("delta_r_cmd") == 0.1 and inst.get("layout") == 0
    assert step_ok(inst, 0.0, H_STEP)  # still usable
    inst.free()


def test_readme_variable_tables_are_up_to_date():
    for name, rel in FMU3_SOURCES.items():
        readme = (ROOT / rel).parent / "readme.md"
        text = readme.read_text("utf-8")
        assert render_readme(text, load_class3(name)) == text, f"run python -m auvcosim.build3 readmes ({name})"


# An isolated interpreter (python -I: no site-packages, so no pythonfmu, numpy or fmpy) loads the
# FMU's library with ctypes: the FMU needs only the standard library and what it bundles.
_BARE_HOST = textwrap.dedent(
    r"""
    import ctypes, sys
    unz, ident, vr_out, n_out = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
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
    vals = (ctypes.c_double * 1)(0.1)
    print("set", lib.fmi3SetFloat64(c, vr, ctypes.c_size_t(1), vals, ctypes.c_size_t(1)))
    b = [ctypes.c_bool(False) for _ in range(3)]
    last = ctypes.c_double(0.0)
    lib.fmi3DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_bool] + [ctypes.c_void_p] * 4
    print("step", lib.fmi3DoStep(c, 0.0, 0.001, True, *[ctypes.byref(x) for x in b], ctypes.byref(last)))
    vro = (ctypes.c_uint32 * 1)(vr_out)
    out = (ctypes.c_double * n_out)()
    print("get", lib.fmi3GetFloat64(c, vro, ctypes.c_size_t(1), out, ctypes.c_size_t(n_out)), list(out))
    print("loaded:", sorted(m for m in ("numpy", "fmpy", "pythonfmu", "auvcosim") if m in sys.modules))
    lib.fmi3FreeInstance(c)
    sys.stdout.flush()
    import os; os._exit(0)
    """
)


def test_model_fmu_runs_in_an_interpreter_without_site_packages(unzipped_models3, tmp_path):
    host = tmp_path / "bare_host.py"
    host.write_text(_BARE_HOST)
    unz = unzipped_models3["RudderActuator"]
    fin = {v.name: v for v in read_model_description(unz).modelVariables}["fin"].valueReference
    r = subprocess.run(
        [sys.executable, "-I", str(host), unz, "RudderActuator", str(fin), "4"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    lines = r.stdout.splitlines()
    assert lines[:4] == ["enter 0", "exit 0", "set 0", "step 0"], lines
    fins, _ = A.static_fins(A.ActuatorParams(), 0.0, 0.0, 0.1)  # '+' layout: d, e, r
    assert lines[4] == f"get 0 {list(fins)}"
    assert lines[5] == "loaded: []"


def _plant_step(inst, k):
    t, u, d = _plant_inputs(k)
    inst.set("delta_r", u)
    inst.set("D", d)
    inst.step(t, H_STEP)
    return get_all(inst, ["psi", "w", "beta", "d"])


def test_two_instances_do_not_interfere_and_reset_starts_over(unzipped_models3):
    a = Instance3(unzipped_models3["AuvHeadingPlant"], "a", params=dict(psi0=0.1))
    b = Instance3(unzipped_models3["AuvHeadingPlant"], "b", params=dict(psi0=-0.2, c3=50.0, disturbance=False))
    a.exit_init()
    b.exit_init()
    run_a, run_b = [], []
    for k in range(100):  # interleaved, one process, one interpreter
        run_a.append(_plant_step(a, k))
        run_b.append(_plant_step(b, k))
    alone = Instance3(unzipped_models3["AuvHeadingPlant"], "alone", params=dict(psi0=0.1))
    alone.exit_init()
    assert [_plant_step(alone, k) for k in range(100)] == run_a != run_b
    alone.fmu.reset()  # fmi3Reset: back to the instantiated state (a new Python instance)
    # a fresh instance: the start values (the output psi is computed from the start value of psi0)
    start = fmu_defaults()["plant"]["psi0"]
    assert alone.get("psi") == start and alone.get("time") == 0.0 and alone.get("delta_r") == 0.0
    alone.fmu.enterInitializationMode()
    alone.set("psi0", 0.1)
    alone.exit_init()
    assert [_plant_step(alone, k) for k in range(100)] == run_a
    for inst in (a, b, alone):
        inst.free()
