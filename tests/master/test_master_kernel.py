"""The compiled kernel against the Python loop on the same native systems: bit for bit, column by column.

The shipped native systems (heading: 26 parameter sets, climb: 8; Gauss-Seidel and Jacobi), a native
chain with linear transformations, multi-rate and a shortened last step, the observers' rows and
chunks (the campaigns' Metrics observer, a CSV), progress, FMI statuses other than fmi2OK (warning,
discard, error, fatal: the same message and partial result), the time limit and the fall-back to
the Python loop. The heading sets run the first 50 s (50 001 steps, a dozen chunks of rows), the
default set its whole horizon; AUVCOSIM_KERNEL_FULL=1 runs every set over the whole horizon.
"""

import json
import math
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from master_support import write_system
from native_support import build_native_fmi3, build_native_fmu

from auvcosim.master import Metrics, Observer, SimulationError, SimulationTimeout, Simulator, kernel, simulate
from auvcosim.master.signals import Interrupted

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "native"))

HEADING_DEFAULT = "C-asmc-do-aw-robust-bl"
HEADING_STOP = None if os.environ.get("AUVCOSIM_KERNEL_FULL") == "1" else 50.0


@pytest.fixture(scope="module")
def native_ssp(native_dir):
    """The native FMI 2.0 systems (heading.ssp, climb.ssp) built from the pythonfmu FMUs of this test run
    (the session's native build, conftest.py; read only)."""
    return native_dir / "native" / "ssp"


def _outcome(sim, parameter_set, **kw):
    """(result, None) or (partial result, (message, component, time, status, log)) of one run."""
    try:
        return sim.run(parameter_set, **kw), None
    except SimulationError as exc:
        assert exc.result is not None
        return exc.result, (str(exc), exc.component, exc.time, exc.status, exc.fmu_log)


def assert_same(a, b, what):
    """Every column bit for bit, and the metadata but which loop ran and the timing."""
    assert a.names == b.names, what
    assert len(a) == len(b), f"{what}: {len(a)} rows against {len(b)}"
    for name in ("time", *a.names):
        x, y = np.asarray(a.data[name]), np.asarray(b.data[name])
        if x.tobytes() != y.tobytes():
            i = next(j for j in range(len(x)) if x[j : j + 1].tobytes() != y[j : j + 1].tobytes())
            raise AssertionError(f"{what}: column {name} differs first at row {i}: {x[i]!r} against {y[i]!r}")
    skip = ("timing", "loop")
    assert {k: v for k, v in a.meta.items() if k not in skip} == {k: v for k, v in b.meta.items() if k not in skip}
    assert a.fmu_log == b.fmu_log, what


def compare_sets(path, sets, algorithm, stop_time):
    with Simulator(path) as fast, Simulator(path, kernel=False) as slow:
        for name in sets:
            a, stop_a = _outcome(fast, name, algorithm=algorithm, stop_time=stop_time)
            b, stop_b = _outcome(slow, name, algorithm=algorithm, stop_time=stop_time)
            assert a.meta["loop"] == "kernel" and b.meta["loop"] == "python"
            assert stop_a == stop_b, f"{name} ({algorithm}): kernel {stop_a}, Python loop {stop_b}"
            assert_same(a, b, f"{path.name} / {name} ({algorithm})")
            assert len(a) > 1


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_heading_every_parameter_set(native_ssp, algorithm):
    path = native_ssp / "heading.ssp"
    with Simulator(path) as sim:
        sets = list(sim.system.parameter_sets)
    assert len(sets) == 26
    compare_sets(path, sets, algorithm, HEADING_STOP)


def test_heading_whole_horizon(native_ssp):
    compare_sets(native_ssp / "heading.ssp", [HEADING_DEFAULT], "gauss-seidel", None)


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_climb_every_parameter_set_whole_horizon(native_ssp, algorithm):
    """Five FMUs, three of them at a tenth of the plant's rate (decimation 100)."""
    path = native_ssp / "climb.ssp"
    with Simulator(path) as sim:
        sets = list(sim.system.parameter_sets)
    assert len(sets) == 10
    compare_sets(path, sets, algorithm, None)


