"""Jacobi mode against libcosim (Open Simulation Platform) on the same SSP archives.

libcosim's fixed-step algorithm steps every simulator, then transfers outputs
to inputs; our ``algorithm="jacobi"`` claims the same semantics, including
multi-rate decimation. Outputs agree row for row; libcosim's observer reports
an input after a step as the value used during that step, one row later than
ours (our row at ``t_k`` holds the inputs set at ``t_k``). Both load the same .ssp (with ``osp:Algorithm``
wrapping ``osp:FixedStepAlgorithm``, as libcosim requires).
"""

import numpy as np
import pytest
from master_support import GAIN, INTEGRATOR, RAMP, chain_system, write_system
from numpy.testing import assert_allclose

from auvcosim.master import simulate

libcosim = pytest.importorskip("libcosimpy.CosimExecution")


@pytest.fixture(scope="module", autouse=True)
def quiet_libcosim():
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

    log_output_level(CosimLogLevel.ERROR)


def _libcosim_run(ssp, step, n_steps, variables):
    """Values of ``variables`` (component.variable) after each of ``n_steps`` libcosim steps."""
    from libcosimpy.CosimObserver import CosimObserver

    ex = libcosim.CosimExecution.from_ssp_file(str(ssp), step_size=round(step * 1e9))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    index = {s.name.decode(): s.index for s in ex.slave_infos()}
    refs = {n: {v.name.decode(): v.reference for v in ex.slave_variables(i)} for n, i in index.items()}
    rows = []
    for _ in range(n_steps):
        ex.step()
        row = []
        for name in variables:
            comp, var = name.split(".", 1)
            row.append(obs.last_real_values(index[comp], [refs[comp][var]])[0])
        rows.append(row)
    return np.array(rows)


def _compare(ssp, outputs, inputs, n_steps, step=0.1):
    names = outputs + inputs
    ours = simulate(ssp, algorithm="jacobi", record=names)
    theirs = _libcosim_run(ssp, step, n_steps, names)
    # libcosim keeps time in integer nanoseconds, we use t0 + k*h: equal to rounding
    for j, name in enumerate(outputs):  # outputs read after step k: our row k+1
        assert_allclose(ours[name][1 : n_steps + 1], theirs[:, j], rtol=1e-12, atol=1e-12, err_msg=name)
    for j, name in enumerate(inputs, start=len(outputs)):
        # libcosim's observer reports the input used during step k (set at t_k) after that step;
        # our row at t_k holds the inputs set at t_k: the same values one row earlier
        assert_allclose(ours[name][:n_steps], theirs[:, j], rtol=1e-12, atol=1e-12, err_msg=name)


def test_chain_matches_libcosim(fixture_fmus, tmp_path):
    ssp = chain_system(tmp_path / "chain", fixture_fmus, slope=2.0, k=3.0, stop=2.0, ssp=True)
    _compare(ssp, ["src.y", "gain.y", "int.x"], ["gain.u", "int.u"], 20)


def test_feedback_loop_matches_libcosim(fixture_fmus, tmp_path):
    comps = [
        dict(name="plant", fmu="mfx_integrator", connectors=INTEGRATOR, bindings=[("base", {"x0": 1.0})]),
        dict(name="act", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": 1.0})]),
        dict(name="ctrl", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": -2.0})]),
    ]
    ssp = write_system(
        tmp_path / "loop",
        fixture_fmus,
        comps,
        [("plant.x", "ctrl.u"), ("ctrl.y", "act.u"), ("act.y", "plant.u")],
        stop=2.0,
        ssp=True,
    )
    _compare(ssp, ["plant.x", "act.y", "ctrl.y"], ["plant.u", "ctrl.u"], 20)


def test_multirate_matches_libcosim(fixture_fmus, tmp_path):
    comps = [
        dict(name="src", fmu="mfx_ramp", connectors=RAMP),
        dict(name="slow", fmu="mfx_integrator", connectors=INTEGRATOR, hint=0.5),
        dict(name="copy", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": 1.0})]),
    ]
    ssp = write_system(
        tmp_path / "mr", fixture_fmus, comps, [("src.y", "slow.u"), ("slow.x", "copy.u")], stop=2.0, ssp=True
    )
    # (a slow component's inputs are not compared: libcosim's observer refreshes a simulator's
    # values only when it finishes a step, so it shows them with a different lag)
    _compare(ssp, ["slow.x", "slow.h_last", "slow.t_last", "copy.y"], ["copy.u"], 20)
