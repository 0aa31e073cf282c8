"""SIGINT and SIGTERM at random moments of ``auvcosim run``, and a time limit reached by a healthy run.

A signal is taken by the master between FMU calls, so it must always end the run as an
interruption (``interrupted (SIGINT|SIGTERM)``, exit 130 / 143, sidecar outcome ``interrupted``,
partial results kept), never as a failure of the FMU that happened to be running; a time limit
reached while healthy FMUs step must say so without naming a component. The system is the
Section 5 heading system, whose pythonfmu FMUs turn any exception raised inside their code into
fmi2Fatal.
"""

import json
import os
import pickle
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent

SEED = 20_261_224
PER_SIGNAL = 50  # runs per signal
PARALLEL = 4  # children at a time
# [s] the signal comes this long after the run started (uniform, seeded). A macro step takes tens of us,
# so any such range lands the signals uniformly over a step's calls (inside an FMU, between calls, in the
# results writer); the wall time of the 100 runs, not what they probe, grows with the range's end.
DELAY = (0.1, 0.6)
STOP_TIME = 2000.0  # [s] simulated: far longer than any run lasts here (about 14 us of CPU per 1 ms step)


def env_with_tmp(tmp: Path) -> dict:
    tmp.mkdir(parents=True, exist_ok=True)
    path = os.pathsep.join([str(ROOT / "src"), os.environ.get("PYTHONPATH", "")])
    return dict(os.environ, TMPDIR=str(tmp), PYTHONPATH=path)


def default_signals() -> None:
    # a background job of a non-interactive shell starts with SIGINT ignored, and children inherit
    # that; Ctrl-C in a terminal reaches a process whose SIGINT is not ignored
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def start_run(ssp: Path, folder: Path, *extra: str) -> subprocess.Popen:
    out = folder / "out"
    out.mkdir(parents=True)
    cmd = [sys.executable, "-m", "auvcosim.cli", "run", str(ssp), "--output", str(out / "run.csv"), *extra]
    return subprocess.Popen(
        cmd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env_with_tmp(folder / "tmp"),
        preexec_fn=default_signals,
    )


def run_started(out: Path) -> bool:
    """The results file is being written: the run's observers have started."""
    return any(p.name.startswith(".run.csv.") and p.name.endswith(".partial") for p in out.iterdir())


class Job:
    def __init__(self, index: int, signum: int, delay: float, folder: Path):
        self.index, self.signum, self.delay, self.folder = index, signum, delay, folder
        self.proc: subprocess.Popen | None = None
        self.started_at: float | None = None  # when the run was seen to start
        self.sent_at: float | None = None
        self.err = ""

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


def problems_of(job: Job) -> list[str]:
    """Everything that is wrong with the outcome of one interrupted run."""
    assert job.proc is not None
    name, err, out = job.name, job.err, job.folder / "out"
    found = []
    if job.proc.returncode != 128 + job.signum:
        found.append(f"exit status {job.proc.returncode}, not {128 + job.signum}")
    if f"auvcosim: error: interrupted ({name}); partial results in" not in err:
        found.append("no 'interrupted (...); partial results in' message")
    for word in ("Traceback", "fmi2Fatal", "returned", "component '"):
        if word in err:
            found.append(f"stderr says {word!r}")
    files = sorted(p.name for p in out.iterdir())
    if files != ["run.partial.csv", "run.partial.json"]:
        found.append(f"output files {files}")
        return found
    side = json.loads((out / "run.partial.json").read_text())
    if side.get("outcome") != "interrupted" or f"interrupted ({name})" not in str(side.get("reason")):
        found.append(f"sidecar outcome {side.get('outcome')!r}, reason {side.get('reason')!r}")
    if side.get("component") is not None:
        found.append(f"sidecar blames component {side.get('component')!r}")
    lines = (out / "run.partial.csv").read_text().splitlines()
    if not lines or not lines[0].startswith("time,") or len(lines) != 1 + side.get("rows", -1):
        found.append(f"partial CSV has {len(lines)} lines for {side.get('rows')} rows")
    left = [p.name for p in (job.folder / "tmp").iterdir() if p.name.startswith("auvcosim-")]
    if left:
        found.append(f"temporary folders left: {left}")
    return found


