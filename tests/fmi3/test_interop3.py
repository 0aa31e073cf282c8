"""Our FMI 3.0 FMUs in other hosts: fmpy's simulate_fmu and ecos (ecospy), mixed with FMI 2.0 FMUs.

Each ecos run is a subprocess: a host failure must not take the test session with it, and
ecos prints to the process's stdout.
"""

import subprocess
import sys
import textwrap

import pytest
from fmpy import simulate_fmu
from optional import require


def test_fmpy_simulate_fmu_runs_an_fmi3_fmu_with_arrays(fmi3_dir):
    r = simulate_fmu(
        str(fmi3_dir / "ArrayProbe3.fmu"),
        stop_time=0.03,
        output_interval=0.01,
        start_values={"k": 3.0, "offsets": [1.0, 2.0, 3.0, 4.0]},
        output=["fin", "steps"],
    )
    assert list(r["time"]) == [0.0, 0.01, 0.02, 0.03]
    assert [list(row) for row in r["fin"]] == [[1.0, 2.0, 3.0, 4.0]] * 4  # cmd = 0: fin = offsets
    assert list(r["steps"]) == [0, 1, 2, 3]


_ECOS = textwrap.dedent(
    """
    import os, sys
    from ecospy import EcosSimulation, EcosSimulationStructure
    probe, empty, plant = sys.argv[1:4]
    with EcosSimulationStructure() as ss:
        ss.add_model("probe", probe)
        ss.add_model("empty", empty)
        ss.add_model("plant", plant)
        ss.make_real_connection("plant::psi", "empty::in0")  # FMI 2.0 -> FMI 3.0
        ss.make_real_connection("probe::k_out", "plant::delta_r")  # FMI 3.0 -> FMI 2.0
        ss.add_parameter_set("init", {"plant::psi0": 0.25, "probe::k": 0.125})
        with EcosSimulation(structure=ss, step_size=0.01) as sim:
            sim.init(parameter_set="init")
            sim.step(3)
            print("time", repr(sim.get_time()))
            for name in ("plant::psi", "plant::delta_r", "empty::in0", "probe::k_out", "probe::fin"):
                print(name, repr(sim.get_real(name)))
            print("probe::steps", sim.get_integer("probe::steps"))
            sim.set_real("probe::cmd", 0.5)  # one value for a 3-element array: our FMU refuses it
            sim.step(1)
            print("probe::total", repr(sim.get_real("probe::total")))
            sim.terminate()
    sys.stdout.flush()
    os._exit(0)
    """
)


def test_ecos_runs_fmi3_and_fmi2_fmus_together(fmi3_dir, fmu_dir, tmp_path):
    require("ecospy")
    script = tmp_path / "ecos_mixed.py"
    script.write_text(_ECOS)
    r = subprocess.run(
        [
            sys.executable,
            str(script),
            str(fmi3_dir / "ArrayProbe3.fmu"),
            str(fmi3_dir / "EmptyController3.fmu"),
            str(fmu_dir / "AuvHeadingPlant.fmu"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stdout + r.stderr
    values = {}
    for line in r.stdout.splitlines():
        key, _, value = line.partition(" ")
        if key in {"time", "probe::steps"} or "::" in key:
            values[key] = value
    assert float(values["time"]) == pytest.approx(0.03, abs=1e-12)
    assert values["probe::steps"] == "3"
    # parameters reach both kinds of FMU; values flow FMI 3.0 -> FMI 2.0 and FMI 2.0 -> FMI 3.0
    assert float(values["probe::k_out"]) == 0.125 and float(values["plant::delta_r"]) == 0.125
    psi = float(values["plant::psi"])
    assert psi != 0.25 and float(values["empty::in0"]) == psi
    # ecos reads and writes an array variable with nValues = 1: the FMU's C layer refuses both (fmi3Error:
    # the 4 values of fin, the 3 of cmd), so ecos shows a value of its own buffer for fin (fin[0] =
    # k*cmd[0] + offsets[0] = 0.1 was pythonfmu3's answer to the same call) and cmd is unchanged
    assert float(values["probe::fin"]) != 0.1
    assert float(values["probe::total"]) == 0.0


_SIM_CASES = {
    "AuvHeadingPlant": ({"delta_r": 0.01}, ["psi", "w", "beta", "d"]),
    "RudderActuator": ({"delta_r_cmd": 0.1, "delta_e_cmd": 0.05, "layout": 1}, ["fin", "delta_r"]),
    "AttitudeController": ({"angle": 0.1}, ["u", "s", "b_hat"]),
    "Auv6DofPlant": ({"delta_e": -0.02, "T": 540.0}, ["depth", "theta", "v"]),
    "ClimbGuidance": ({"y": -25.0}, ["delta_e_cmd", "theta_setpoint", "phase"]),
}


@pytest.mark.parametrize("name", sorted(_SIM_CASES))
def test_fmpy_simulate_fmu_runs_each_model_fmu_as_the_fmi2_one(models3_dir, fmu_dir, name):
    start, outs = _SIM_CASES[name]
    kw = dict(stop_time=0.2, step_size=1e-3, output_interval=1e-3, start_values=start)
    r3 = simulate_fmu(str(models3_dir / f"{name}.fmu"), output=outs, **kw)
    fins = ["fin1", "fin2", "fin3", "fin4"]
    outs2 = [o for o in outs if o != "fin"] + (fins if "fin" in outs else [])
    r2 = simulate_fmu(str(fmu_dir / f"{name}.fmu"), output=outs2, **kw)
    assert len(r3) == len(r2) == 201
    for n in outs:
        if n == "fin":
            for i, f in enumerate(fins):
                assert r3["fin"][:, i].tobytes() == r2[f].tobytes(), f
        else:
            assert r3[n].tobytes() == r2[n].tobytes(), n


_ECOS_SSP = textwrap.dedent(
    """
    import os, sys
    from ecospy import EcosSimulation
    with EcosSimulation(ssp_path=sys.argv[1], step_size=1e-3) as sim:
        sim.init(parameter_set=sys.argv[2])
        sim.step(int(sys.argv[3]))
        print(repr(sim.get_time()), repr(sim.get_real("plant::psi")))
        sim.terminate()
    sys.stdout.flush()
    os._exit(0)
    """
)


def test_ecos_runs_the_fmi3_and_mixed_heading_systems_as_the_fmi2_one(ssp_dir, ssp3_dir, tmp_path):
    require("ecospy")
    from auvcosim.master import simulate

    script = tmp_path / "ecos_ssp.py"
    script.write_text(_ECOS_SSP)
    variant = "C-asmc-do-aw-robust-bl"
    finals = {}
    for ssp in (ssp_dir / "heading.ssp", ssp3_dir / "heading3.ssp", ssp3_dir / "heading-mixed.ssp"):
        r = subprocess.run(
            [sys.executable, str(script), str(ssp), variant, "2000"], capture_output=True, text=True, timeout=300
        )
        assert r.returncode == 0, r.stdout + r.stderr
        t, psi = r.stdout.splitlines()[-1].split()
        finals[ssp.stem] = (float(t), float(psi))
    assert finals["heading3"] == finals["heading-mixed"] == finals["heading"]  # bit for bit
    t, psi = finals["heading3"]
    assert t == pytest.approx(2.0, abs=1e-12)
    ours = simulate(ssp3_dir / "heading3.ssp", parameter_set=variant, stop_time=2.0, algorithm="jacobi")
    assert psi == pytest.approx(float(ours["plant.psi"][-1]), rel=0, abs=1e-12)  # ecos is Jacobi
