"""Gauss-Seidel ordered at the level of variables: a component-level cycle that is no algebraic loop runs.

The cross loop: ``src`` (ramp) -> ``guide.u1``; ``guide.y1`` (depends on u1 only) -> ``ctrl`` (gain, feedthrough)
-> ``guide.u2``; ``guide.y2`` (depends on u1 and u2) -> ``int`` (integrator). The components ``guide`` and
``ctrl`` feed each other, but no variable depends on itself: at each communication point ``guide`` is set
``u1`` and read ``y1``, then ``ctrl`` is set and read, then ``guide`` is set ``u2`` and read ``y2``.
"""

import numpy as np
import pytest
from master_support import GAIN, INTEGRATOR, PAIR, RAMP, chain_system, write_system
from numpy.testing import assert_allclose

from auvcosim.master import InvalidSystemError, simulate
from auvcosim.master.archive import Workspace
from auvcosim.master.plan import build_plan
from auvcosim.master.system import open_system

H = 0.1
A = 1.5  # ramp slope
PA, PB, PC = 2.0, 0.5, 3.0  # guide: y1 = PA*u1, y2 = PB*u2 + PC*u1
K = -4.0  # ctrl gain
LOOP_GAIN = PB * K * PA + PC  # y2 = LOOP_GAIN * u1 = -1 * u1 with no delay


