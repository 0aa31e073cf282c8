"""The heading system in a C host without Python (tests/native/c_host_native.c, its plan from host_plan.py):
the three native FMUs in a Gauss-Seidel loop, the plant's library unloaded and reloaded while its instance
exists, equal bit for bit to the same loop over the pythonfmu FMUs from this process."""

import ctypes
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from host_plan import system_plan
from native_fmu_util import Driver

HERE = Path(__file__).resolve().parent
STEPS, H = 3000, 1e-3
VARS = {
    "AuvHeadingPlant": ("psi", "w", "beta", "delta_r"),
    "RudderActuator": ("delta_r_cmd", "delta_r", "du_r"),
    "AttitudeController": ("angle", "rate", "regressor", "delta", "du", "u"),
}


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler")
    exe = tmp_path_factory.mktemp("c_system") / "c_host_native"
    cmd = [cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-o", str(exe), str(HERE / "c_host_native.c"), "-ldl"]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    return exe


def _python_loop(dirs):
    """The C host's loop over the pythonfmu FMUs, in this process (fmpy's FMU2Slave)."""
    d = {name: Driver(path, name) for name, path in dirs.items()}
    try:
        for x in d.values():
            assert x.call("setupExperiment", None, 0.0)[0] == 0 and x.call("enterInitializationMode")[0] == 0
            assert x.call("exitInitializationMode")[0] == 0
        plant, act, ctl = d["AuvHeadingPlant"], d["RudderActuator"], d["AttitudeController"]
        vr = {n: [x.vars[v].valueReference for v in VARS[n]] for n, x in d.items()}
        y = plant.fmu.getReal(vr["AuvHeadingPlant"][:3])
        a = act.fmu.getReal(vr["RudderActuator"][1:])
        rows = []
        for k in range(STEPS):
            t = k * H
            ctl.fmu.setReal(vr["AttitudeController"][:5], [*y, *a])
            ctl.fmu.doStep(t, H)
            (u,) = ctl.fmu.getReal(vr["AttitudeController"][5:])
            act.fmu.setReal(vr["RudderActuator"][:1], [u])
            act.fmu.doStep(t, H)
            a = act.fmu.getReal(vr["RudderActuator"][1:])
            plant.fmu.setReal(vr["AuvHeadingPlant"][3:], [a[0]])
            plant.fmu.doStep(t, H)
            y = plant.fmu.getReal(vr["AuvHeadingPlant"][:3])
            rows.append([(t + H).hex(), *(float(v).hex() for v in y), float(u).hex()])
        return rows
    finally:
        for x in d.values():
            x.free()


def test_the_heading_system_in_a_c_host_without_python(native_dir, host, tmp_path):
    from fmpy import extract

    plan = system_plan(native_dir, "heading", 2, "linux64", tmp_path / "unz", steps=STEPS, reload=("plant",))
    assert plan.h == H
    (tmp_path / "heading.plan").write_text(plan.text)
    py_dirs = {name: extract(str(native_dir / "fmus" / f"{name}.fmu"), unzipdir=str(tmp_path / name)) for name in VARS}
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    proc = subprocess.run(
        [str(host), str(tmp_path / "heading.plan"), str(tmp_path / "heading.bin")],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "python" not in subprocess.run(["ldd", str(host)], capture_output=True, text=True).stdout
    out = plan.read(tmp_path / "heading.bin")
    cols = [plan.columns.index(c) for c in ("plant.psi", "plant.w", "plant.beta", "controller.u")]
    expected = _python_loop(py_dirs)
    assert len(expected) == STEPS and out.shape[0] == STEPS + 1
    for k, want in enumerate(expected):  # row k + 1: after macro step k
        got = [(k + 1) * H, *(float(v) for v in out[k + 1, cols])]
        want = [float.fromhex(x) for x in want]
        assert [x.hex() for x in got[1:]] == [x.hex() for x in want[1:]], f"step {k}: C host {got}, pythonfmu {want}"
    assert abs(out[-1, cols[0]]) > 0.0 and ctypes.sizeof(ctypes.c_void_p) == 8
