"""Native FMUs against the pythonfmu FMUs in our master: every recorded variable at every step equal bit
for bit, for the heading system's 26 parameter sets and the climb system's 8.

The heading horizon is 200 s (200 001 rows per set); all 26 sets run for the first 10 s, two of them
(the default and the literal law with sgn switching) over the whole horizon.
AUVCOSIM_NATIVE_B2B_FULL=1 runs all 26 over the whole horizon (about 75 s more)."""

import os

import pytest
from native_fmu_util import first_difference, pack_system

from auvcosim.master import SimulationError, load_system, simulate

FULL_HEADING = ("C-asmc-do-aw-robust-bl", "C-asmc-literal-sgn")


def _sets(native_dir, name):
    return list(load_system(native_dir / "ssp" / f"{name}.ssp").parameter_sets)


def _run(path, parameter_set, stop_time):
    """(result, None) or, for a run that stops early (a law that diverges), (partial result, how it stopped)."""
    try:
        return simulate(path, parameter_set=parameter_set, stop_time=stop_time), None
    except SimulationError as exc:
        assert exc.result is not None
        return exc.result, (exc.component, exc.time, exc.status, exc.fmu_log[-1:])


def _compare(native_dir, system, parameter_set, stop_time=None):
    """The two runs' results (bit for bit) and, for a run that stops early, how it stopped (the same)."""
    a, stop_a = _run(native_dir / "ssp" / f"{system}.ssp", parameter_set, stop_time)
    b, stop_b = _run(native_dir / "native" / "ssp" / f"{system}.ssp", parameter_set, stop_time)
    assert stop_a == stop_b, f"{system} / {parameter_set}: pythonfmu {stop_a}, native {stop_b}"
    assert a.names == b.names
    assert len(a) == len(b) and len(a) > 1
    problem = first_difference(["time", *a.names], {"time": a.time, **{n: a[n] for n in a.names}},
                               {"time": b.time, **{n: b[n] for n in b.names}}, a.time)  # fmt: skip
    assert problem is None, f"{system} / {parameter_set}: {problem}"
    return a, stop_a


def test_the_native_systems_have_the_same_parameter_sets(native_dir):
    for system in ("heading", "climb"):
        py = load_system(native_dir / "ssp" / f"{system}.ssp")
        nat = load_system(native_dir / "native" / "ssp" / f"{system}.ssp")
        assert list(py.parameter_sets) == list(nat.parameter_sets)
        assert len(py.parameter_sets) == {"heading": 26, "climb": 10}[system]
        assert [c.name for c in py.components] == [c.name for c in nat.components]


def test_heading_every_parameter_set_first_10_s(native_dir):
    sets = _sets(native_dir, "heading")
    assert len(sets) == 26  # the 20 Section 5 sets and 6 tuned ones (two with the PID's dead-zone inverse)
    full = os.environ.get("AUVCOSIM_NATIVE_B2B_FULL") == "1"
    for ps in sets:
        r, stopped = _compare(native_dir, "heading", ps, stop_time=None if full else 10.0)
        assert stopped is not None or r.time[-1] == (200.0 if full else 10.0)


@pytest.mark.parametrize("parameter_set", FULL_HEADING)
def test_heading_whole_horizon(native_dir, parameter_set):
    r, stopped = _compare(native_dir, "heading", parameter_set)
    assert stopped is None and r.time[-1] == 200.0 and len(r) == 200001


def test_climb_every_parameter_set_whole_horizon(native_dir):
    sets = _sets(native_dir, "climb")
    assert len(sets) == 10  # the 7 of the paper, the climb PID tuned for 0.1 s, the PID and ASMC tuned over the box
    for ps in sets:
        r, stopped = _compare(native_dir, "climb", ps)
        assert stopped is None and r.time[-1] == 15.0


def _compare_paths(a_path, b_path, stop_time=None, parameter_set=None):
    a, stop_a = _run(a_path, parameter_set, stop_time)
    b, stop_b = _run(b_path, parameter_set, stop_time)
    assert stop_a is None and stop_b is None, (stop_a, stop_b)
    assert a.names == b.names and len(a) == len(b) > 1
    problem = first_difference(["time", *a.names], {"time": a.time, **{n: a[n] for n in a.names}},
                               {"time": b.time, **{n: b[n] for n in b.names}}, a.time)  # fmt: skip
    assert problem is None, problem


@pytest.mark.parametrize("system, stop", [("heading", 20.0), ("climb", None)])
def test_fmi3_native_systems_equal_the_pythonfmu3_ones(native_dir, system, stop):
    """All components FMI 3.0: the native FMI 3.0 FMUs against the pythonfmu3 ones."""
    py = pack_system(native_dir, system, fmi3="all", native=(), out_name=f"{system}-py3")
    nat = pack_system(native_dir, system, fmi3="all", out_name=f"{system}-native3")
    _compare_paths(py, nat, stop)


def test_a_system_mixing_native_and_pythonfmu_fmus_of_both_versions(native_dir):
    """heading: the native FMI 3.0 plant, the pythonfmu FMI 2.0 actuator, the native FMI 2.0 controller."""
    mixed = pack_system(native_dir, "heading", fmi3=("plant",), native=("plant", "controller"), out_name="mixed")
    _compare_paths(native_dir / "ssp" / "heading.ssp", mixed, 20.0)