# ------------------------------------------------------------------------------------------ a native chain

NATIVE_CONNECTORS = [
    ("u", "input", "Real"),
    ("u2", "input", "Real"),
    ("y", "output", "Real"),
    ("x", "output", "Real"),
    ("steps", "output", "Integer"),
]


@pytest.fixture(scope="module")
def gain_fmu(tmp_path_factory):
    return {"native": build_native_fmu(tmp_path_factory.mktemp("kernel_gain") / "fmus")}


def native_chain(folder, fmus, a=None, b=None, stop=1.0, step=0.01, hint_b=0.03):
    """a -> b through a linear transformation, b's state back into a (scaled); b at a third of the rate,
    100 steps (not a multiple of 3: b's last step is shortened)."""
    return write_system(
        folder,
        fmus,
        [
            dict(
                name="a", fmu="native", connectors=NATIVE_CONNECTORS, bindings=[("base", dict({"k": 2.0}, **(a or {})))]
            ),
            dict(
                name="b",
                fmu="native",
                connectors=NATIVE_CONNECTORS,
                hint=hint_b,
                bindings=[("base", dict({"k": -0.5, "x0": 1.0}, **(b or {})))],
            ),
        ],
        [("a.y", "b.u", {"factor": 1.7, "offset": 0.3}), ("b.x", "a.u2", {"factor": -0.3})],
        stop=stop,
        step=step,
        ssp=True,
    )


def both(path, **kw):
    """(kernel outcome, Python loop outcome), each (result, None or how the run stopped)."""
    with Simulator(path) as fast:
        a = _outcome(fast, None, **kw)
    with Simulator(path, kernel=False) as slow:
        b = _outcome(slow, None, **kw)
    return a, b


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("interval", [None, 0.03, 0.07])
def test_chain_with_transformations_and_multirate(gain_fmu, tmp_path, algorithm, interval):
    path = native_chain(tmp_path / "sys", gain_fmu)
    (a, stop_a), (b, stop_b) = both(path, algorithm=algorithm, output_interval=interval)
    assert stop_a is None and stop_b is None
    assert a.meta["loop"] == "kernel" and a.meta["decimation"] == {"a": 1, "b": 3}
    assert_same(a, b, f"chain ({algorithm}, every {interval})")
    if interval is None:
        assert a["b.steps"][-1] == 34  # 33 steps of 3h and the shortened last one


@pytest.fixture(scope="module")
def mixed_versions(gain_fmu, tmp_path_factory):
    """Native FMI 3.0 a, b and native FMI 2.0 c: a.y (array) -> b.v whole, a.y[2] -> c.u scaled,
    c.x -> a.u, b.s -> c.u2; b at half the rate."""
    folder = tmp_path_factory.mktemp("kernel_fmi3")
    fmus = dict(gain_fmu, fmi3=build_native_fmi3(folder / "fmus"))
    three = [("u", "input", "Real"), ("y", "output", "Real"), ("y[2]", "output", "Real"), ("z", "output", "Real")]
    three += [("v", "input", "Real"), ("s", "output", "Real"), ("n", "output", "Integer")]
    return write_system(
        folder / "sys",
        fmus,
        [
            dict(name="a", fmu="fmi3", connectors=three, bindings=[("base", {"k": 1.5})]),
            dict(name="b", fmu="fmi3", connectors=three, hint=0.02),
            dict(name="c", fmu="native", connectors=NATIVE_CONNECTORS, bindings=[("base", {"k": 0.25, "x0": 1.0})]),
        ],
        [("a.y", "b.v"), ("a.y[2]", "c.u", {"factor": 0.5}), ("c.x", "a.u"), ("b.s", "c.u2")],
        stop=1.0,
        step=0.01,
        ssp=True,
    )


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_native_fmi3_and_fmi2_components_together(mixed_versions, algorithm):
    (a, stop_a), (b, stop_b) = both(mixed_versions, algorithm=algorithm)
    assert stop_a is None and stop_b is None
    assert a.meta["loop"] == "kernel" and b.meta["loop"] == "python"
    assert a.meta["decimation"] == {"a": 1, "b": 2, "c": 1}
    assert_same(a, b, f"FMI 3.0 and 2.0 ({algorithm})")
    assert a["b.n"][-1] == 50 and np.ptp(a["a.y[2]"]) > 0


