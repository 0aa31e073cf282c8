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


def test_outputs_read_before_initialization_ends_are_computed_from_the_values_set_so_far(unzipped):
    inst = Instance(unzipped["AttitudeController"])
    inst.set("angle", 0.3)  # an input with feedthrough to u, before the instance's model exists
    during = inst.get(["u", "s", "b_hat"])
    assert during[1] == 0.3 * C.ControllerParams().lam  # s = (w - psi_d_dot) + lam*e, e = psi - 0
    inst.exit_init()
    assert inst.get(["u", "s", "b_hat"]) == during
    assert math.isfinite(during[0])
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


def _direct(name):
    """An FMU class instantiated in this process without FMI (its glue is the same code)."""
    from auvcosim.build import FMU_SOURCES, ROOT
    from auvcosim.readme_tables import load_class

    cls = load_class(ROOT / FMU_SOURCES[name], name)
    return cls(instance_name="direct")


def test_reference_checks_hold_for_any_number_of_call_signatures():
    """Checked plans are kept per call signature (bounded); every signature is checked, however many."""
    inst = _direct("AuvHeadingPlant")
    vr = inst._tab.vr
    good = [vr["delta_r"], vr["D"]]
    for i in range(1000):  # 1000 distinct signatures: the plan cache starts over, checks do not
        refs = [good[i % 2]] * (1 + i % 400)
        inst.set_real(refs, [float(i)] * len(refs))
        assert inst.get_real([good[i % 2]]) == [float(i)]
        inst.set_real([good[i % 2], 17 + i], [-1.0, -1.0])  # one bad reference: the call changes nothing
        assert inst.get_real([good[i % 2]]) == [float(i)]
    assert all(len(p) <= 256 for p in inst._tab.set_plans[0].values())
    refused = [m.msg for m in inst.log_queue]
    assert len(refused) == 1000 and all("refused, nothing was set" in m for m in refused)
    assert "value reference 1016 does not exist (this FMU has 0 to 17)" in refused[-1]
