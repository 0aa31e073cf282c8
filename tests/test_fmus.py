"""The three FMUs run through fmpy: validation, reproducibility, FMU == pure model, state, errors."""

import ast
import math
import subprocess
import sys
import textwrap

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.validation import validate_fmu
from fmu_util import Instance, state_round_trip

from auvcosim.build import FMU_SOURCES, ROOT, build_fmu
from auvcosim.models import actuator as A
from auvcosim.models import controller as C
from auvcosim.models import heading as H
from auvcosim.models.params import fmu_defaults

DEG = math.pi / 180
H_STEP = 1e-3


def test_every_fmu_validates_with_no_problem(fmu_dir):
    for name in FMU_SOURCES:
        assert validate_fmu(str(fmu_dir / f"{name}.fmu")) == []


def test_two_builds_are_byte_identical(fmu_dir, base_build):
    """This session's FMUs (fmu_dir, built in this process) and those that the installed wheel's ``auvcosim
    build`` wrote for the same platforms in a process of its own (base_build in conftest.py)."""
    for name in FMU_SOURCES:
        again = base_build / "b" / "fmus" / f"{name}.fmu"
        assert again.read_bytes() == (fmu_dir / f"{name}.fmu").read_bytes(), name


def test_plant_has_no_feedthrough_in_model_description(unzipped):
    from fmpy import read_model_description

    md = read_model_description(unzipped["AuvHeadingPlant"])
    assert md.outputs and all(o.dependencies == [] for o in md.outputs)
    md = read_model_description(unzipped["AttitudeController"])
    deps = {o.variable.name: sorted(d.name for d in o.dependencies) for o in md.outputs}
    assert deps["u"] == ["angle", "rate", "regressor", "setpoint"]
    assert deps["b_hat"] == []  # estimates are states: no feedthrough


def _inputs(k):
    t = k * H_STEP
    return t, 0.05 * math.sin(3 * t) + 0.02, 0.3 * math.cos(2 * t)


def test_plant_fmu_equals_model(unzipped):
    params = dict(psi0=10 * DEG, w0=3 * DEG, beta0=0.01, disturbance=True, n_substeps=2)
    inst = Instance(unzipped["AuvHeadingPlant"], params=params)
    inst.exit_init()
    model = H.HeadingPlant(H.HeadingParams(disturbance=True), 10 * DEG, 3 * DEG, 0.01, substeps=2)
    worst = 0.0
    for k in range(500):
        t, u, d = _inputs(k)
        inst.set("delta_r", u)
        inst.set("D", d)
        got = inst.get(["psi", "w", "beta", "d"])
        ref = model.outputs()
        worst = max(worst, max(abs(a - ref[n]) for a, n in zip(got, ["psi", "w", "beta", "d"])))
        inst.step(t, H_STEP)
        model.step(t, H_STEP, u, d)
    inst.free()
    assert worst <= 1e-12


@pytest.mark.parametrize("layout,allocation,tau", [(0, 0, 0.0), (1, 1, 0.0), (1, 0, 0.02)])
def test_actuator_fmu_equals_model(unzipped, layout, allocation, tau):
    names = ["fin1", "fin2", "fin3", "fin4", "delta_r", "delta_e", "delta_d", "du_r", "du_e", "du_d"]
    inst = Instance(unzipped["RudderActuator"], params=dict(layout=layout, allocation=allocation, tau_servo=tau))
    inst.exit_init()
    model = A.Actuator(A.ActuatorParams(layout=layout, allocation=allocation, tau_servo=tau))
    worst = 0.0
    for k in range(300):
        t = k * H_STEP
        cmd = (2.0 * math.sin(5 * t), 1.5 * math.cos(3 * t), 0.3 * math.sin(t))
        for n, v in zip(("delta_r_cmd", "delta_e_cmd", "delta_d_cmd"), cmd):
            inst.set(n, v)
        got = inst.get(names)
        ref = model.outputs(*cmd)
        worst = max(worst, max(abs(a - ref[n]) for a, n in zip(got, names)))
        inst.step(t, H_STEP)
        model.step(t, H_STEP, *cmd)
    inst.free()
    assert worst <= 1e-12


def _controller_run(inst, model, n_steps, start=0):
    worst = 0.0
    for k in range(start, start + n_steps):
        t = k * H_STEP
        y = (
            0.2 * math.sin(t),
            0.2 * math.cos(t),
            0.01 * math.sin(7 * t),
            0.05 * math.sin(2 * t),
            -0.01 * (k % 3 == 0),
            0.5,
        )
        for n, v in zip(C.INPUT_NAMES, y):
            inst.set(n, v)
        got = inst.get(list(C.OUTPUT_NAMES))
        ref = model.outputs(y)
        worst = max(worst, max(abs(a - ref[n]) for a, n in zip(got, C.OUTPUT_NAMES)))
        inst.step(t, H_STEP)
        model.step(t, H_STEP, y)
    return worst