class Chunks(Observer):
    """Every chunk of rows as handed over (steps, times, values) and the outcome."""

    def __init__(self, variables, interval=None):
        self.variables = tuple(variables)
        self.interval = interval
        self.chunks = []
        self.outcome = None

    def rows(self, k, t, values):
        self.chunks.append((k.copy(), t.copy(), {n: v.copy() for n, v in values.items()}))

    def finish(self, outcome):
        self.outcome = outcome


def metrics():
    """The Metrics observer of campaigns/heading-robustness.toml."""
    return Metrics(
        ("plant.psi", "controller.psi_d"),
        settle_time=30.0,
        actuator="actuator.delta_r",
        actuator_limit=0.20943951023931956,
        final=("plant.psi", "controller.b_hat", "controller.rho_hat"),
        grid=0.01,
    )


def test_observers_get_the_same_rows_in_the_same_chunks(native_ssp, tmp_path):
    """The campaigns' Metrics observer (every step), a CSV every 10 steps and a raw chunk observer
    every 7 steps get exactly what they get from the Python loop, in the same chunks."""
    path = native_ssp / "heading.ssp"
    seen = {}
    for use_kernel in (True, False):
        m, raw = metrics(), Chunks(("plant.psi", "actuator.delta_r"), interval=7)
        progress = []
        with Simulator(path, kernel=use_kernel) as sim:
            r = sim.run(
                HEADING_DEFAULT,
                stop_time=60.0,
                record=["plant.psi", "plant.w"],
                output_interval=0.01,
                output_csv=tmp_path / f"run_{use_kernel}.csv",
                keep=False,
                observers=[m, raw],
                progress=progress.append,
            )
        assert r.meta["loop"] == ("kernel" if use_kernel else "python")
        seen[use_kernel] = (m.values, raw, progress, (tmp_path / f"run_{use_kernel}.csv").read_bytes())
    (ma, ra, pa, ca), (mb, rb, pb, cb) = seen[True], seen[False]
    assert ma.keys() == mb.keys()
    for key in ma:
        x, y = ma[key], mb[key]
        same = (x == y) or (isinstance(x, float) and math.isnan(x) and math.isnan(y))
        assert same, f"Metrics {key}: kernel {x!r}, Python loop {y!r}"
    assert len(ra.chunks) == len(rb.chunks) > 1
    for (ka, ta, va), (kb, tb, vb) in zip(ra.chunks, rb.chunks):
        assert ka.tobytes() == kb.tobytes() and ta.tobytes() == tb.tobytes()
        assert all(va[n].tobytes() == vb[n].tobytes() for n in va)
    assert ra.outcome.status == rb.outcome.status == "complete"
    assert pa == pb and len(pa) > 50
    assert ca == cb


# ------------------------------------------------------------------------------------------ FMI statuses


@pytest.mark.parametrize("status, name", [(2, "fmi2Discard"), (3, "fmi2Error"), (4, "fmi2Fatal")])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_failing_fmu_is_reported_as_by_the_python_loop(gain_fmu, tmp_path, status, name, algorithm):
    path = native_chain(tmp_path / "sys", gain_fmu, b={"fail_at": 0.45, "fail_status": status})
    (a, stop_a), (b, stop_b) = both(path, algorithm=algorithm)
    assert stop_a is not None
    message, component, time, st, log = stop_a
    assert component == "b" and st == name and time == pytest.approx(0.45)
    assert f"component 'b': fmi2DoStep returned {name} at t=0.45 s" in message
    assert "failing as asked" in message
    assert stop_a == stop_b
    assert_same(a, b, f"failing with {name} ({algorithm})")
    assert a.meta["partial"] and a.meta["steps"] == 45


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_a_failing_get_is_reported_as_by_the_python_loop(gain_fmu, tmp_path, algorithm):
    """A get call in the middle of a phase: the same function, time, partial rows and log."""
    path = native_chain(tmp_path / "sys", gain_fmu, b={"get_fail_at": 0.5})
    (a, stop_a), (b, stop_b) = both(path, algorithm=algorithm)
    assert stop_a is not None and stop_a == stop_b
    assert "component 'b': fmi2GetReal returned fmi2Error" in stop_a[0] and "get_fail_at" in stop_a[0]
    assert_same(a, b, f"a failing get ({algorithm})")


