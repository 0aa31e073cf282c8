"""SIGTERM, killed and aborting processes, hung FMUs: partial results, clean-up, exit status.

Every run here is a child process (``python -m auvcosim.cli`` or a small script), so that a
crash or a hang fails one test instead of the whole test run. Each child gets a private TMPDIR.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from master_support import FAULTY, GAIN, INTEGRATOR, RAMP, write_system
from native_support import build_native_fmu

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def native_fmus(fixture_fmus, tmp_path_factory):
    return dict(fixture_fmus, native=build_native_fmu(tmp_path_factory.mktemp("native") / "fmus"))


def native_chain(folder, fmus, stop=100.0, **gain):
    """ramp (pythonfmu) -> native gain -> integrator (pythonfmu), ``stop`` s at 0.1 s."""
    return write_system(
        folder,
        fmus,
        [
            dict(name="src", fmu="mfx_ramp", connectors=RAMP),
            dict(name="gain", fmu="native", connectors=GAIN, bindings=[("base", dict({"k": 2.0}, **gain))]),
            dict(name="int", fmu="mfx_integrator", connectors=INTEGRATOR),
        ],
        [("src.y", "gain.u"), ("gain.y", "int.u")],
        stop=stop,
        ssp=True,
    )


def env_with_tmp(tmp: Path) -> dict:
    tmp.mkdir(exist_ok=True)
    path = os.pathsep.join([str(ROOT / "src"), str(HERE), os.environ.get("PYTHONPATH", "")])
    return dict(os.environ, TMPDIR=str(tmp), PYTHONPATH=path)


def cli(*args, tmp: Path, wait=True, timeout=120):
    cmd = [sys.executable, "-m", "auvcosim.cli", *map(str, args)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env_with_tmp(tmp))
    if not wait:
        return proc
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


def ours(tmp: Path) -> list[str]:
    return sorted(p.name for p in tmp.iterdir() if p.name.startswith("auvcosim-"))


def wait_for(predicate, limit=60.0):
    end = time.monotonic() + limit
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def writing(folder: Path) -> bool:
    """A results file is being written in ``folder`` (the hidden temporary file exists)."""
    return any(p.name.endswith(".partial") and p.name.startswith(".") for p in folder.iterdir())


def written(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.iterdir() if p.name.endswith(".partial"))


def test_sigterm_is_handled_like_ctrl_c(native_fmus, tmp_path):
    ssp = native_chain(tmp_path / "sys", native_fmus, sleep_ms=10)  # 1000 steps of 10 ms: 10 s
    out_dir, tmp = tmp_path / "out", tmp_path / "tmp"
    out_dir.mkdir()
    proc = cli("run", ssp, "--output", out_dir / "run.csv", tmp=tmp, wait=False)
    assert wait_for(lambda: writing(out_dir)), proc.stderr.read() if proc.poll() is not None else "no file"
    time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "interrupted (SIGTERM)" in err and "Traceback" not in err
    assert "partial results in" in err and "run.partial.csv" in err
    assert sorted(p.name for p in out_dir.iterdir()) == ["run.partial.csv", "run.partial.json"]
    side = json.loads((out_dir / "run.partial.json").read_text())
    assert side["outcome"] == "interrupted" and "interrupted (SIGTERM)" in side["reason"]
    lines = (out_dir / "run.partial.csv").read_text().splitlines()
    assert len(lines) == 1 + side["rows"] and side["rows"] > 2  # some rows made it
    assert ours(tmp) == []


@pytest.mark.parametrize("how", ["sigkill", "abort"])
def test_debris_of_a_dead_process_is_cleaned_by_the_next_run(native_fmus, tmp_path, how):
    extra = {"sleep_ms": 1} if how == "sigkill" else {"abort_at": 500.0}
    ssp = native_chain(tmp_path / "sys", native_fmus, stop=1000.0, **extra)
    out_dir, tmp = tmp_path / "out", tmp_path / "tmp"
    out_dir.mkdir()
    proc = cli("run", ssp, "--output", out_dir / "run.csv", tmp=tmp, wait=False)
    if how == "sigkill":  # once the first chunk of rows (4096) is in the file
        assert wait_for(lambda: writing(out_dir) and written(out_dir) > 40_000)
        proc.kill()
        proc.communicate(timeout=60)
        assert proc.returncode == -signal.SIGKILL
    else:
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == -signal.SIGABRT, err
    pid = proc.pid
    left = ours(tmp)
    assert left and all(name.startswith(f"auvcosim-p{pid}s") for name in left)  # recognisable
    hidden = [p.name for p in out_dir.iterdir()]
    assert len(hidden) == 1 and hidden[0].startswith(f".run.csv.p{pid}s") and hidden[0].endswith(".partial")

    # the next start (another run, into the same folders) removes the folders and renames the file
    ok = native_chain(tmp_path / "ok", native_fmus)
    status, _, err = cli("run", ok, "--stop-time", "0.5", "--output", out_dir / "other.csv", tmp=tmp)
    assert status == 0, err
    assert ours(tmp) == []
    names = sorted(p.name for p in out_dir.iterdir())
    killed = f"run.killed-p{pid}.partial"
    assert names == sorted(["other.csv", "other.json", f"{killed}.csv", f"{killed}.json"])
    rows = (out_dir / f"{killed}.csv").read_text().splitlines()
    side = json.loads((out_dir / f"{killed}.json").read_text())
    assert side["status"] == "partial" and side["outcome"] == "killed" and f"PID {pid}" in side["reason"]
    assert rows[0].startswith("time,") and len(rows) == 1 + side["rows"]
    if how == "sigkill":
        assert side["rows"] >= 4096  # what the dead run handed over is kept


def test_timeout_ends_a_run_hung_in_native_code(native_fmus, tmp_path):
    ssp = native_chain(tmp_path / "sys", native_fmus, hang_at=0.3)
    out_dir, tmp = tmp_path / "out", tmp_path / "tmp"
    start = time.monotonic()
    status, _, err = cli("run", ssp, "--timeout", "1", "--output", out_dir / "run.csv", tmp=tmp)
    elapsed = time.monotonic() - start
    assert status == 124, err
    assert elapsed < 30
    assert "component 'gain': fmi2DoStep had not returned 2 s after the time limit of 1 s (t=0.3 s)" in err
    assert "Traceback" not in err
    side = json.loads((out_dir / "run.partial.json").read_text())
    assert side["outcome"] == "timeout" and side["component"] == "gain" and "component 'gain'" in side["reason"]
    lines = (out_dir / "run.partial.csv").read_text().splitlines()
    assert [float(r.split(",")[0]) for r in lines[1:]] == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert sorted(p.name for p in out_dir.iterdir()) == ["run.partial.csv", "run.partial.json"]
    assert ours(tmp) == []


SCRIPT = textwrap.dedent("""
    import json, sys
    from auvcosim.master import Observer, SimulationTimeout, Simulator

    class Spin(Observer):
        interval = 1
        def rows(self, k, t, values):
            if t[-1] >= 0.5:
                while True:
                    pass

    kind, ssp = sys.argv[1], sys.argv[2]
    report = {}
    with Simulator(ssp) as sim:
        try:
            sim.run(timeout=1.0, observers=[Spin()] if kind == "observer" else [], record=["src.y"])
        except SimulationTimeout as exc:
            report = dict(message=str(exc), component=exc.component, status=exc.status,
                          rows=len(exc.result), outcome=exc.result.meta["status"], usable=sim.usable)
        if kind == "observer":
            report["again"] = len(sim.run(stop_time=0.3, record=["src.y"]))
    print(json.dumps(report))
    sys.stdout.flush()
    import os; os._exit(0)
