"""The command line as a user types it (through ``python -m auvcosim.cli``)."""

import csv
import subprocess
import sys

import pytest

from auvcosim.build import ROOT


def run(*args, cwd=None):
    env_path = str(ROOT / "src")
    import os

    env = dict(os.environ, PYTHONPATH=env_path + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run(
        [sys.executable, "-m", "auvcosim.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=env,
        timeout=600,
    )


def test_run_writes_csv_and_plot(heading_ssp, tmp_path):
    out = run(
        "run",
        heading_ssp,
        "--parameter-set",
        "C-pid",
        "--stop-time",
        "0.5",
        "--output",
        tmp_path / "r.csv",
        "--plot",
        tmp_path / "r.png",
        "--record",
        "plant.psi",
        "actuator.delta_r",
    )
    assert out.returncode == 0, out.stderr
    assert "501 rows" in out.stdout
    lines = (tmp_path / "r.csv").read_text().splitlines()
    assert lines[0].split(",") == ["time", "plant.psi", "actuator.delta_r"]
    assert "rad" in lines[1]
    assert (tmp_path / "r.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.reader(lines[2:]))
    assert float(rows[-1][0]) == 0.5


@pytest.mark.parametrize(
    "args,message",
    [
        (("run", "no-such.ssp"), "does not exist"),
        (("run", "{ssp}", "--stop-time", "-1"), "--stop-time must be > 0"),
        (("run", "{ssp}", "--step", "abc"), "--step must be a number"),
        (("run", "{ssp}", "--output", "x.txt"), "must end in .csv"),
        (("run", "{ssp}", "--algorithm", "euler"), "invalid choice"),
        (("frobnicate",), "invalid choice"),
    ],
)
def test_bad_arguments_exit_2_with_message(heading_ssp, tmp_path, args, message):
    out = run(*[a.format(ssp=heading_ssp) for a in args], cwd=tmp_path)
    assert out.returncode == 2
    assert message in out.stderr
    assert "Traceback" not in out.stderr


def test_unknown_parameter_set_lists_the_available_ones(heading_ssp, tmp_path):
    out = run("run", heading_ssp, "--parameter-set", "nope", "--stop-time", "0.01", cwd=tmp_path)
    assert out.returncode == 1
    assert "nope" in out.stderr and "C-pid" in out.stderr
    assert "Traceback" not in out.stderr


def test_validate_reports_no_problem_for_our_files(fmu_dir, heading_ssp):
    out = run("validate", fmu_dir / "AuvHeadingPlant.fmu", fmu_dir / "AttitudeController.fmu", heading_ssp)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.count("no problems") == 3


def test_validate_lists_every_problem_of_a_broken_system(heading_ssp, tmp_path):
    import zipfile

    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(heading_ssp) as src, zipfile.ZipFile(broken, "w") as dst:
        for item in src.infolist():
            data = src.read(item.filename)
            if item.filename == "SystemStructure.ssd":
                data = data.replace(b'endConnector="angle"', b'endConnector="angel"')
                data = data.replace(
                    b'startElement="actuator" startConnector="du_r"', b'startElement="actuatr" startConnector="du_r"'
                )
            dst.writestr(item, data)
    out = run("validate", broken)
    assert out.returncode == 1
    assert "angel" in out.stdout and "actuatr" in out.stdout


def test_reproduce_paper_short(tmp_path):
    out = run(
        "reproduce-paper",
        "--out",
        tmp_path / "rp",
        "--stop-time",
        "1",
        "--variants",
        "C-pid",
        "C-asmc-do-aw-robust-bl",
        "--jobs",
        "1",
    )
    assert out.returncode == 0, out.stderr
    md = (tmp_path / "rp" / "metrics.md").read_text()
    assert "C-pid" in md and "C-asmc-do-aw-robust-bl" in md and "IAE" in md
    assert (tmp_path / "rp" / "figures" / "C-robust-bl_fig5_heading.png").is_file()
    assert (tmp_path / "rp" / "runs" / "C-pid.csv").is_file()
    bad = run("reproduce-paper", "--out", tmp_path / "rp2", "--variants", "C-nope")
    assert bad.returncode == 1 and "unknown variant" in bad.stderr


def test_version_and_usage_errors():
    from importlib.metadata import version

    out = run("--version")
    assert out.returncode == 0 and out.stdout.strip() == f"auvcosim {version('auvcosim')}"
    bad = run("reproduce-paper", "--jobs", "0")
    assert bad.returncode == 2 and "--jobs must be >= 1, got 0" in bad.stderr
    bad = run("reproduce-paper", "--jobs", "two")
    assert bad.returncode == 2 and "--jobs must be a whole number" in bad.stderr


def test_every_option_has_a_help_text():
    import argparse

    from auvcosim.cli import make_parser

    parser = make_parser()
    missing = []
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, p in sub.choices.items():
        for action in p._actions:
            if not isinstance(action, argparse._HelpAction) and not action.help:
                missing.append(f"{name} {'/'.join(action.option_strings) or action.dest}")
    assert not missing, missing


def test_reproduce_paper_draws_each_group_of_variants_once(tmp_path):
    out = run(
        "reproduce-paper",
        "--out",
        tmp_path / "rp",
        "--stop-time",
        "0.5",
        "--variants",
        "C-pid",
        "--no-climb",
        "--jobs",
        "1",
    )
    assert out.returncode == 0, out.stderr
    heads = sorted(p.name for p in (tmp_path / "rp" / "figures").glob("*_fig5_heading.png"))
    assert heads == ["C-literal-sgn_fig5_heading.png"], heads


def test_results_csv_has_ordinary_file_permissions(heading_ssp, tmp_path):
    import os

    out = run("run", heading_ssp, "--stop-time", "0.01", "--record", "plant.psi", "--output", tmp_path / "p.csv")
    assert out.returncode == 0, out.stderr
    umask = os.umask(0)
    os.umask(umask)
    assert (tmp_path / "p.csv").stat().st_mode & 0o777 == 0o666 & ~umask


def test_the_climb_runs_from_the_cli(ssp_dir, tmp_path):
    out = run(
        "run",
        ssp_dir / "climb.ssp",
        "--parameter-set",
        "asmc-do-aw-robust-bl-scale",
        "--stop-time",
        "1",
        "--record",
        "plant.theta",
        "plant.y",
        "--output",
        tmp_path / "c.csv",
    )
    assert out.returncode == 0, out.stderr
    assert "1001 rows" in out.stdout and "asmc-do-aw-robust-bl-scale" in out.stdout