def test_a_warning_lets_the_run_go_on(gain_fmu, tmp_path):
    path = native_chain(tmp_path / "sys", gain_fmu, a={"warn_at": 0.5})
    (a, stop_a), (b, stop_b) = both(path)
    assert stop_a is None and stop_b is None
    assert_same(a, b, "warnings")
    assert len(a) == 101 and sum("a warning as asked" in line for line in a.fmu_log["a"]) == 50


def test_a_failed_fmu_is_reset_and_the_next_run_is_the_python_loops(gain_fmu, tmp_path):
    path = native_chain(tmp_path / "sys", gain_fmu, b={"fail_at": 0.45})
    runs = {}
    for use_kernel in (True, False):
        with Simulator(path, kernel=use_kernel) as sim:
            first = _outcome(sim, None)
            second = _outcome(sim, None, parameters={"b.fail_at": 1e300})
        runs[use_kernel] = (first, second)
    assert runs[True][0][1] == runs[False][0][1] is not None
    assert runs[True][1][1] is None and runs[False][1][1] is None
    assert_same(runs[True][1][0], runs[False][1][0], "after a failed run")


# ------------------------------------------------------------------------------------------ stopping


def test_the_time_limit_is_taken_between_chunks(gain_fmu, tmp_path):
    path = native_chain(tmp_path / "sys", gain_fmu, a={"sleep_ms": 1}, stop=100.0)
    with pytest.raises(SimulationTimeout) as info:
        simulate(path, timeout=0.5)
    err = info.value
    assert err.component is None and "the time limit of 0.5 s was reached at t=" in str(err)
    r = err.result
    assert r.meta["loop"] == "kernel" and r.meta["status"] == "timeout"
    assert 10 < r.meta["steps"] < 1000
    assert len(r) == r.meta["steps"]  # a row per step done, as on the Python loop
    assert r.time[-1] == pytest.approx(err.time - 0.01)


def test_ctrl_c_is_taken_between_chunks(gain_fmu, tmp_path):
    path = native_chain(tmp_path / "sys", gain_fmu, a={"sleep_ms": 1}, stop=100.0)
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(Interrupted) as info:
            simulate(path)
    finally:
        timer.cancel()
    assert info.value.signum == signal.SIGINT


def test_a_call_hung_in_the_kernel_is_named_and_the_rows_kept(gain_fmu, tmp_path):
    """The watchdog reads the step and call the kernel is at: the same outcome as on the Python loop."""
    path = native_chain(tmp_path / "sys", gain_fmu, a={"hang_at": 0.3}, stop=100.0, step=0.1, hint_b=0.3)
    out = tmp_path / "out"
    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ, TMPDIR=str(tmp_path), PYTHONPATH=str(root / "src"))
    cmd = [sys.executable, "-m", "auvcosim.cli", "run", str(path), "--timeout", "1", "--output", str(out / "run.csv")]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=60)
    assert proc.returncode == 124, proc.stderr
    assert "component 'a': fmi2DoStep had not returned 2 s after the time limit of 1 s (t=0.3 s)" in proc.stderr
    assert "Traceback" not in proc.stderr
    side = json.loads((out / "run.partial.json").read_text())
    assert side["outcome"] == "timeout" and side["component"] == "a"
    lines = (out / "run.partial.csv").read_text().splitlines()
    assert [float(r.split(",")[0]) for r in lines[1:]] == pytest.approx([0.0, 0.1, 0.2, 0.3])


