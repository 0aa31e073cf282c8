"""The command line as a user types it (through ``python -m auvcosim.cli``)."""

import csv
import json
import subprocess
import sys

import pytest

from auvcosim.build import ROOT


def run(*args, cwd=None, env=None):
    env_path = str(ROOT / "src")
    import os

    env = dict(os.environ, PYTHONPATH=env_path + os.pathsep + os.environ.get("PYTHONPATH", ""), **(env or {}))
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
        tmp_path / "figures" / "r.png",  # a folder that does not exist yet
        "--record",
        "plant.psi",
        "actuator.delta_r",
    )
    assert out.returncode == 0, out.stderr
    assert "501 rows" in out.stdout
    lines = (tmp_path / "r.csv").read_text().splitlines()
    assert lines[0].split(",") == ["time", "plant.psi", "actuator.delta_r"]
    side = json.loads((tmp_path / "r.json").read_text())
    assert side["status"] == "complete" and side["rows"] == 501 and side["run"]["parameter_set"] == "C-pid"
    assert [c["unit"] for c in side["columns"]] == ["s", "rad", "rad"]
    assert (tmp_path / "figures" / "r.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rows = list(csv.reader(lines[1:]))
    assert len(rows) == 501 and float(rows[-1][0]) == 0.5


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
    assert out.returncode == 2  # a bad argument, refused before anything runs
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
        "--no-climb",  # the climb runs once, below, in the native run's compiled kernel
    )
    assert out.returncode == 0, out.stderr
    md = (tmp_path / "rp" / "metrics.md").read_text()
    assert "C-pid" in md and "C-asmc-do-aw-robust-bl" in md and "IAE" in md
    assert (tmp_path / "rp" / "figures" / "C-robust-bl_fig5_heading.png").is_file()
    assert (tmp_path / "rp" / "runs" / "C-pid.csv").is_file()
    assert not (tmp_path / "rp" / "climb").exists()
    native = run("reproduce-paper", "--out", tmp_path / "rpn", "--stop-time", "1", "--variants", "C-pid",
                 "C-asmc-do-aw-robust-bl", "--jobs", "1", "--fmus", "native")  # fmt: skip
    assert native.returncode == 0, native.stderr
    for name in ("metrics.csv", "runs/C-pid.csv", "runs/C-asmc-do-aw-robust-bl.csv"):  # the same numbers
        assert (tmp_path / "rpn" / name).read_bytes() == (tmp_path / "rp" / name).read_bytes(), name
    # the Section 6 climb (by default on): every variant over the system's horizon, a table row and figures
    from auvcosim.systems.climb import VARIANTS

    rows = (tmp_path / "rpn" / "climb" / "climb_metrics.csv").read_text().splitlines()[1:]
    assert sorted(r.split(",")[0] for r in rows) == sorted(VARIANTS), rows
    assert list((tmp_path / "rpn" / "climb" / "figures").glob("*.png"))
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
    # every climb variant states the plant's initial state: nothing to warn about
    assert out.stderr == ""


# ----------------------------------------------------------------------------- pre-flight and limits


def _one_line_error(out, status):
    lines = out.stderr.splitlines()
    assert out.returncode == status, out.stdout + out.stderr
    assert "Traceback" not in out.stderr + out.stdout
    assert len(lines) == 1 and lines[0].startswith("auvcosim: error: "), out.stderr
    return lines[0]


@pytest.fixture(scope="module")
def shipped(ssp_dir, fmu_dir, tmp_path_factory):
    """Every valid shipped system as a user gives it: the two .ssp, the committed ssp/ folders with
    the built FMUs added (what the .ssp archives pack), and their SystemStructure.ssd."""
    import shutil
    import zipfile

    out = tmp_path_factory.mktemp("shipped")
    systems = []
    for name in ("heading", "climb"):
        ssp = ssp_dir / f"{name}.ssp"
        folder = out / name
        shutil.copytree(ROOT / "ssp" / name, folder)
        with zipfile.ZipFile(ssp) as zf:
            for info in zf.infolist():
                target = folder / info.filename
                if info.filename.endswith(".fmu"):
                    target.write_bytes(zf.read(info))
                else:  # the committed folder is what the archive packs
                    assert target.read_bytes() == zf.read(info), info.filename
        systems += [ssp, folder, folder / "SystemStructure.ssd"]
    return systems


