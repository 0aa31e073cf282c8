"""Our FMI 3.0 FMUs in other hosts: fmpy's simulate_fmu and ecos (ecospy), mixed with FMI 2.0 FMUs.

Each ecos run is a subprocess: a host failure must not take the test session with it, and
ecos prints to the process's stdout.
"""

import subprocess
import sys
import textwrap

import pytest
from fmpy import simulate_fmu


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
    pytest.importorskip("ecospy")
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
    # ecos reads an array variable as its first element and writes one value into it
    assert float(values["probe::fin"]) == 0.1  # fin[0] = k*cmd[0] + offsets[0] = 0.1
    assert float(values["probe::total"]) == 0.0  # the one-value set of cmd was refused