@pytest.mark.parametrize(
    "law,mode,switching,period", [(0, 0, 0, 1e-3), (1, 0, 1, 1e-3), (2, 1, 0, 2e-3), (3, 0, 0, 1e-3), (3, 1, 1, 5e-3)]
)
def test_controller_fmu_equals_model(unzipped, law, mode, switching, period):
    params = dict(law=law, mode=mode, switching=switching, sample_period=period, setpoint_source=int(period > 2e-3))
    inst = Instance(unzipped["AttitudeController"], params=params)
    inst.exit_init()
    model = C.Controller(C.ControllerParams(**dict(fmu_defaults()["controller"], **params)))
    worst = _controller_run(inst, model, 400)
    inst.free()
    assert worst <= 1e-12


def test_state_round_trip_continues_bit_identically(unzipped):
    params = dict(law=3, mode=1, switching=1, sample_period=2e-3)
    inst = Instance(unzipped["AttitudeController"], params=params)
    inst.exit_init()
    model = C.Controller(C.ControllerParams(**params))
    _controller_run(inst, model, 101)

    def continue_run():
        out = []
        for k in range(101, 301):
            t = k * H_STEP
            inst.set("angle", 0.1 * math.sin(t))
            out.append(tuple(inst.get(list(C.OUTPUT_NAMES))))
            inst.step(t, H_STEP)
        return out

    first, second, third = state_round_trip(inst, continue_run)
    inst.free()
    assert first == second == third  # bit-identical


def test_two_instances_do_not_interfere(unzipped):
    a = Instance(unzipped["AuvHeadingPlant"], "a", params=dict(psi0=0.1))
    b = Instance(unzipped["AuvHeadingPlant"], "b", params=dict(psi0=-0.2, c3=50.0, disturbance=False))
    a.exit_init()
    b.exit_init()
    w0 = fmu_defaults()["plant"]["w0"]
    ma = H.HeadingPlant(H.HeadingParams(disturbance=True), psi0=0.1, w0=w0)
    mb = H.HeadingPlant(H.HeadingParams(c3=50.0), psi0=-0.2, w0=w0)
    for k in range(200):
        t = k * H_STEP
        a.set("delta_r", 0.01)
        b.set("delta_r", -0.03)
        a.step(t, H_STEP)
        b.step(t, H_STEP)
        ma.step(t, H_STEP, 0.01, 0.0)
        mb.step(t, H_STEP, -0.03, 0.0)
    assert abs(a.get(["psi"])[0] - ma.x[0]) <= 1e-12
    assert abs(b.get(["psi"])[0] - mb.x[0]) <= 1e-12
    a.free()
    b.free()


@pytest.mark.parametrize(
    "fmu,params,match",
    [
        ("RudderActuator", {"b_l": -0.01}, r"b_l = -0.01 rad is out of range: allowed \[0.0"),
        ("RudderActuator", {"m_r": -0.12}, "m_r = -0.12 is out of range"),
        ("RudderActuator", {"delta_max": 0.0}, "delta_max = 0.0 rad is out of range"),
        ("AttitudeController", {"sample_period": 0.0}, "sample_period = 0.0 s is out of range"),
        ("AttitudeController", {"tau": -20.0}, "tau = -20.0 is out of range"),
        ("AttitudeController", {"k02": -60.0}, "k02 = -60.0 is out of range"),
        ("AuvHeadingPlant", {"c3": -1.0}, "c3 = -1.0 1/s2 is out of range"),
    ],
)
def test_bad_parameter_gives_error_status_and_message(unzipped, capsys, fmu, params, match):
    import re

    inst = Instance(unzipped[fmu], params=params)
    with pytest.raises(FMICallException) as info:
        inst.exit_init()  # the model refuses the parameter: the C layer answers fmi2Error
    assert info.value.status == 3
    assert re.search("ERROR.*" + match, capsys.readouterr().out)
    with pytest.raises(FMICallException) as info:
        inst.step(0.0, H_STEP)
    assert info.value.status == 2  # fmi2Discard on every step of the unusable instance
    inst.free()
    assert re.search(match, capsys.readouterr().out)
    ok = Instance(unzipped[fmu])  # a later instance works normally
    ok.exit_init()
    ok.step(0.0, H_STEP)
    ok.free()


@pytest.mark.parametrize(
    "fmu,var",
    [
        ("AuvHeadingPlant", "delta_r"),
        ("RudderActuator", "delta_e_cmd"),
        ("AttitudeController", "angle"),
        ("AttitudeController", "du"),
    ],
)
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_input_gives_discard_and_message(unzipped, capsys, fmu, var, bad):
    inst = Instance(unzipped[fmu])
    inst.exit_init()
    inst.step(0.0, H_STEP)
    inst.set(var, bad)
    with pytest.raises(FMICallException) as info:
        inst.step(H_STEP, H_STEP)
    assert info.value.status == 2  # fmi2Discard: state unchanged, the importer decides
    inst.free()
    assert f"input {var} = {bad!r}" in capsys.readouterr().out
    ok = Instance(unzipped[fmu])
    ok.exit_init()
    ok.step(0.0, H_STEP)
    ok.free()