""")


@pytest.mark.parametrize("kind", ["observer", "pythonfmu"])
def test_timeout_interrupts_python_code(fixture_fmus, tmp_path, kind):
    import json

    comps = [dict(name="src", fmu="mfx_ramp", connectors=RAMP)]
    conns = []
    if kind == "pythonfmu":  # a pythonfmu FMU that spins for ever in doStep from t = 0.5 s
        comps.append(
            dict(name="pump", fmu="mfx_faulty", connectors=FAULTY, bindings=[("base", {"fail_at": 0.5, "mode": 2})])
        )
        conns.append(("src.y", "pump.u"))
    ssp = write_system(tmp_path / "sys", fixture_fmus, comps, conns, stop=100.0, ssp=True)
    (tmp_path / "script.py").write_text(SCRIPT)
    tmp = tmp_path / "tmp"
    proc = subprocess.run(
        [sys.executable, str(tmp_path / "script.py"), kind, str(ssp)],
        capture_output=True,
        text=True,
        env=env_with_tmp(tmp),
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout.splitlines()[-1])
    assert report["status"] == "timeout" and report["outcome"] == "timeout"
    if kind == "observer":
        assert (
            report["component"] is None
            and "observer Spin.rows was still running 2 s after the time limit of 1 s" in report["message"]
        )
        assert report["usable"] and report["again"] == 4  # the instances are fine
    else:
        assert report["component"] == "pump"
        assert (
            "component 'pump': fmi2DoStep had not returned 2 s after the time limit of 1 s (t=0.5 s)"
            in report["message"]
        )
        assert report["rows"] == 6  # t = 0 .. 0.5
        assert not report["usable"]  # pythonfmu turned the interruption into fmi2Fatal
    assert ours(tmp) == []


def test_timeout_must_be_positive(fixture_fmus, tmp_path):
    from auvcosim.master import simulate

    ssp = write_system(tmp_path / "s", fixture_fmus, [dict(name="src", fmu="mfx_ramp", connectors=RAMP)], ssp=True)
    with pytest.raises(ValueError, match=r"timeout = -1 s must be a positive finite number of seconds"):
        simulate(ssp, timeout=-1)
