"""Shared helpers of the campaign tests (fixtures are in conftest.py)."""

import os
import sys
from pathlib import Path

from auvcosim.build import ROOT

HERE = Path(__file__).resolve().parent
DELAY = 0.15  # s of wall time per run of the behaving runner (makes "mid-campaign" last a few seconds)

PI = 3.141592653589793

# The uncertain parameters, the two laws and the metric of the small campaign on the runners' closed-form
# model (campaign_runners.py): c1, c2 uniform in [-pi, pi], c4 on three levels; a spec adds its header,
# run and design above it.
ISHIGAMI_FACTORS = f"""[parameters."plant.c1"]
distribution = "uniform"
low = -{PI}
high = {PI}
[parameters."plant.c2"]
distribution = "uniform"
low = -{PI}
high = {PI}
[parameters."plant.c4"]
distribution = "levels"
values = [-1.0, 0.5, 2.0]
[variants.a]
parameter_set = "C-pid"
[variants.b]
parameter_set = "C-asmc-robust-bl"
[metrics]
error = ["plant.psi", "controller.psi_d"]
"""

BASE = """
name = "t"
[system]
path = "{ssp}"
parameter_set = "C-asmc-robust-bl"
[run]
stop_time = 2.0
[design]
method = "lhs"
samples = 8
seed = 7
[parameters."plant.c3"]
distribution = "uniform"
low = 0.7
high = 1.3
relative = true
[parameters."actuator.b_l"]
distribution = "truncnormal"
mean = 0.0227
std = 0.01
low = 0.0087
high = 0.0524
[variants.pid]
parameter_set = "C-pid"
[variants.robust]
parameter_set = "C-asmc-robust-bl"
[metrics]
error = ["plant.psi", "controller.psi_d"]
settle_time = 1.0
actuator = "actuator.delta_r"
actuator_limit = 0.20943951023931956
final = ["controller.b_hat"]
"""


def campaign_env():
    path = os.pathsep.join([str(ROOT / "src"), str(HERE), os.environ.get("PYTHONPATH", "")])
    return dict(os.environ, PYTHONPATH=path.rstrip(os.pathsep), AUVCOSIM_TEST_DELAY=str(DELAY))


def _dask():
    return str(Path(sys.executable).with_name("dask"))
