"""The heading system in a C host without Python (tests/native/c_host_native.c): the three native FMUs in a
Gauss-Seidel loop, the plant's library unloaded and reloaded while its instance exists, equal bit for bit
to the same loop over the pythonfmu FMUs from this process."""

import ctypes
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from native_fmu_util import Driver

from auvcosim.native.build import native_id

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
    from fmpy import extract, read_model_description

    specs, py_dirs = [], {}
    for name in VARS:
        nid = native_id(name)
        unz = extract(str(native_dir / "native" / "fmus" / f"{nid}.fmu"), unzipdir=str(tmp_path / nid))
        md = read_model_description(unz)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        lib = Path(unz, "binaries", "linux64", f"{nid}.so")
        specs.append(f"{lib}|{md.guid}|{Path(unz, 'resources').as_uri()}|{','.join(str(vr[v]) for v in VARS[name])}")
        py_dirs[name] = extract(str(native_dir / "fmus" / f"{name}.fmu"), unzipdir=str(tmp_path / name))
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    proc = subprocess.run(
        [str(host), str(STEPS), repr(H), *specs], capture_output=True, text=True, env=env, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [line.split() for line in proc.stdout.splitlines()]
    assert "python" not in subprocess.run(["ldd", str(host)], capture_output=True, text=True).stdout
    expected = _python_loop(py_dirs)
    assert len(rows) == len(expected) == STEPS
    # C's %a and Python's float.hex() write the same digits for normal doubles; compare the values
    got = [[float.fromhex(x) for x in r] for r in rows]
    want = [[float.fromhex(x) for x in r] for r in expected]
    for k, (g, w) in enumerate(zip(got, want)):
        assert g == w, f"step {k}: C host {g}, pythonfmu {w}"
    assert abs(got[-1][1]) > 0.0 and ctypes.sizeof(ctypes.c_void_p) == 8
