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


def _one_line(out):
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert "Traceback" not in out.stderr
    assert len(lines) == 1 and lines[0].startswith("auvcosim: error: "), out.stderr
    return lines[0]


def test_a_damaged_part_stops_run_and_report_with_one_line_and_repair_fixes_it(write_spec, tmp_path):
    folder = tmp_path / "c"
    spec = write_spec(GRID)
    make_folder(spec, folder, grid_metrics)
    part = next((folder / "results").glob("part-*.parquet"))
    data = bytearray(part.read_bytes())
    data[100] ^= 0x10
    part.write_bytes(bytes(data))
    for args in (("report", folder), ("run", spec, "--out", folder)):
        out = cli(*args)
        assert out.returncode == 1
        line = _one_line(out)
        assert f"results/{part.name} does not match its SHA-256" in line and "campaign repair" in line
    assert not (folder / "report").exists()
    out = cli("repair", folder)
    assert out.returncode == 0 and "moved to quarantine" in out.stdout, out.stderr
    out = cli("report", folder)
    assert out.returncode == 0, out.stderr


def test_a_second_client_is_refused_naming_the_holder(write_spec, tmp_path):
    import socket

    from auvcosim.campaign.lock import FolderLock

    folder = tmp_path / "c"
    spec = write_spec(GRID)
    make_folder(spec, folder, grid_metrics)
    with FolderLock(folder, "campaign run"):
        out = cli("run", spec, "--out", folder)
        assert out.returncode == 2
        line = _one_line(out)
        assert f"another client is using this campaign folder (host {socket.gethostname()}, PID {os.getpid()}" in line
        out = cli("repair", folder)
        assert out.returncode == 2 and f"PID {os.getpid()}" in out.stderr


def test_a_scheduler_that_is_no_address_and_an_out_that_is_a_file_are_refused_first(write_spec, tmp_path):
    out = cli("run", write_spec(GRID), "--out", tmp_path / "out", "--scheduler", "not a url")
    assert out.returncode == 2 and "--scheduler 'not a url': not a Dask scheduler address" in _one_line(out)
    assert not (tmp_path / "out").exists()
    (tmp_path / "file").write_text("mine")
    out = cli("run", write_spec(GRID), "--out", tmp_path / "file")
    assert out.returncode == 2 and "exists and is not a folder" in _one_line(out)
    assert (tmp_path / "file").read_text() == "mine"


def test_report_writes_atomically_never_through_a_symlink_and_refuses_unwritable_folders(write_spec, tmp_path):
    folder = tmp_path / "c"
    make_folder(write_spec(GRID), folder, grid_metrics)
    (folder / "report").mkdir()
    target = tmp_path / "precious.txt"
    target.write_text("keep me")
    (folder / "report" / "summary.csv").symlink_to(target)
    out = cli("report", folder)
    assert out.returncode == 0, out.stderr
    assert target.read_text() == "keep me" and not (folder / "report" / "summary.csv").is_symlink()
    assert not [p for p in (folder / "report").rglob(".*")]  # no temporary file left
    out = cli("report", folder, "--out", "/proc/auvcosim-report")
    assert out.returncode == 2 and "cannot write the report there" in _one_line(out)
    locked = tmp_path / "ro"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as a user that writes anywhere (root)")
        out = cli("report", folder, "--out", locked / "r")
        assert out.returncode == 2 and "cannot write the report there" in _one_line(out)
    finally:
        locked.chmod(0o700)


@pytest.mark.parametrize("kind", ["latin-1", "nested", "zero-device", "huge"])
def test_a_spec_file_that_cannot_be_a_spec_is_one_line(tmp_path, kind):
    path = tmp_path / "spec.toml"
    if kind == "latin-1":
        path.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
        want = "spec file: is not UTF-8 text"
    elif kind == "nested":
        path.write_text("x = " + "[" * 100000 + "]" * 100000 + "\n")
        want = "nested too deeply"
    elif kind == "zero-device":
        path.symlink_to("/dev/zero")
        want = "spec file: is not a regular file"
    else:
        path.write_text("# " + "x" * (2 << 20) + "\n")
        want = "a spec is at most 1048576 bytes"
    out = cli("run", path, "--out", tmp_path / "out")
    assert out.returncode == 2 and want in out.stderr and "Traceback" not in out.stderr
    assert not (tmp_path / "out").exists()