def _cross(fixture_fmus, folder, *, guide_hint=None, true_loop=False, observer=False):
    comps = [
        dict(name="src", fmu="mfx_ramp", connectors=RAMP, bindings=[("base", {"slope": A})]),
        dict(
            name="guide",
            fmu="mfx_pair",
            connectors=PAIR,
            hint=guide_hint,
            bindings=[("base", {"a": PA, "b": PB, "c": PC})],
        ),
        dict(name="ctrl", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": K})]),
        dict(name="int", fmu="mfx_integrator", connectors=INTEGRATOR),
    ]
    out = "guide.y2" if true_loop else "guide.y1"
    conns = [("src.y", "guide.u1"), (out, "ctrl.u"), ("ctrl.y", "guide.u2"), ("guide.y2", "int.u")]
    if observer:  # obs.y1 = src.y, obs.y2 = guide.y2: fed by the cycle, but not part of it
        comps[1:1] = [dict(name="obs", fmu="mfx_pair", connectors=PAIR, bindings=[("base", {"a": 1.0, "c": 0.0})])]
        comps += [
            dict(name="i1", fmu="mfx_integrator", connectors=INTEGRATOR),
            dict(name="i2", fmu="mfx_integrator", connectors=INTEGRATOR),
        ]
        conns += [("src.y", "obs.u1"), ("guide.y2", "obs.u2"), ("obs.y1", "i1.u"), ("obs.y2", "i2.u")]
    return write_system(folder, fixture_fmus, comps, conns, stop=2.0)


def _schedule(folder, **options):
    problems = []
    with Workspace() as ws:
        system, fmus, _ = open_system(ws, folder, problems)
        plan = build_plan(system, fmus, problems, **options)
    return plan, [
        (op.component, op.kind, [e.variable.name for e in op.reads] or [link.target.variable.name for link in op.links])
        for op in plan.schedule
    ]


def test_cross_loop_runs_without_delay(fixture_fmus, tmp_path):
    r = simulate(_cross(fixture_fmus, tmp_path / "cross"))
    t = np.arange(21) * H
    n = np.arange(21)
    assert_allclose(r["guide.u1"], A * t, rtol=0, atol=1e-12)
    assert_allclose(r["guide.y1"], PA * A * t, rtol=0, atol=1e-12)
    assert_allclose(r["ctrl.u"], PA * A * t, rtol=0, atol=1e-12)
    assert_allclose(r["ctrl.y"], K * PA * A * t, rtol=0, atol=1e-12)
    assert_allclose(r["guide.u2"], K * PA * A * t, rtol=0, atol=1e-12)
    assert_allclose(r["guide.y2"], LOOP_GAIN * A * t, rtol=0, atol=1e-12)  # = -1.5 t
    assert_allclose(r["int.u"], LOOP_GAIN * A * t, rtol=0, atol=1e-12)
    # x_n = h * sum_{j<n} LOOP_GAIN*A*j*h = LOOP_GAIN*A*h^2*n(n-1)/2
    assert_allclose(r["int.x"], LOOP_GAIN * A * H**2 * n * (n - 1) / 2, rtol=0, atol=1e-12)
    assert r.meta["order"] == ["src", "int", "guide", "ctrl"]


def test_cross_loop_visits_the_guide_twice(fixture_fmus, tmp_path):
    plan, ops = _schedule(_cross(fixture_fmus, tmp_path / "cross"))
    assert ops == [
        ("src", "get", ["y", "n", "odd"]),
        ("int", "get", ["x", "h_last", "t_last"]),  # no output of int depends on int.u
        ("guide", "set", ["u1"]),
        ("guide", "get", ["y1"]),  # y1 does not wait for u2
        ("ctrl", "set", ["u"]),
        ("ctrl", "get", ["y"]),
        ("guide", "set", ["u2"]),
        ("guide", "get", ["y2"]),
        ("int", "set", ["u"]),  # after the pass, as for any input fed from later
    ]
    assert plan.order == ("src", "int", "guide", "ctrl")


def test_only_a_component_of_the_cycle_is_split(fixture_fmus, tmp_path):
    # obs has a readable output (y1) and one waiting for the cycle (y2): splitting obs would not help
    folder = _cross(fixture_fmus, tmp_path / "obs", observer=True)
    plan, ops = _schedule(folder, record=["int.x", "obs.y1", "obs.y2"])
    assert ops == [
        ("src", "get", ["y"]),
        ("int", "get", ["x"]),
        ("guide", "set", ["u1"]),
        ("guide", "get", ["y1"]),
        ("ctrl", "set", ["u"]),
        ("ctrl", "get", ["y"]),
        ("guide", "set", ["u2"]),
        ("guide", "get", ["y2"]),
        ("obs", "set", ["u1", "u2"]),
        ("obs", "get", ["y1", "y2"]),
        ("int", "set", ["u"]),
        ("i1", "set", ["u"]),
        ("i2", "set", ["u"]),
    ]
    r = simulate(folder, record=["obs.y1", "obs.y2", "guide.y2", "i2.x", "int.x"])
    t = np.arange(21) * H
    assert_allclose(r["obs.y1"], A * t, rtol=0, atol=1e-12)
    assert_allclose(r["obs.y2"], LOOP_GAIN * A * t, rtol=0, atol=1e-12)
    assert (r["obs.y2"] == r["guide.y2"]).all() and (r["i2.x"] == r["int.x"]).all()


def test_acyclic_chain_visits_each_component_once(fixture_fmus, tmp_path):
    _, ops = _schedule(chain_system(tmp_path / "chain", fixture_fmus), record=["int.x", "gain.y"])
    assert ops == [
        ("src", "get", ["y"]),
        ("gain", "set", ["u"]),
        ("gain", "get", ["y"]),
        ("int", "set", ["u"]),
        ("int", "get", ["x"]),
    ]


def test_recorded_values_that_depend_on_a_late_input_are_read_after_it(fixture_fmus, tmp_path):
    # plant -> ctrl -> act -> plant: plant.u is set after the pass. A local (FMI declares no dependencies for
    # it) may depend on any input, so it is read after plant.u; plant.x (depends on nothing) is read first.
    comps = [
        dict(name="plant", fmu="mfx_integrator", connectors=INTEGRATOR),
        dict(name="act", fmu="mfx_gain", connectors=GAIN),
        dict(name="ctrl", fmu="mfx_gain", connectors=GAIN),
    ]
    folder = write_system(
        tmp_path / "loop", fixture_fmus, comps, [("plant.x", "ctrl.u"), ("ctrl.y", "act.u"), ("act.y", "plant.u")]
    )
    plan, ops = _schedule(folder, record=["plant.steps", "plant.x"])
    assert ops == [
        ("plant", "get", ["x"]),
        ("ctrl", "set", ["u"]),
        ("ctrl", "get", ["y"]),
        ("act", "set", ["u"]),
        ("act", "get", ["y"]),
        ("plant", "set", ["u"]),
        ("plant", "get", ["steps"]),
    ]
    assert plan.order == ("plant", "ctrl", "act")


def test_cross_loop_multirate_slow_guide_samples_and_holds(fixture_fmus, tmp_path):
    r = simulate(_cross(fixture_fmus, tmp_path / "cross", guide_hint=0.5))
    k = np.arange(21)
    held = (k // 5) * 5 * H  # the guide's last communication point
    assert r.meta["decimation"]["guide"] == 5
    assert_allclose(r["guide.u1"], A * held, rtol=0, atol=1e-12)
    assert_allclose(r["guide.y1"], PA * A * held, rtol=0, atol=1e-12)
    assert_allclose(r["ctrl.y"], K * PA * A * held, rtol=0, atol=1e-12)  # fast, from the held y1
    assert_allclose(r["guide.u2"], K * PA * A * held, rtol=0, atol=1e-12)  # set at t_5j from ctrl at t_5j
    assert_allclose(r["int.u"], LOOP_GAIN * A * held, rtol=0, atol=1e-12)
    x = np.concatenate([[0.0], np.cumsum(H * LOOP_GAIN * A * held[:-1])])
    assert_allclose(r["int.x"], x, rtol=0, atol=1e-12)
    assert_allclose(
        r["int.x"][[5, 10, 20]],
        LOOP_GAIN * A * H * np.array([0.0, 5 * 0.5, 5 * (0 + 0.5 + 1 + 1.5)]),
        rtol=0,
        atol=1e-12,
    )


def test_true_algebraic_loop_through_one_output_is_refused(fixture_fmus, tmp_path):
    folder = _cross(fixture_fmus, tmp_path / "loop", true_loop=True)  # guide.y2 -> ctrl -> guide.u2 -> guide.y2
    with pytest.raises(InvalidSystemError, match="algebraic loop") as info:
        simulate(folder, strict=True)
    loops = [p for p in info.value.problems if "algebraic loop" in p]
    assert len(loops) == 1
    msg = loops[0]  # a summary: components and counts
    assert "components 'guide', 'ctrl' form a cycle of direct feedthrough through 2 connection(s)" in msg
    assert "'src" not in msg and "'int'" not in msg
    detail = info.value.details[0]  # the connections and dependency pairs, on request
    assert "'guide.y2 -> ctrl.u'" in detail and "'ctrl.y -> guide.u2'" in detail
    assert "'guide.y2' on 'guide.u2'" in detail and "'ctrl.y' on 'ctrl.u'" in detail
    assert "src.y -> guide.u1" not in detail
    assert simulate(folder, algorithm="jacobi").meta["algorithm"] == "jacobi"
    assert simulate(folder).meta["delayed"] == ["ctrl.y -> guide.u2"]  # default: broken at a back edge


def test_two_separate_loops_are_reported_separately(fixture_fmus, tmp_path):
    comps = [dict(name=n, fmu="mfx_gain", connectors=GAIN) for n in ("a", "b", "c")]
    folder = write_system(tmp_path / "loops", fixture_fmus, comps, [("a.y", "b.u"), ("b.y", "a.u"), ("c.y", "c.u")])
    with pytest.raises(InvalidSystemError) as info:
        simulate(folder, strict=True)
    loops = [p for p in info.value.problems if "algebraic loop" in p]
    assert len(loops) == 2
    assert "components 'a', 'b'" in loops[0] and "'c'" not in loops[0]
    assert "components 'c'" in loops[1] and "'c.y -> c.u'" in info.value.details[1]
    assert simulate(folder).meta["delayed"] == ["b.y -> a.u", "c.y -> c.u"]
