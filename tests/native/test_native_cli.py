"""The native systems from the command line, as a user types it: ``auvcosim run --fmus native`` and
``auvcosim campaign run --fmus native`` take the native twin of a system of a build folder
(``DIR/ssp/NAME.ssp`` <-> ``DIR/native/ssp/NAME.ssp``), with the same results as the pythonfmu system;
what cannot be resolved is refused with one line naming what is wrong, before anything runs."""

import json
import os
import shutil
import subprocess
import sys

import pytest

from auvcosim.build import ROOT

RECORD = ("plant.psi", "controller.u", "actuator.delta_r")


def cli(*args, cwd=None):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.run(
        [sys.executable, "-m", "auvcosim.cli", *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=600,
    )


def _run(system, out, *extra):
    return cli("run", system, "--parameter-set", "C-asmc-do-aw-robust-bl", "--stop-time", "0.5", "--output", out,
               "--record", *RECORD, *extra)  # fmt: skip


def test_run_fmus_native_takes_the_native_twin_with_the_same_results(native_dir, tmp_path):
    pythonfmu = native_dir / "ssp" / "heading.ssp"
    a = _run(pythonfmu, tmp_path / "py.csv")
    assert a.returncode == 0, a.stderr
    assert "FMUs pythonfmu" in a.stdout and str(pythonfmu) in a.stdout
    b = _run(pythonfmu, tmp_path / "native.csv", "--fmus", "native")
    assert b.returncode == 0, b.stderr
    assert str(native_dir / "native" / "ssp" / "heading.ssp") in b.stdout and "FMUs native" in b.stdout
    rows = (tmp_path / "native.csv").read_text().splitlines()
    assert len(rows) == 502 and rows[0] == "time," + ",".join(RECORD)
    assert rows == (tmp_path / "py.csv").read_text().splitlines()  # the CSV writes every double exactly
    side = json.loads((tmp_path / "native.json").read_text())
    assert side["status"] == "complete"
    # and back: the pythonfmu twin of the native system
    c = _run(native_dir / "native" / "ssp" / "heading.ssp", tmp_path / "back.csv", "--fmus", "pythonfmu")
    assert c.returncode == 0, c.stderr
    assert "FMUs pythonfmu" in c.stdout and (tmp_path / "back.csv").read_text().splitlines() == rows


def test_run_fmus_refuses_what_has_no_twin(native_dir, tmp_path):
    lone = tmp_path / "elsewhere" / "heading.ssp"
    lone.parent.mkdir()
    shutil.copy(native_dir / "ssp" / "heading.ssp", lone)
    build = tmp_path / "build"
    (build / "ssp").mkdir(parents=True)
    shutil.copy(native_dir / "ssp" / "heading.ssp", build / "ssp" / "heading.ssp")  # no native/ beside it
    cases = [
        (("run", lone, "--fmus", "native"), f"--fmus native: {lone} is not in the ssp/ or native/ssp/ folder"),
        (("run", build / "ssp" / "heading.ssp", "--fmus", "native"),
         f"--fmus native: there is no {build / 'native' / 'ssp' / 'heading.ssp'} beside"),
        (("run", native_dir / "ssp", "--fmus", "native"), "is not an .ssp archive"),
        (("run", lone, "--fmus", "C"), "argument --fmus: invalid choice: 'C'"),
    ]  # fmt: skip
    for args, message in cases:
        out = cli(*args, "--stop-time", "0.1")
        assert out.returncode == 2, (args, out.stdout, out.stderr)
        assert message in out.stderr, (args, out.stderr)
        said = [line for line in out.stderr.splitlines() if line.strip() and not line.startswith(("usage:", " "))]
        assert "Traceback" not in out.stderr and len(said) == 1, out.stderr  # one line (after argparse's usage)


SPEC = """
name = "twins"
[system]
path = "{ssp}"
[run]
stop_time = 0.5
step = 0.001
[design]
method = "lhs"
samples = 2
seed = 5
[parameters."plant.c3"]
distribution = "uniform"
relative = true
low = 0.5
high = 1.5
[variants.robust]
parameter_set = "C-asmc-do-aw-robust-bl"
[metrics]
error = ["plant.psi", "controller.psi_d"]
settle_time = 0.2
actuator = "actuator.delta_r"
actuator_limit = 0.20943951023931956
"""


def test_campaign_run_fmus_native_runs_the_specs_system_on_the_native_fmus(native_dir, tmp_path):
    pytest.importorskip("distributed", reason="campaigns need the campaign extra (dask.distributed)")
    from auvcosim.campaign import read_results

    spec = tmp_path / "twins.toml"
    spec.write_text(SPEC.format(ssp=(native_dir / "ssp" / "heading.ssp").as_posix()), "utf-8")
    runs = {}
    for kind in ("pythonfmu", "native"):
        out = cli("campaign", "run", spec, "--out", tmp_path / kind, "--workers", "1", "--fmus", kind)
        assert out.returncode == 0, out.stderr[-3000:]
        twin = native_dir / ("native/ssp" if kind == "native" else "ssp") / "heading.ssp"
        assert f"system: {twin} ({kind} FMUs)" in out.stdout
        manifest = json.loads((tmp_path / kind / "campaign.json").read_text())
        assert manifest["system"] == str(twin)
        runs[kind] = read_results(tmp_path / kind).sort_values(["sample", "variant"]).reset_index(drop=True)
    metrics = [c for c in runs["native"].columns if c in ("IAE", "ISE", "ITAE", "max_abs_e_after", "tv_per_s")]
    assert len(metrics) >= 3 and len(runs["native"]) == 2
    for col in metrics:  # the same numbers, bit for bit
        assert runs["native"][col].tolist() == runs["pythonfmu"][col].tolist(), col
    # resuming the pythonfmu folder on the native system is refused: another system file
    again = cli("campaign", "run", spec, "--out", tmp_path / "pythonfmu", "--workers", "1", "--fmus", "native")
    assert again.returncode != 0 and "ran on another system file" in again.stderr, again.stderr
    assert "Traceback" not in again.stderr
    # a spec whose system has no twin: one line, nothing made
    alone = tmp_path / "alone.toml"
    shutil.copy(native_dir / "ssp" / "heading.ssp", tmp_path / "heading.ssp")
    alone.write_text(SPEC.format(ssp=(tmp_path / "heading.ssp").as_posix()), "utf-8")
    bad = cli("campaign", "run", alone, "--out", tmp_path / "none", "--workers", "1", "--fmus", "native")
    assert bad.returncode == 2 and "is not in the ssp/ or native/ssp/ folder of a build" in bad.stderr, bad.stderr
    assert not (tmp_path / "none").exists()