def test_each_signal_at_random_moments_ends_the_run_as_an_interruption(heading_ssp, tmp_path):
    rng = random.Random(SEED)
    jobs = [
        Job(i, signum, rng.uniform(*DELAY), tmp_path / f"run{i:03d}")
        for i, signum in enumerate([signal.SIGINT] * PER_SIGNAL + [signal.SIGTERM] * PER_SIGNAL)
    ]
    rng.shuffle(jobs)
    waiting, active, done = list(jobs), [], []
    deadline = time.monotonic() + 600
    while (waiting or active) and time.monotonic() < deadline:
        while waiting and len(active) < PARALLEL:
            job = waiting.pop(0)
            job.proc = start_run(heading_ssp, job.folder, "--stop-time", str(STOP_TIME))
            active.append(job)
        now = time.monotonic()
        for job in list(active):
            assert job.proc is not None
            if job.sent_at is None:
                if job.proc.poll() is not None:  # ended before its signal: a failure of its own
                    job.sent_at = now
                elif job.started_at is None:
                    if run_started(job.folder / "out"):
                        job.started_at = now
                elif now >= job.started_at + job.delay:
                    job.proc.send_signal(job.signum)
                    job.sent_at = now
            if job.sent_at is not None:
                try:
                    _, job.err = job.proc.communicate(timeout=0.001 if job.proc.poll() is None else 30)
                except subprocess.TimeoutExpired:
                    if now - job.sent_at > 60:
                        job.proc.kill()
                    continue
                active.remove(job)
                done.append(job)
        time.sleep(0.005)
    for job in active + waiting:
        if job.proc is not None:
            job.proc.kill()
    assert not active and not waiting, "the runs did not all end within 600 s"
    assert len(done) == 2 * PER_SIGNAL
    failures = {f"run {job.index} ({job.name} {job.delay:.2f} s after the start)": problems_of(job) for job in done}
    failures = {k: v for k, v in failures.items() if v}
    assert not failures, json.dumps(failures, indent=1) + "\n" + next(j.err for j in done if problems_of(j))
    assert sorted(j.signum for j in done) == sorted([signal.SIGINT] * PER_SIGNAL + [signal.SIGTERM] * PER_SIGNAL)


