"""The native FMUs in other hosts: fmpy's simulate_fmu (FMI 2.0 and 3.0) and FMU3Slave, libcosim, Ecos
(Python API and command line, no libpython preloaded), and a C host in a process without Python.
Each host's results are compared bit for bit with the pythonfmu FMUs' in the same host."""

import math
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from native_fmu_util import NATIVE, pack_system
from optional import ecos_cli, require

from auvcosim.native.build import native_id

HERE = Path(__file__).resolve().parent
SIM_CASES = {  # start values, outputs
    "AuvHeadingPlant": ({"psi0": 0.2}, ["psi", "w", "beta", "d"]),
    "RudderActuator": ({"tau_servo": 0.05}, ["fin1", "delta_r", "du_r"]),
    "AttitudeController": ({}, ["u", "s", "psi_d", "b_hat"]),
    "Auv6DofPlant": ({}, ["x", "y", "psi", "theta", "v"]),
    "ClimbGuidance": ({}, ["delta_e_cmd", "theta_setpoint", "phase"]),
}


@pytest.mark.parametrize("name", NATIVE)
def test_fmpy_simulate_fmu_fmi2_and_fmi3(native_dir, name):
    from fmpy import simulate_fmu

    start, outs = SIM_CASES[name]
    kw = dict(stop_time=0.5, step_size=1e-3, output_interval=1e-3, start_values=start)
    py2 = simulate_fmu(str(native_dir / "fmus" / f"{name}.fmu"), output=outs, **kw)
    nat2 = simulate_fmu(str(native_dir / "native" / "fmus" / f"{native_id(name)}.fmu"), output=outs, **kw)
    outs3 = ["fin" if o == "fin1" else o for o in outs]
    nat3 = simulate_fmu(str(native_dir / "native" / "fmus3" / f"{native_id(name)}.fmu"), output=outs3, **kw)
    assert len(py2) == len(nat2) == len(nat3) == 501
    for o in outs:
        assert nat2[o].tobytes() == py2[o].tobytes(), o
        col = nat3["fin"][:, 0] if o == "fin1" else nat3[o]
        assert col.tobytes() == py2[o].tobytes(), o


def test_fmu3slave_arrays_states_and_refusals(native_dir, tmp_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import FMU3Slave

    nid = native_id("RudderActuator")
    unz = extract(str(native_dir / "native" / "fmus3" / f"{nid}.fmu"), unzipdir=str(tmp_path / "a"))
    md = read_model_description(unz)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unz, modelIdentifier=nid, instanceName="a")
    fmu.instantiate()
    fmu.enterInitializationMode(startTime=0.0)
    fmu.setFloat64([vr["tau_servo"]], [0.05])
    fmu.exitInitializationMode()
    rows = []
    for k in range(20):
        fmu.setFloat64([vr["delta_r_cmd"]], [0.1 * math.sin(0.3 * k)])
        fmu.doStep(k * 1e-3, 1e-3)
        rows.append(fmu.getFloat64([vr["fin"], vr["delta_r"]], nValues=5))
        if k == 9:
            state = fmu.getFMUState()
            blob = fmu.serializeFMUState(state)
    later = rows[10:]
    for restore in (state, fmu.deserializeFMUState(blob)):
        fmu.setFMUState(restore)
        again = []
        for k in range(10, 20):
            fmu.setFloat64([vr["delta_r_cmd"]], [0.1 * math.sin(0.3 * k)])
            fmu.doStep(k * 1e-3, 1e-3)
            again.append(fmu.getFloat64([vr["fin"], vr["delta_r"]], nValues=5))
        assert again == later
    assert fmu.getFloat64([vr["time"]])[0] == pytest.approx(0.02, abs=1e-15)
    for bad in (
        lambda: fmu.setFloat64([vr["delta_r"]], [1.0]),  # an output
        lambda: fmu.setFloat64([vr["time"]], [1.0]),  # the independent variable
        lambda: fmu.getFloat64([vr["fin"]], nValues=1),  # an array of 4 read as 1
        lambda: fmu.setFloat64([vr["tau_servo"]], [0.1]),  # a parameter after initialization
        lambda: fmu.getFloat64([999]),
    ):
        with pytest.raises(FMICallException) as info:
            bad()
        assert info.value.status == 3
    fmu.terminate()
    with pytest.raises(FMICallException):
        fmu.doStep(0.02, 1e-3)
    fmu.freeInstance()


