"""Gauss-Seidel with cycles of direct feedthrough: broken at a back edge, one step of delay, said so.

The native pair has outputs without declared dependencies (as the OSP crane demo's FMUs), so
FMI 2.0 makes every output depend on every input and the two components form a cycle.
"""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from master_support import GAIN, RAMP, write_system
from native_support import build_native_fmu
from numpy.testing import assert_array_equal

from auvcosim.master import InvalidSystemError, Simulator, simulate

ROOT = Path(__file__).resolve().parents[2]
NATIVE = [("u", "input", "Real"), ("u2", "input", "Real"), ("y", "output", "Real")]
KA, KB, SLOPE, H = 1.0, 0.5, 1.0, 0.1


@pytest.fixture(scope="module")
def undeclared(tmp_path_factory):
    """The native FMU without declared output dependencies."""
    return build_native_fmu(tmp_path_factory.mktemp("native"), "NativeUndeclared", declare_dependencies=False)


@pytest.fixture(scope="module")
def pair(fixture_fmus, undeclared, tmp_path_factory):
    """src (ramp r = t) -> A.u2;  A.y -> B.u;  B.y -> A.u.  A: y = KA*u + u2;  B: y = KB*u."""
    folder = tmp_path_factory.mktemp("pair")
    fmus = dict(fixture_fmus, native=undeclared)
    return write_system(
        folder / "sys",
        fmus,
        [
            dict(name="src", fmu="mfx_ramp", connectors=RAMP, bindings=[("base", {"slope": SLOPE})]),
            dict(name="A", fmu="native", connectors=NATIVE, bindings=[("base", {"k": KA})]),
            dict(name="B", fmu="native", connectors=NATIVE[:1] + NATIVE[2:], bindings=[("base", {"k": KB})]),
        ],
        [("src.y", "A.u2"), ("A.y", "B.u"), ("B.y", "A.u")],
        ssp=True,
    )


def test_the_cycle_is_broken_at_the_back_edge_with_known_answers(pair):
    r = simulate(pair, record=["A.u", "A.y", "B.y"])
    assert r.meta["delayed"] == ["B.y -> A.u"]
    assert any("connection 'B.y -> A.u': delayed by one step" in w for w in r.meta["warnings"])
    # A.u(t_k) = B.y(t_{k-1}) (at t0: B.y after initialization, 0); the rest without delay
    t = np.arange(11) * H
    z_prev, au, ay, by = 0.0, [], [], []
    for tk in t:
        au.append(z_prev)
        ay.append(KA * z_prev + SLOPE * tk)
        by.append(KB * ay[-1])
        z_prev = by[-1]
    assert_array_equal(r["A.u"], au)
    assert_array_equal(r["A.y"], ay)
    assert_array_equal(r["B.y"], by)


def test_strict_refuses_with_a_summary_and_details_on_request(pair):
    with pytest.raises(InvalidSystemError) as info:
        simulate(pair, strict=True)
    (problem,) = [p for p in info.value.problems if "algebraic loop" in p]
    assert problem.startswith("algebraic loop: components 'A', 'B' form a cycle of direct feedthrough through 2")
    assert "declare no dependencies" in problem and len(problem) < 500
    assert "'A.y -> B.u'" in info.value.details[0] and "'A.y' on 'A.u'" in info.value.details[0]


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    cmd = [sys.executable, "-m", "auvcosim.cli", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)


def test_cli_warns_about_the_delay_and_strict_refuses(pair):
    ok = _cli("run", pair, "--record", "B.y")
    assert ok.returncode == 0, ok.stderr
    assert "auvcosim: warning: connection 'B.y -> A.u': delayed by one step" in ok.stderr
    strict = _cli("run", pair, "--strict")
    assert strict.returncode == 2 and "algebraic loop: components 'A', 'B'" in strict.stderr
    assert "'A.y' on 'A.u'" not in strict.stderr  # the pairs only with --verbose
    verbose = _cli("run", pair, "--strict", "--verbose")
    assert verbose.returncode == 2 and "details:" in verbose.stderr and "'A.y' on 'A.u'" in verbose.stderr


def test_a_connection_into_assumed_feedthrough_is_preferred_to_a_declared_one(fixture_fmus, undeclared, tmp_path):
    fmus = dict(fixture_fmus, native=undeclared)
    # gain declares y(u) and comes first; the native FMU declares nothing
    folder = write_system(
        tmp_path / "mixed",
        fmus,
        [
            dict(name="gain", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": 0.5})]),
            dict(name="nat", fmu="native", connectors=NATIVE[:1] + NATIVE[2:], bindings=[("base", {"k": 1.0})]),
        ],
        [("gain.y", "nat.u"), ("nat.y", "gain.u")],
    )
    # the back edge would be nat.y -> gain.u, but gain's feedthrough is declared: delay the other
    assert simulate(folder).meta["delayed"] == ["gain.y -> nat.u"]


@pytest.mark.parametrize("system", ["heading.ssp", "climb.ssp"])
def test_our_systems_need_no_delay_and_are_unchanged(ssp_dir, system):
    with Simulator(ssp_dir / system) as sim:
        default = sim.run(stop_time=1.0, output_interval=0.01)
        strict = sim.run(stop_time=1.0, output_interval=0.01, strict=True)  # the schedule of before
    assert default.meta["delayed"] == [] and not [w for w in default.meta["warnings"] if "delayed" in w]
    assert default.names == strict.names
    for name in default.names:
        assert_array_equal(default[name], strict[name], err_msg=name)


def test_the_greedy_fallback_breaks_every_cycle(fixture_fmus, tmp_path, monkeypatch):
    from auvcosim.master import plan as plan_module

    comps = [dict(name=n, fmu="mfx_gain", connectors=GAIN) for n in ("a", "b", "c")]
    folder = write_system(tmp_path / "ring", fixture_fmus, comps, [("a.y", "b.u"), ("b.y", "c.u"), ("c.y", "a.u")])
    exact = simulate(folder, record=["c.y"]).meta["delayed"]
    monkeypatch.setattr(plan_module, "MAX_SUBSET_CHECKS", 0)
    r = simulate(folder, record=["c.y"])
    assert exact == r.meta["delayed"] == ["c.y -> a.u"]  # the one back edge of the ring
