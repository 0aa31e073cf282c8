import textwrap

import pytest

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


@pytest.fixture
def write_spec(tmp_path, heading_ssp):
    """Write a spec file (BASE by default) with the session's heading.ssp; returns its path."""
    counter = [0]

    def write(text=BASE, **fmt):
        counter[0] += 1
        path = tmp_path / f"spec{counter[0]}.toml"
        path.write_text(textwrap.dedent(text).format(ssp=heading_ssp, **fmt), "utf-8")
        return path

    return write