def _pythonfmu_shows_initial_outputs(native_dir, tmp_path):
    """Whether the pythonfmu FMUs compute their outputs in Initialization Mode (as the native ones do)."""
    from fmpy import extract
    from native_fmu_util import Driver

    d = Driver(extract(str(native_dir / "fmus" / "AuvHeadingPlant.fmu"), unzipdir=str(tmp_path / "probe")))
    try:
        d.call("setupExperiment", None, 0.0)
        d.call("enterInitializationMode")
        d.set("psi0", 0.3)
        return d.get_reals(["psi"])[1] == [0.3]
    finally:
        d.free()


_LIBCOSIM = textwrap.dedent(
    """
    import sys
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    ex = CosimExecution.from_ssp_file(sys.argv[1], step_size=1000000)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    ex.step(int(sys.argv[3]))
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(idx["plant"])}
    print(*[obs.last_real_values(idx["plant"], [vr[n]])[0].hex() for n in sys.argv[2].split(",")])
    """
)


@pytest.mark.parametrize("system, names, n", [("heading", "psi,w,beta", 3000), ("climb", "y,theta,psi", 2000)])
def test_libcosim_runs_the_native_systems_as_the_pythonfmu_ones(native_dir, tmp_path, system, names, n):
    require("libcosimpy")
    if system == "climb" and not _pythonfmu_shows_initial_outputs(native_dir, tmp_path):
        # libcosim passes the outputs read in Initialization Mode on to the connected inputs; pythonfmu
        # FMUs that still show start values there start the climb system from other inputs
        pytest.skip("the pythonfmu FMUs of this build show start values in Initialization Mode")
    finals = {}
    for kind, path in (("py", native_dir / "ssp"), ("native", native_dir / "native" / "ssp")):
        r = subprocess.run([sys.executable, "-c", _LIBCOSIM, str(path / f"{system}.ssp"), names, str(n)],
                           capture_output=True, text=True, timeout=300)  # fmt: skip
        assert r.returncode == 0, r.stderr[-2000:]
        finals[kind] = r.stdout.split()
    assert finals["py"] == finals["native"] and len(finals["py"]) == 3


def test_ecos_cli_runs_the_native_climb_system_without_libpython(native_dir, tmp_path):
    ecos = ecos_cli(tmp_path)
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME")}
    for system in ("climb", "heading"):
        ssp = native_dir / "native" / "ssp" / f"{system}.ssp"
        cmd = [str(ecos), "simulate", "--path", str(ssp), "--stopTime", "1", "--stepSize", "0.001", "--noParallel"]
        r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=600)
        assert r.returncode == 0, f"{system}: ecos exited {r.returncode}: {(r.stdout + r.stderr)[-2000:]}"


def test_ecos_python_api_runs_native_as_pythonfmu(native_dir, tmp_path):
    require("ecospy")
    script = textwrap.dedent(
        """
        import os, sys
        from ecospy import EcosSimulation
        with EcosSimulation(ssp_path=sys.argv[1], step_size=1e-3) as sim:
            sim.init(parameter_set="C-asmc-do-aw-robust-bl")
            sim.step(2000)
            print(repr(sim.get_time()), sim.get_real("plant::psi").hex())
            sim.terminate()
        sys.stdout.flush()
        os._exit(0)
        """
    )
    out = []
    for path in (native_dir / "ssp" / "heading.ssp", native_dir / "native" / "ssp" / "heading.ssp"):
        r = subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stdout + r.stderr
        out.append(r.stdout.splitlines()[-1])
    assert out[0] == out[1]


def test_ecos_runs_native_fmi3_systems(native_dir):
    require("ecospy")
    path = pack_system(native_dir, "climb", fmi3="all", out_name="climb-native3-ecos")
    script = "import sys\nfrom ecospy import EcosSimulation\n" + textwrap.dedent(
        """
        with EcosSimulation(ssp_path=sys.argv[1], step_size=1e-3) as sim:
            sim.init()
            sim.step(1000)
            print(sim.get_real("plant::y"))
            sim.terminate()
        """
    )
    r = subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert math.isfinite(float(r.stdout.split()[-1]))


