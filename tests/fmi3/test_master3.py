"""The FMI 3.0 and mixed systems in our master (auvcosim.master.simulate) and the CLI: bit for bit the
FMI 2.0 systems with the same parameter set."""

import csv
import subprocess
import sys

import pytest

from auvcosim.master import simulate

HEADING = ["plant.psi", "plant.w", "plant.beta", "controller.u", "controller.b_hat", "actuator.delta_r"]
CLIMB = ["plant.depth", "plant.theta", "plant.psi", "plant.phi", "guidance.delta_e_cmd", "guidance.phase"]


def _same(a, b, names):
    for n in names:
        assert a[n].tobytes() == b[n].tobytes(), n  # bit for bit (also the sign of zeros)
    assert a["time"].tobytes() == b["time"].tobytes()


@pytest.mark.parametrize("variant", ["C-asmc-do-aw-robust-bl", "C-pid", "U1-asmc-robust-bl"])
def test_fmi3_heading_system_equals_the_fmi2_one_bit_for_bit(ssp_dir, ssp3_dir, variant):
    kw = dict(parameter_set=variant, stop_time=8.0, record=HEADING)
    ref = simulate(ssp_dir / "heading.ssp", **kw)
    got = simulate(ssp3_dir / "heading3.ssp", **kw)
    assert len(got["time"]) == len(ref["time"]) == 8001
    _same(got, ref, HEADING)
    assert abs(ref["plant.psi"][-1] - ref["plant.psi"][0]) > 0.05  # the heading moved
    mixed = simulate(ssp3_dir / "heading-mixed.ssp", **kw)  # actuator FMI 2.0, plant and controller FMI 3.0
    _same(mixed, ref, HEADING)


def test_fmi3_heading_system_records_the_fin_array_element_wise(ssp3_dir):
    r = simulate(ssp3_dir / "heading3.ssp", stop_time=0.01, record=None)
    fins = [f"actuator.fin[{i}]" for i in (1, 2, 3, 4)]
    assert all(n in r.data.dtype.names for n in fins)
    # the '+' layout of the heading system: fins 1 and 2 are the rudder pair (f1 = r + d, f2 = r - d)
    assert r["actuator.fin[1]"][-1] == r["actuator.fin[2]"][-1] == r["actuator.delta_r"][-1] != 0.0


@pytest.mark.parametrize("variant", ["asmc-do-aw-robust-bl-clip", "pid-scale"])
def test_fmi3_climb_system_equals_the_fmi2_one_bit_for_bit(ssp_dir, ssp3_dir, variant):
    kw = dict(parameter_set=variant, stop_time=5.0, record=CLIMB)  # past the phase switch at 4 s
    ref = simulate(ssp_dir / "climb.ssp", **kw)
    got = simulate(ssp3_dir / "climb3.ssp", **kw)
    _same(got, ref, CLIMB)
    assert ref["guidance.phase"][-1] == 1.0
    mixed = simulate(ssp3_dir / "climb-mixed.ssp", **kw)  # plant and guidance FMI 3.0, the rest FMI 2.0
    _same(mixed, ref, CLIMB)


def test_cli_runs_the_fmi3_heading_system(ssp3_dir, ssp_dir, tmp_path):
    out = tmp_path / "h3.csv"
    r = subprocess.run(
        [sys.executable, "-m", "auvcosim.cli", "run", str(ssp3_dir / "heading3.ssp"), "--stop-time", "2",
         "--record", "plant.psi", "controller.u", "--output", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )  # fmt: skip
    assert r.returncode == 0, r.stdout + r.stderr
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert header == ["time", "plant.psi", "controller.u"]
    ref = simulate(ssp_dir / "heading.ssp", stop_time=2.0, record=["plant.psi", "controller.u"])
    assert float(rows[-1][0]) == 2.0 and len(rows) == 2002
    assert float(rows[-1][1]) == ref["plant.psi"][-1] and float(rows[-1][2]) == ref["controller.u"][-1]
