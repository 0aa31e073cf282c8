"""The Section 6 climb as an SSP system: portable, runs in our master and in libcosim."""

import math

import numpy as np
import pytest
from fmpy.ssp.ssd import read_ssd
from optional import require

from auvcosim.climb_report import RECORD, climb_metrics
from auvcosim.master import simulate

DEG = math.pi / 180
DELTA_MAX = 12 * DEG


@pytest.fixture(scope="module")
def climb_ssp(ssp_dir):
    return ssp_dir / "climb.ssp"


@pytest.fixture(scope="module")
def default_run(climb_ssp):
    return simulate(climb_ssp, output_interval=0.01, record=list(RECORD))


def test_climb_ssp_is_schema_valid(climb_ssp):
    ssd = read_ssd(str(climb_ssp), validate=True)
    assert {c.name for c in ssd.system.elements} == {"plant", "actuator", "yaw", "pitch", "guidance"}


def test_default_climb_keeps_depth_then_climbs_to_40_deg(default_run):
    m = climb_metrics(default_run.data, DELTA_MAX)
    assert m["depth_dev_keeping_m"] < 0.5  # depth keeping for 4 s at 30 m
    assert 9.0 < m["t_reach_40_s"] < 13.0
    assert m["pitch_err_max_deg"] < 3.0  # from 10 s to the surface
    assert m["yaw_dev_after_switch_deg"] < 1.0  # psi(0) = 2.4 deg, held at 0
    assert m["roll_dev_after_switch_deg"] < 1.0  # phi(0) = -2.2 deg, roll PD
    assert m["fin_saturation_s"] == 0.0
    assert 11.0 < m["t_surface_s"] < 14.0
    assert default_run.meta["decimation"]["pitch"] == 100  # controllers at 0.1 s, plant at 1 ms
    assert default_run.meta["decimation"]["guidance"] == 100


def test_gauss_seidel_multirate_equals_the_pure_model_loop(climb_ssp):
    from test_guidance import RETUNED, SECTION6_CONTROLLER, climb

    rows = climb(dict(SECTION6_CONTROLLER, **RETUNED, wn_ref=0.6), dict(SECTION6_CONTROLLER, **RETUNED), t_end=5.0)
    ours = simulate(climb_ssp, stop_time=5.0, record=["plant.theta", "plant.psi"])
    assert np.max(np.abs(ours["plant.theta"] - np.array([o["theta"] for _, o, *_ in rows]))) <= 1e-9
    assert np.max(np.abs(ours["plant.psi"] - np.array([o["psi"] for _, o, *_ in rows]))) <= 1e-9


def test_shared_fin_authority_clip_versus_scale(climb_ssp):
    """A saturating yaw loop (PID at 0.1 s) takes pitch authority away from the depth law."""
    clip = simulate(climb_ssp, parameter_set="pid-clip", stop_time=4.0, output_interval=0.01, record=list(RECORD))
    scale = simulate(climb_ssp, parameter_set="pid-scale", stop_time=4.0, output_interval=0.01, record=list(RECORD))
    mc, ms = climb_metrics(clip.data, DELTA_MAX), climb_metrics(scale.data, DELTA_MAX)
    assert mc["fin_saturation_s"] > 1.0 and ms["fin_saturation_s"] > 1.0
    assert mc["depth_dev_keeping_m"] > 1.0  # the depth law loses authority
    assert abs(mc["depth_dev_keeping_m"] - ms["depth_dev_keeping_m"]) > 0.1


def test_libcosim_climb_equals_our_jacobi_master(climb_ssp):
    require("libcosimpy.CosimExecution")
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    n = 3000
    ex = CosimExecution.from_ssp_file(str(climb_ssp), step_size=round(1e-3 * 1e9))
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    idx = {s.name.decode(): s.index for s in ex.slave_infos()}
    vr = {v.name.decode(): v.reference for v in ex.slave_variables(idx["plant"])}
    refs = [vr["theta"], vr["psi"], vr["phi"], vr["y"]]
    theirs = []
    for _ in range(n):
        ex.step()
        theirs.append(obs.last_real_values(idx["plant"], refs))
    ours = simulate(
        climb_ssp, stop_time=n * 1e-3, algorithm="jacobi", record=["plant.theta", "plant.psi", "plant.phi", "plant.y"]
    )
    mine = np.column_stack([ours[c] for c in ("plant.theta", "plant.psi", "plant.phi", "plant.y")])[1:]
    assert np.max(np.abs(mine - np.array(theirs))) <= 1e-6