def test_a_time_limit_reached_by_a_healthy_run_names_no_component(heading_ssp, tmp_path):
    proc = start_run(heading_ssp, tmp_path, "--stop-time", str(STOP_TIME), "--timeout", "1")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 124, err
    line = [x for x in err.splitlines() if x.startswith("auvcosim: error:")]
    assert len(line) == 1 and "Traceback" not in err, err
    assert line[0].startswith("auvcosim: error: the time limit of 1 s was reached at t="), err
    assert "component" not in line[0] and "had not returned" not in line[0], err
    t = float(line[0].split("t=")[1].split(" s")[0])
    assert 0.0 <= t < STOP_TIME
    side = json.loads((tmp_path / "out" / "run.partial.json").read_text())
    assert side["outcome"] == "timeout" and side["component"] is None
    assert f"the time limit of 1 s was reached at t={line[0].split('t=')[1].split(' s')[0]} s" in side["reason"]
    rows = (tmp_path / "out" / "run.partial.csv").read_text().splitlines()
    assert len(rows) == 1 + side["rows"]
    if side["rows"]:
        assert float(rows[-1].split(",")[0]) <= t  # the rows end where the run stopped


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_in_the_api_raises_interrupted_after_the_observers_finish(fixture_fmus, tmp_path, signum):
    """In a program: the signal, sent from an observer (so at a known moment), is taken at the next
    macro step; the run raises Interrupted (Terminated for SIGTERM) and every observer is finished."""
    sys.path.insert(0, str(HERE))
    from master_support import chain_system

    from auvcosim.master import Interrupted, Observer, Simulator, Terminated

    class SendAt(Observer):
        interval = 1

        def __init__(self):
            self.variables, self.outcome, self.k = ("int.x",), None, []

        def rows(self, k, t, values):
            self.k += list(k)
            if self.k[-1] >= 10 and not sent:
                sent.append(True)
                os.kill(os.getpid(), signum)

        def finish(self, outcome):
            self.outcome = outcome

    sent: list[bool] = []
    ssp = chain_system(tmp_path / "chain", fixture_fmus, stop=100.0, ssp=True)
    ob = SendAt()
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGINT, signal.default_int_handler)  # Python's defaults, which the master replaces
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        with Simulator(ssp) as sim:
            with pytest.raises(Interrupted) as info:
                # chunks of one row, so that the observer sees row 10 while the run goes
                from auvcosim.master import capture

                old, capture.CHUNK_ROWS = capture.CHUNK_ROWS, 1
                try:
                    sim.run(record=["int.x"], observers=[ob])
                finally:
                    capture.CHUNK_ROWS = old
            assert info.value.signum == signum
            again = pickle.loads(pickle.dumps(info.value))  # as a worker process would send it back
            assert type(again) is type(info.value) and again.signum == signum
            assert isinstance(info.value, Terminated) == (signum == signal.SIGTERM)
            assert ob.outcome.status == "interrupted" and ob.outcome.component is None
            assert f"interrupted ({signal.Signals(signum).name})" in ob.outcome.reason
            assert ob.k[-1] == 10 and ob.outcome.steps == 11  # taken before step 11's calls
            assert sim.usable  # no FMU was hurt: the next run completes
            assert len(sim.run(stop_time=1.0, record=["int.x"])) == 11
        # the handlers are Python's again after the run
        assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
        assert signal.getsignal(signal.SIGINT) == signal.default_int_handler
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def test_a_second_signal_ends_a_run_whose_fmu_never_returns(fixture_fmus, tmp_path):
    """A pythonfmu FMU looping for ever in doStep: the first SIGINT cannot be taken (no call
    returns), the second interrupts at once, inside the FMU; the run is still an interruption."""
    sys.path.insert(0, str(HERE))
    from master_support import FAULTY, RAMP, write_system

    comps = [
        dict(name="src", fmu="mfx_ramp", connectors=RAMP),
        dict(name="pump", fmu="mfx_faulty", connectors=FAULTY, bindings=[("base", {"fail_at": 0.5, "mode": 2})]),
    ]
    ssp = write_system(tmp_path / "sys", fixture_fmus, comps, [("src.y", "pump.u")], stop=100.0, ssp=True)
    proc = start_run(ssp, tmp_path)
    out = tmp_path / "out"
    end = time.monotonic() + 60
    while not run_started(out) and time.monotonic() < end and proc.poll() is None:
        time.sleep(0.01)
    time.sleep(1.0)  # the pump spins from t = 0.5 s, after 5 steps
    proc.send_signal(signal.SIGINT)
    time.sleep(1.0)
    assert proc.poll() is None  # the first signal waits for a call to return
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "auvcosim: error: interrupted (SIGINT); partial results in" in err and "Traceback" not in err
    side = json.loads((out / "run.partial.json").read_text())
    assert side["outcome"] == "interrupted" and side["component"] is None
    assert side["rows"] == 6  # t = 0 .. 0.5 s


@pytest.fixture
def python_handlers():
    """Python's own handlers while the test runs (the master installs over those only)."""
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    signal.signal(signal.SIGINT, signal.default_int_handler)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    yield
    for sig, handler in previous.items():
        signal.signal(sig, handler)


def test_taking_signals_records_passes_on_and_raises_what_was_not_taken(python_handlers):
    from auvcosim.master.signals import Interrupted, StopFlag, Terminated, taking_signals

    # a signal during a block is only recorded; not taken by the end of the block, it is raised there
    with pytest.raises(Terminated) as info:
        with taking_signals():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.01)  # the handler has run: nothing was raised
            recorded = True
    assert recorded and info.value.signum == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL

    # one that came before an inner block (a run) is passed on to its flag, and taking it ends it
    flag = StopFlag()
    with taking_signals():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)
        with pytest.raises(Interrupted) as inner:
            with taking_signals(flag):
                assert flag.signum == signal.SIGINT
                flag.take()
        assert type(inner.value) is Interrupted and inner.value.signum == signal.SIGINT
    # taken: the outer block ends without raising it again
    assert signal.getsignal(signal.SIGINT) == signal.default_int_handler


def test_taking_signals_leaves_a_program_s_own_handler_alone(python_handlers):
    from auvcosim.master.signals import StopFlag, taking_signals

    seen = []
    signal.signal(signal.SIGTERM, lambda signum, frame: seen.append(signum))
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    flag = StopFlag()
    with taking_signals(flag):
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)
    assert seen == [signal.SIGTERM] and flag.signum is None
    assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
