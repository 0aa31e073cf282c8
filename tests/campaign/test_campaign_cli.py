"""``auvcosim campaign run|report`` as a user types them: errors are messages, nothing half-written."""

import os
import subprocess
import sys

import pytest
from test_campaign_report import GRID, grid_metrics, make_folder

from auvcosim.build import ROOT


def cli(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run(
        [sys.executable, "-m", "auvcosim.cli", "campaign", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=300,
    )


def test_a_bad_spec_is_refused_before_anything_runs(write_spec, tmp_path):
    text = (
        GRID.replace('"controller.k"', '"controller.kk"')
        .replace("points = 3", "points = 1")
        .replace('[variants.a]\nparameter_set = "C-pid"', '[variants.a]\nparameter_set = "C-none"')
    )
    out = cli("run", write_spec(text), "--out", tmp_path / "out")
    assert out.returncode == 2, out.stderr
    assert "the campaign spec is invalid" in out.stderr
    assert 'parameters."controller.phi".points: must be >= 2' in out.stderr
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "out").exists()
    spec = write_spec(GRID.replace('"controller.k"', '"controller.kk"').replace("C-pid", "C-none"))
    out = cli("run", spec, "--out", tmp_path / "out")
    assert out.returncode == 2
    assert "parameters.\"controller.kk\": unknown variable 'kk' of component 'controller'" in out.stderr
    assert "variants.a.parameter_set: unknown variant: the system has no parameter set 'C-none'" in out.stderr
    assert not (tmp_path / "out").exists()


def test_a_settling_time_after_the_stop_is_refused(write_spec, tmp_path):
    text = GRID.replace('error = ["plant.psi", "controller.psi_d"]', 'error = "plant.psi"\nsettle_time = 5.0')
    spec = write_spec(text)
    out = cli("run", spec, "--out", tmp_path / "out")
    assert out.returncode == 2
    assert "metrics.settle_time: 5 s is not before the stop time 1 s" in out.stderr
    assert not (tmp_path / "out").exists()


def test_a_missing_system_says_how_to_build_it(write_spec, tmp_path):
    spec = write_spec(GRID.replace("{ssp}", "no/such.ssp"))
    out = cli("run", spec, "--out", tmp_path / "out")
    assert out.returncode == 2
    assert "system.path:" in out.stderr and "does not exist" in out.stderr and "build_fmus.py" in out.stderr


@pytest.mark.parametrize(
    "args,message",
    [
        (("--workers", "0"), "--workers must be >= 1"),
        (("--samples", "many"), "--samples must be a whole number"),
        (("--stop-time", "-2"), "--stop-time must be > 0"),
        (("--workers", "1", "--scheduler", "tcp://127.0.0.1:1"), "not allowed with argument"),
    ],
)
def test_bad_arguments(write_spec, tmp_path, args, message):
    out = cli("run", write_spec(GRID), "--out", tmp_path / "out", *args)
    assert out.returncode == 2 and message in out.stderr and "Traceback" not in out.stderr


def test_report_of_a_campaign_folder(write_spec, tmp_path):
    folder = tmp_path / "c"
    make_folder(write_spec(GRID), folder, grid_metrics)
    out = cli("report", folder, "--out", tmp_path / "elsewhere")
    assert out.returncode == 0, out.stderr
    assert "wrote" in out.stdout
    assert (tmp_path / "elsewhere" / "report.md").read_text().startswith("# Campaign report: r")
    assert (tmp_path / "elsewhere" / "figures" / "heatmap-IAE.png").exists()
    assert not (folder / "report").exists()


def test_report_of_a_folder_that_is_no_campaign(tmp_path):
    out = cli("report", tmp_path)
    assert out.returncode == 2 and "not a campaign folder" in out.stderr and "Traceback" not in out.stderr
    out = cli("report", tmp_path / "nope")
    assert out.returncode == 2 and "does not exist" in out.stderr


def test_the_same_folder_refuses_another_spec(write_spec, tmp_path):
    folder = tmp_path / "c"
    make_folder(write_spec(GRID), folder, grid_metrics)
    out = cli("run", write_spec(GRID.replace("points = 3", "points = 4")), "--out", folder)
    assert out.returncode == 2
    assert "the output folder holds another campaign" in out.stderr and "parameters.controller.phi.points" in out.stderr
