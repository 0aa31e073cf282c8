"""Arguments as a user types them: ``--record`` before the system, exit statuses, build errors, ``python -m``."""

import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from auvcosim.build import ROOT


def cli(*args, cwd, env=None, module="auvcosim"):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), **(env or {}))
    return subprocess.run(
        [sys.executable, "-m", module, *map(str, args)], capture_output=True, text=True, cwd=cwd, env=env, timeout=600
    )


def _one_line(proc, status):
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == status, proc.stderr
    assert lines and re.match(r"auvcosim( [a-z-]+)?: error: ", lines[-1]), proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[-1]


def test_python_m_auvcosim_is_the_command(tmp_path):
    out = cli("--version", cwd=tmp_path)
    assert out.returncode == 0 and out.stdout.startswith("auvcosim ")


def test_record_before_the_system_does_not_swallow_it(heading_ssp, tmp_path):
    out = cli("run", "--record", "plant.psi", "controller.psi_d", heading_ssp, "--stop-time", "0.01",
              "--output", "r.csv", cwd=tmp_path)  # fmt: skip
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "r.csv").read_text().splitlines()[0] == "time,plant.psi,controller.psi_d"
    out = cli("run", heading_ssp, "--record", "plant.psi", "--record", "plant.w", "--stop-time", "0.01",
              "--output", "s.csv", cwd=tmp_path)  # fmt: skip
    assert out.returncode == 0 and (tmp_path / "s.csv").read_text().splitlines()[0] == "time,plant.psi,plant.w"
    out = cli("validate", "--record", "plant.psi", heading_ssp, cwd=tmp_path)
    assert out.returncode == 0 and "no problems" in out.stdout, out.stdout + out.stderr


@pytest.mark.parametrize(
    "args, status, text",
    [
        (("run", "--stop-time", "0.01"), 2, "the following argument is required: system"),
        (("run", "{ssp}", "--record", "plant.psii", "--stop-time", "0.01"), 2, "has no variable 'psii'"),
        (("run", "{ssp}", "--parameter-set", "nope", "--stop-time", "0.01"), 2, "nope"),
        (("run", "{ssp}", "--step", "0.3", "--stop-time", "1"), 2, "0.3"),
        (("run", "{ssp}", "--stop-time", "-1"), 2, "--stop-time must be > 0"),
        (("run", "{ssp}", "--timeout", "0.3", "--stop-time", "200"), 124, "time limit"),
        (("build", "--platforms", "mac"), 2, "mac is not one of linux64, win64"),
        (("build", "--out", "/proc/auvcosim-build"), 2, "--out '/proc/auvcosim-build'"),
        (("validate",), 2, "the following arguments are required"),
    ],
)
def test_exit_status_and_one_line(heading_ssp, tmp_path, args, status, text):
    args = [str(heading_ssp) if a == "{ssp}" else a for a in args]
    line = _one_line(cli(*args, cwd=tmp_path), status)
    assert text in line, line


def test_build_fmus_py_says_one_line_for_an_unwritable_folder(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "build_fmus.py"), "--out", "/proc/auvcosim-build"],
                          capture_output=True, text=True, cwd=tmp_path, timeout=120)  # fmt: skip
    assert _one_line(proc, 2).startswith("auvcosim: error: --out '/proc/auvcosim-build': cannot write")


def test_missing_compiler_names_what_works(tmp_path):
    line = _one_line(cli("build", "--out", "b", "--fmi", "2", cwd=tmp_path, env={"CC": "no-such-cc"}), 1)
    assert "$CC='no-such-cc' not found" in line and "apt-get install gcc" in line
    assert not (tmp_path / "b" / "fmus").exists() or not any((tmp_path / "b" / "fmus").iterdir())
    # the FMI 3.0 FMUs have the same C FMI layer: the same one line
    line = _one_line(cli("build", "--out", "b3", "--fmi", "3", cwd=tmp_path, env={"CC": "no-such-cc"}), 1)
    assert "$CC='no-such-cc' not found" in line
    # a PATH with gcc and without MinGW-w64 (installed or not on this machine): the linux64 build alone is offered
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "gcc").symlink_to(shutil.which("gcc"))
    path = os.path.dirname(sys.executable) + os.pathsep + str(bin_dir)
    line = _one_line(cli("build", "--out", "b", "--fmi", "2", "--platforms", "linux64,win64", cwd=tmp_path,
                         env={"PATH": path, "CC": ""}), 1)  # fmt: skip
    assert "'x86_64-w64-mingw32-gcc' not found" in line and "(--platforms linux64)" in line


def test_cc_is_the_linux_compiler(tmp_path):
    from auvcosim.fmi import layer

    gcc = layer.compiler_for("linux64")
    os.environ["CC"] = gcc
    try:
        assert layer.compiler_for("linux64") == gcc
        os.environ["CC"] = "no-such-cc"
        with pytest.raises(layer.LayerBuildError, match="no-such-cc"):
            layer.compiler_for("linux64")
    finally:
        del os.environ["CC"]


def test_plot_puts_reference_and_response_on_one_axis_and_ignores_a_start_spike():
    import numpy as np

    from auvcosim.cli import _panels, _robust_range

    names = ["plant.psi", "controller.psi_d", "controller.s", "guidance.theta_setpoint", "plant.theta", "x.e_d"]
    assert _panels(names) == [["plant.psi", "controller.psi_d"], ["controller.s"],
                              ["guidance.theta_setpoint", "plant.theta"], ["x.e_d"]]  # fmt: skip
    y = np.concatenate([[50.0], np.sin(np.linspace(0, 10, 2000))])  # one spike at t = 0
    lo, hi = _robust_range(y, [])
    assert -1.2 < lo < -0.9 and 0.9 < hi < 1.2
    lo, hi = _robust_range(y, [(-12.0, 12.0)])  # limit lines stay in view
    assert lo < -12 and hi > 12
    assert _robust_range(np.array([np.nan]), []) is None


def test_run_plot_draws_the_actuator_limits(heading_ssp):
    from auvcosim.cli import plot_limits
    from auvcosim.master import Simulator

    with Simulator(heading_ssp) as sim:
        plan = sim.plan("C-pid", stop_time=0.01, record=["actuator.delta_r", "plant.psi"])
    limits = plot_limits(plan)
    ((lo, hi),) = limits["actuator.delta_r"]
    assert hi == -lo == pytest.approx(np.radians(12.0), rel=1e-15)  # the actuator's delta_max
    assert "plant.psi" not in limits