def test_hold_calls_the_kernel_with_the_gil_kept(gain_fmu, tmp_path):
    path = native_chain(tmp_path / "sys", gain_fmu)
    with Simulator(path, call="hold") as held, Simulator(path, kernel=False) as slow:
        a, b = held.run(), slow.run()
    assert a.meta["loop"] == "kernel" and a.meta["calls"]["a"] == "PyDLL (GIL held)"
    a.meta["calls"] = b.meta["calls"]
    assert_same(a, b, "call=hold")


# ------------------------------------------------------------------------------------------ which loop


def test_the_python_loop_runs_where_the_kernel_cannot(gain_fmu, fixture_fmus, tmp_path, monkeypatch):
    path = native_chain(tmp_path / "sys", gain_fmu)
    assert simulate(path).meta["loop"] == "kernel"
    assert simulate(path, kernel=False).meta["loop"] == "python"
    monkeypatch.setenv(kernel.KERNEL_ENV, "0")
    assert simulate(path).meta["loop"] == "python"
    monkeypatch.delenv(kernel.KERNEL_ENV)
    # a pythonfmu component
    mixed = write_system(
        tmp_path / "mixed",
        dict(gain_fmu, ramp=fixture_fmus["mfx_ramp"]),
        [
            dict(name="src", fmu="ramp", connectors=[("y", "output", "Real")]),
            dict(name="a", fmu="native", connectors=NATIVE_CONNECTORS),
        ],
        [("src.y", "a.u")],
        ssp=True,
    )
    r = simulate(mixed)
    assert r.meta["loop"] == "python" and not [w for w in r.meta["warnings"] if "Python loop" in w]


def test_no_compiler_falls_back_with_one_line(gain_fmu, tmp_path, monkeypatch):
    path = native_chain(tmp_path / "sys", gain_fmu)
    reference = simulate(path)
    monkeypatch.setattr(kernel, "compiler", lambda: None)
    monkeypatch.setattr(kernel, "_READY", {})
    monkeypatch.setattr(kernel, "_BUILT", {})
    r = simulate(path)
    assert r.meta["loop"] == "python"
    notes = [w for w in r.meta["warnings"] if "Python loop" in w]
    assert notes == [
        "the steps ran on the Python loop: no C compiler ($CC, cc or gcc on PATH) to build the compiled kernel"
    ]
    r.meta["warnings"].remove(notes[0])
    assert_same(r, reference, "without a compiler")


def test_the_library_is_built_once_into_the_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    monkeypatch.setattr(kernel, "_BUILT", {})
    monkeypatch.setattr(kernel, "_READY", {})
    fn, note = kernel.library()
    assert fn is not None and note is None
    built = sorted((tmp_path / "cache" / "auvcosim").iterdir())
    assert len(built) == 1 and built[0].name.startswith("kernel-") and built[0].suffix == ".so"
    stamp = built[0].stat().st_mtime_ns
    monkeypatch.setattr(kernel, "_BUILT", {})
    monkeypatch.setattr(kernel, "_READY", {})
    assert kernel.library()[0] is not None
    assert built[0].stat().st_mtime_ns == stamp  # loaded, not built again


def test_an_unwritable_cache_builds_in_a_temporary_folder(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker))
    monkeypatch.setattr(kernel, "_BUILT", {})
    monkeypatch.setattr(kernel, "_READY", {})
    fn, note = kernel.library()
    assert fn is not None and note is None
    assert blocker.read_text() == "not a folder"


def test_a_library_whose_structures_differ_is_not_called(monkeypatch):
    monkeypatch.setattr(kernel, "_LAYOUT", 0)
    monkeypatch.setattr(kernel, "_READY", {})
    monkeypatch.setattr(kernel, "_LOADED", {})
    fn, note = kernel.library()
    assert fn is None and "does not match kernel.py (structure sizes differ)" in note