INTERRUPTIBLE = """
name = "i"
[system]
path = "{ssp}"
parameter_set = "C-asmc-robust-bl"
[run]
stop_time = 2.0
[design]
method = "lhs"
samples = 60
seed = 3
[parameters."plant.c3"]
distribution = "uniform"
low = 0.7
high = 1.3
relative = true
[metrics]
error = ["plant.psi", "controller.psi_d"]
"""

DRIVE = (
    "import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "  # as in a terminal
    "sys.argv = ['auvcosim', 'campaign', 'run', {spec!r}, '--out', {out!r}, '--workers', '1']; "
    "from auvcosim.cli import entry; entry()"
)


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
def test_ctrl_c_and_sigterm_stop_with_one_line_and_keep_the_finished_runs(write_spec, tmp_path, how):
    import signal
    import time

    spec, out = write_spec(INTERRUPTIBLE), tmp_path / "out"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        [sys.executable, "-c", DRIVE.format(spec=str(spec), out=str(out))],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        start_new_session=True,
    )
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline and proc.poll() is None:
        journals = list((out / "results").glob("_journal-*.jsonl")) if (out / "results").exists() else []
        if any(j.read_text().count("\n") >= 2 for j in journals):
            break
        time.sleep(0.1)
    if how == "ctrl-c":
        os.killpg(proc.pid, signal.SIGINT)  # a terminal sends Ctrl-C to the whole foreground group
    else:
        os.kill(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == (130 if how == "ctrl-c" else 143), err
    assert err.strip().splitlines() == [
        f"auvcosim: interrupted; the finished runs are in {out}; the same command resumes"
    ]
    from auvcosim.campaign import read_results

    assert 2 <= len(read_results(out)) < 60


def test_the_python_example_of_the_docs_runs_as_a_script(write_spec, tmp_path):
    docs = (ROOT / "docs" / "campaigns.md").read_text("utf-8").splitlines()
    at = next(i for i, line in enumerate(docs) if "as a script" in line)
    at = next(i for i in range(at, len(docs)) if docs[i].startswith("    "))
    block = []
    for line in docs[at:]:
        if line.strip() and not line.startswith("    "):
            break
        block.append(line[4:])
    code = "\n".join(block)
    assert 'if __name__ == "__main__":' in code
    spec = write_spec(GRID.replace("points = 3", "points = 2").replace("[0.0, 0.02, 0.5]", "[0.0, 0.5]"))
    code = code.replace("campaigns/quick-check.toml", str(spec)).replace("out/quick", str(tmp_path / "quick"))
    script = tmp_path / "example.py"
    script.write_text(code.replace("workers=2", "workers=1"), "utf-8")
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "quick" / "report" / "report.md").exists()


def test_an_unreachable_scheduler_is_one_line_and_makes_no_folder(write_spec, tmp_path, monkeypatch):
    import socket

    monkeypatch.setenv("DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT", "3s")  # Dask's 30 s, tried for 3 s

    with socket.socket() as s:  # a port where nothing listens
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = cli("run", write_spec(GRID), "--out", tmp_path / "out", "--scheduler", f"tcp://127.0.0.1:{port}")
    assert out.returncode == 1 and f"cannot reach the Dask scheduler at tcp://127.0.0.1:{port}" in _one_line(out)
    assert not (tmp_path / "out").exists()


def test_a_script_without_its_main_guard_is_told_so_and_leaves_no_folder(write_spec, tmp_path):
    spec = write_spec(GRID.replace("points = 3", "points = 2").replace("[0.0, 0.02, 0.5]", "[0.0, 0.5]"))
    script = tmp_path / "unguarded.py"
    script.write_text(
        "from auvcosim.campaign import run_campaign\n"
        "from auvcosim.campaign.engine import ClusterError\n"
        "try:\n"
        f"    run_campaign({str(spec)!r}, {str(tmp_path / 'out')!r}, workers=1)\n"
        "except ClusterError as exc:\n"
        "    print('refused:', exc)\n",
        "utf-8",
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=600)
    assert "calls run_campaign at the top level of the script" in out.stdout, out.stdout + out.stderr
    assert 'if __name__ == "__main__":' in out.stdout
    assert not (tmp_path / "out").exists()