@pytest.fixture(scope="module")
def c_host(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    exe = tmp_path_factory.mktemp("chost") / "c_host"
    src = HERE.parent / "c_host.c"
    subprocess.run(["gcc", "-O2", "-Wall", "-o", str(exe), str(src), "-ldl", "-lm"], check=True, capture_output=True)
    return exe


def test_a_c_host_without_python_steps_every_native_fmu_like_the_pythonfmu_one(native_dir, c_host, tmp_path):
    """tests/c_host.c runs each native FMU in a process that has no Python (no libpython loaded or
    preloaded, no Python environment variables); its outputs equal those of the pythonfmu FMU driven
    the same way from this process."""
    from fmpy import extract, read_model_description
    from layer_cases import SCENARIOS, Raw, start, steps

    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD", "PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    ldd = subprocess.run(["ldd", str(c_host)], capture_output=True, text=True).stdout
    assert "python" not in ldd
    for name in NATIVE:
        nid = native_id(name)
        unz = extract(str(native_dir / "native" / "fmus" / f"{nid}.fmu"), unzipdir=str(tmp_path / nid))
        md = read_model_description(unz)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        params, inp, outs = SCENARIOS[name]
        args = [str(c_host), str(Path(unz, "binaries", "linux64", f"{nid}.so")), md.guid,
                Path(unz, "resources").as_uri(), "30", repr(1e-3), str(vr[inp]), ",".join(str(vr[o]) for o in outs),
                ",".join(f"{vr[k]}={v!r}" for k, v in params.items()) or "-"]  # fmt: skip
        proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=120)
        assert proc.returncode == 0, f"{nid}: C host exited {proc.returncode}: {proc.stderr[-2000:]}"
        rows = [[float(x) for x in line.split()] for line in proc.stdout.splitlines()]
        py = extract(str(native_dir / "fmus" / f"{name}.fmu"), unzipdir=str(tmp_path / name))
        raw = Raw(py)
        c = raw.instantiate(b"py")
        start(raw, c)
        expected = steps(raw, c, n=30)
        raw.lib.fmi2FreeInstance(c)
        assert len(rows) == 30 and rows == expected, f"{nid}: the C host's outputs differ from the pythonfmu FMU's"


@pytest.mark.parametrize("name, param, value", [("AuvHeadingPlant", "c3", -1.0), ("AttitudeController", "law", 7)])
def test_fmi3_native_refuses_a_parameter_as_the_fmi2_one(native_dir, tmp_path, name, param, value):
    """FMI 3.0: the same refusal as FMI 2.0 (fmi3Error when initialization ends, the model's message naming
    the parameter, then fmi3Discard for each step), through fmpy's FMU3Slave."""
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback
    from native_fmu_util import Driver

    log = []
    callback = fmi3LogMessageCallback(lambda env, status, cat, msg: log.append((status, msg.decode())))
    nid = native_id(name)
    unz = extract(str(native_dir / "native" / "fmus3" / f"{nid}.fmu"), unzipdir=str(tmp_path / "n3"))
    md = read_model_description(unz)
    var = {v.name: v for v in md.modelVariables}[param]
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unz, modelIdentifier=nid, instanceName="inst")
    fmu.instantiate(logMessage=callback)
    fmu.enterInitializationMode(startTime=0.0)
    (fmu.setFloat64 if var.type == "Float64" else fmu.setInt32)([var.valueReference], [value])
    with pytest.raises(FMICallException) as exit_info:
        fmu.exitInitializationMode()
    with pytest.raises(FMICallException) as step_info:
        fmu.doStep(0.0, 1e-3)
    fmu.freeInstance()
    assert (exit_info.value.status, step_info.value.status) == (3, 2)
    # the FMI 2.0 pythonfmu FMU's message, word for word
    py = Driver(extract(str(native_dir / "fmus" / f"{name}.fmu"), unzipdir=str(tmp_path / "p2")))
    py.call("setupExperiment", None, 0.0)
    py.call("enterInitializationMode")
    py.set(param, value)
    _, _, messages = py.call("exitInitializationMode")
    py.free()
    assert [m for _, m in messages] == [log[0][1]] == [log[1][1]]
    assert f"{param} = " in log[0][1] and log[0][0] == 3