@pytest.mark.parametrize("h", [0.0, -1e-3])
def test_non_positive_step_size_is_refused(unzipped, capsys, h):
    inst = Instance(unzipped["AuvHeadingPlant"])
    inst.exit_init()
    with pytest.raises(FMICallException):
        inst.step(0.0, h)
    inst.free()
    assert "communication step size" in capsys.readouterr().out


def test_old_and_new_builds_load_side_by_side(unzipped, tmp_path):
    """A build with different bundled code gets its own module names: no shared code."""

    def older(rel, data):
        if rel.endswith("models/heading.py"):
            assert b"c3d = p.c3 * delta_r" in data
            return data.replace(b"c3d = p.c3 * delta_r", b"c3d = 2.0 * p.c3 * delta_r")
        return data

    old = build_fmu("AuvHeadingPlant", tmp_path / "old", patch=older)
    from fmpy import extract

    at_rest = dict(psi0=0.0, w0=0.0, disturbance=False)
    new_i = Instance(unzipped["AuvHeadingPlant"], "new", params=at_rest)
    old_i = Instance(extract(str(old.path), unzipdir=str(tmp_path / "old_unz")), "old", params=at_rest)
    for i in (new_i, old_i):
        i.exit_init()
        i.set("delta_r", 0.01)
        i.step(0.0, 0.01)
    w_new, w_old = new_i.get(["w"])[0], old_i.get(["w"])[0]
    new_i.free()
    old_i.free()
    assert 1.95 < w_old / w_new < 2.05  # c3 doubled in the old build (beta coupling aside)


def _imports(path):
    tree = ast.parse(path.read_text("utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            yield node.module.split(".")[0]


def test_many_errors_in_one_process_do_not_crash_the_host(unzipped, capsys):
    """pythonfmu 0.7 crashes the host after ~8 escaped exceptions; ours never escape."""
    import gc

    for _i in range(40):
        inst = Instance(unzipped["RudderActuator"], params={"b_l": -1.0})
        with pytest.raises(FMICallException):
            inst.exit_init()
        with pytest.raises(FMICallException):
            inst.step(0.0, H_STEP)
        inst.set("delta_r_cmd", float("nan"))
        inst.free()
        gc.collect()
    capsys.readouterr()
    ok = Instance(unzipped["RudderActuator"])
    ok.exit_init()
    ok.step(0.0, H_STEP)
    ok.free()


def test_fmu_runtime_code_imports_only_stdlib_and_pythonfmu():
    allowed = set(sys.stdlib_module_names) | {"pythonfmu"}
    scripts = list((ROOT / "fmus").rglob("*.py"))  # their auvcosim imports are aimed at the bundle
    files = list((ROOT / "src/auvcosim/models").glob("*.py")) + list((ROOT / "src/auvcosim/fmi").glob("*.py"))
    bad = [(f.name, m) for f in files for m in _imports(f) if m not in allowed]
    bad += [(f.name, m) for f in scripts for m in _imports(f) if m not in allowed | {"auvcosim"}]
    assert bad == []


def test_build_aims_the_script_imports_at_the_bundle():
    from auvcosim.build import rewrite_imports

    src = b"from auvcosim.fmi import base as _b\nimport auvcosim.models.heading\nx = 'auvcosim'\n"
    out = rewrite_imports(src, "auvcosim_0123456789ab")
    assert out == (
        b"from auvcosim_0123456789ab.fmi import base as _b\nimport auvcosim_0123456789ab.models.heading\n"
        b"x = 'auvcosim'\n"
    )


def test_fmu_runs_without_the_package_installed(fmu_dir, tmp_path):
    """Run an FMU in a fresh interpreter where importing auvcosim or scipy is impossible."""
    script = textwrap.dedent(f"""
        import sys, importlib.abc
        class Block(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path, target=None):
                if name.split('.')[0] in ('auvcosim', 'scipy'):
                    raise ImportError('blocked: ' + name)
        sys.path = [p for p in sys.path if 'src' not in p]
        sys.meta_path.insert(0, Block())
        from fmpy import simulate_fmu
        r = simulate_fmu({str(fmu_dir / "AttitudeController.fmu")!r}, stop_time=0.01, step_size=0.001,
                         start_values={{'angle': 0.1, 'law': 3}})
        print('OK', len(r), flush=True)
        import os; os._exit(0)  # skip pythonfmu's faulty exit handler (see auvcosim.cli.entry)
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "OK 11" in out.stdout


def test_readme_variable_tables_are_up_to_date():
    from auvcosim.readme_tables import load_class, render

    for name, rel in FMU_SOURCES.items():
        readme = (ROOT / rel).parent / "readme.md"
        text = readme.read_text("utf-8")
        assert render(text, load_class(ROOT / rel, name)) == text, f"run python -m auvcosim.readme_tables ({name})"
