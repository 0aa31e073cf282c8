"""The heading SSP co-simulated: against the monolithic reference and against libcosim."""

import numpy as np
import pytest

from auvcosim.master import simulate
from auvcosim.models import params as P
from auvcosim.monolithic import simulate_heading
from auvcosim.systems.heading import heading_system, variant_parameters
from auvcosim.systems.sspwriter import pack_ssp, rebind_ssp

VARIANTS = {v[0]: v for v in P.variants()}


@pytest.mark.parametrize(
    "name",
    ["C-pid", "C-asmc-literal-sgn", "C-asmc-do-robust-bl", "C-asmc-do-aw-literal-sgn", "U1-asmc-do-aw-robust-bl"],
)
def test_gauss_seidel_cosimulation_equals_monolithic_reference(heading_ssp, name):
    _, reading, law, mode, sw = VARIANTS[name]
    res = simulate(
        heading_ssp, parameter_set=name, stop_time=3.0, record=["plant.psi", "actuator.delta_r", "controller.u"]
    )
    ref = simulate_heading(variant_parameters(reading, law, mode, sw), stop_time=3.0, step=1e-3)
    assert np.array_equal(res.time, ref["time"])
    assert np.max(np.abs(res["plant.psi"] - ref["plant.psi"])) <= 1e-9
    assert np.max(np.abs(res["controller.u"] - ref["controller.u"])) <= 1e-9


def test_jacobi_adds_delay_that_gauss_seidel_does_not(heading_ssp):
    gs = simulate(heading_ssp, parameter_set="C-pid", stop_time=2.0, record=["plant.psi"])
    ja = simulate(heading_ssp, parameter_set="C-pid", stop_time=2.0, record=["plant.psi"], algorithm="jacobi")
    assert np.max(np.abs(gs["plant.psi"] - ja["plant.psi"])) > 1e-6


def _libcosim_psi(ssp, n_steps, step=1e-3):
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    ex = CosimExecution.from_ssp_file(str(ssp), step_size=round(step * 1e9))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(idx["plant"])}["psi"]
    out = []
    for _ in range(n_steps):
        ex.step()
        out.append(obs.last_real_values(idx["plant"], [vr])[0])
    return np.array(out)


@pytest.mark.parametrize("variant,how", [(None, None), ("C-pid", "packed"), ("U1-asmc-literal-bl", "rebound")])
def test_libcosim_trajectory_equals_our_jacobi_master(heading_ssp, fmu_dir, tmp_path, variant, how):
    """libcosim applies the one ParameterBinding per component: the canonical variant, or another one
    when the .ssp is packed for it alone or rebound to it (rebind_ssp)."""
    pytest.importorskip("libcosimpy")
    ssp = heading_ssp
    if how == "packed":
        ssp = pack_ssp(heading_system(variants=[variant]), fmu_dir, tmp_path / f"{variant}.ssp")
    elif how == "rebound":
        ssp = rebind_ssp(heading_ssp, variant, tmp_path / f"{variant}.ssp")
    n = 1500
    theirs = _libcosim_psi(ssp, n)
    ours = simulate(ssp, stop_time=n * 1e-3, algorithm="jacobi", record=["plant.psi"])
    # row 0 of ours is t0; libcosim's observer reports after each step: compare t1..tN
    assert np.max(np.abs(ours["plant.psi"][1:] - theirs)) <= 1e-9
    if variant is not None:  # the variant bound is the variant our master applies by name on the shipped .ssp
        assert ours.meta["parameter_set"] == variant
        named = simulate(heading_ssp, variant, stop_time=n * 1e-3, algorithm="jacobi", record=["plant.psi"])
        assert named["plant.psi"].tobytes() == ours["plant.psi"].tobytes()