def test_every_shipped_system_validates_with_no_problem_and_runs(shipped, tmp_path):
    out = run("validate", *shipped, cwd=tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    headers = [line for line in out.stdout.splitlines() if not line.startswith("  ")]
    assert len(headers) == len(shipped)
    for system, header in zip(shipped, headers):
        assert header.startswith(f"{system}: no problems"), header
        if "climb" not in str(system):
            assert header == f"{system}: no problems"
    for system in shipped:
        out = run("run", system, "--stop-time", "0.01", "--record", "plant.psi", cwd=tmp_path)
        assert out.returncode == 0, out.stderr
        assert "11 rows" in out.stdout and "Traceback" not in out.stderr


def test_validate_an_ssd_given_directly_and_an_fmu_that_is_not_one(heading_ssp, tmp_path):
    import shutil
    import zipfile

    with zipfile.ZipFile(heading_ssp) as zf:
        zf.extractall(tmp_path / "h")
    out = run("validate", tmp_path / "h" / "SystemStructure.ssd")
    assert out.returncode == 0 and out.stdout.strip().endswith("SystemStructure.ssd: no problems"), out.stdout
    shutil.copy(heading_ssp, tmp_path / "renamed.fmu")
    out = run("validate", tmp_path / "renamed.fmu")
    assert out.returncode == 1
    assert f"file '{tmp_path / 'renamed.fmu'}': FMU '{tmp_path / 'renamed.fmu'}' is an SSP archive" in out.stdout


def test_an_fmi_2_description_relabelled_3_0_is_refused_as_such(fmu_dir, tmp_path):
    import zipfile

    src = fmu_dir / "RudderActuator.fmu"
    fmu3 = tmp_path / "fmi3.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(fmu3, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                data = data.replace(b'fmiVersion="2.0"', b'fmiVersion="3.0"')
            zout.writestr(info, data)
    out = run("validate", fmu3)
    assert out.returncode == 1
    assert "modelDescription.xml (FMI 3.0) has no instantiationToken attribute, which FMI 3.0 requires" in out.stdout
    assert len(out.stdout.splitlines()) == 2  # the header and the one problem


@pytest.mark.parametrize(
    "args,message",
    [
        (("run", "{ssp}", "--output", "{file}/r.csv"), "--output '{file}/r.csv': '{file}' is a file, not a folder"),
        (("run", "{ssp}", "--plot", "{file}/sub/p.png"), "--plot '{file}/sub/p.png': '{file}' is a file, not a folder"),
        (
            ("run", "{ssp}", "--plot", "/sys/auvcosim-test/p.png"),  # not writable, even for root
            "--plot '/sys/auvcosim-test/p.png': cannot write in '/sys' (Permission denied)",
        ),
        (("build", "--out", "{file}"), "--out '{file}': is a file, not a folder"),
        (("reproduce-paper", "--out", "{file}", "--variants", "C-pid"), "--out '{file}': is a file, not a folder"),
        (("reproduce-paper", "--out", "{file}/rp"), "--out '{file}/rp': '{file}' is a file, not a folder"),
    ],
)
def test_unwritable_outputs_are_refused_before_any_work(heading_ssp, tmp_path, args, message):
    file = tmp_path / "a-file"
    file.write_text("x")
    before = sorted(tmp_path.rglob("*"))
    out = run(*[a.format(ssp=heading_ssp, file=file) for a in args], cwd=tmp_path)
    assert _one_line_error(out, 2) == "auvcosim: error: " + message.format(file=file)
    assert sorted(tmp_path.rglob("*")) == before  # nothing built, run or written


def test_the_step_limit_gives_the_count_and_how_to_raise_it(heading_ssp, tmp_path):
    line = _one_line_error(run("run", heading_ssp, "--stop-time", "1e300", cwd=tmp_path), 2)
    assert "0 .. 1e+300 s with a step of 0.001 s is 1e+303 macro steps, more than the limit of 100000000" in line
    assert "AUVCOSIM_MAX_STEPS" in line
    line = _one_line_error(run("run", heading_ssp, "--step", "1e-300", cwd=tmp_path), 2)
    assert "is 2e+302 macro steps" in line
    limited = {"AUVCOSIM_MAX_STEPS": "10"}
    line = _one_line_error(run("run", heading_ssp, "--stop-time", "0.02", cwd=tmp_path, env=limited), 2)
    assert "is 20 macro steps, more than the limit of 10" in line
    out = run("run", heading_ssp, "--stop-time", "0.01", cwd=tmp_path, env=limited)
    assert out.returncode == 0 and "11 rows" in out.stdout, out.stderr
    line = _one_line_error(run("run", heading_ssp, cwd=tmp_path, env={"AUVCOSIM_MAX_STEPS": "many"}), 2)
    assert line == "auvcosim: error: environment variable AUVCOSIM_MAX_STEPS='many' is not a positive integer"
