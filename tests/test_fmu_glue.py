"""The FMU glue (src/auvcosim/fmi/base.py) as an importer sees it: lazy outputs, once-per-step
input checks, the systems it serves run without a single error in the FMUs' logs."""

import math

import pytest
from fmu_util import Instance

from auvcosim.models import controller as C


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_cosimulation_logs_no_error_or_fatal(heading_ssp, algorithm):
    """Initialization propagation sets inputs before any model exists: nothing may go wrong there."""
    from auvcosim.master import simulate

    r = simulate(heading_ssp, stop_time=0.2, algorithm=algorithm)
    bad = [(c, line) for c, lines in r.fmu_log.items() for line in lines if "Error" in line or "Fatal" in line]
    assert bad == []
    assert r.meta["steps"] == 200


def test_outputs_read_before_initialization_ends_are_the_start_values(unzipped):
    inst = Instance(unzipped["AttitudeController"])
    inst.set("angle", 0.3)  # an input with feedthrough to u, before any model exists
    assert inst.get(["u", "s", "b_hat"]) == [0.0, 0.0, 0.0]
    inst.exit_init()
    u, s = inst.get(["u", "s"])
    assert s != 0.0 and math.isfinite(u)
    inst.free()


def test_an_output_is_recomputed_after_an_input_it_depends_on_changes_and_only_then(unzipped):
    """u depends on angle (declared feedthrough), not on delta: set delta, read u: the same number,
    set angle, read u: the law evaluated again with the new angle."""
    inst = Instance(unzipped["AttitudeController"], params={"setpoint_source": 0, "law": 0})
    inst.exit_init()
    inst.set("angle", 0.1)
    u1 = inst.get(["u"])[0]
    inst.set("delta", 0.05)
    assert inst.get(["u"])[0] == u1
    inst.set("angle", 0.2)
    u2 = inst.get(["u"])[0]
    model = C.Controller(C.ControllerParams(setpoint_source=0, law=0))
    assert u2 == model.outputs((0.2, 0.0, 0.0, 0.05, 0.0, 0.0))["u"] != u1
    inst.free()
