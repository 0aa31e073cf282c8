"""Linear transformations and unit conversions on connections."""

import math

import pytest
from master_support import write_system
from numpy.testing import assert_allclose

from auvcosim.master import InvalidSystemError, simulate

DEG = {"rad": 1, "factor": math.pi / 180}
RAD = {"rad": 1}
UNITS = {"deg": DEG, "rad": RAD, "degC": {"K": 1, "offset": 273.15}, "K": {"K": 1}, "m": {"m": 1}, "s": {"s": 1}}


def _system(fixture_fmus, folder, src_unit, dst_unit, opts=None):
    comps = [
        dict(name="src", fmu="mfx_ramp", connectors=[("y", "output", "Real", src_unit)]),
        dict(name="g", fmu="mfx_gain", connectors=[("u", "input", "Real", dst_unit), ("y", "output", "Real")]),
    ]
    conn = ("src.y", "g.u", opts) if opts else ("src.y", "g.u")
    return write_system(folder, fixture_fmus, comps, [conn], units=UNITS)


def test_linear_transformation_factor_and_offset(fixture_fmus, tmp_path):
    r = simulate(_system(fixture_fmus, tmp_path / "lt", None, None, {"factor": 2.0, "offset": 1.0}))
    assert_allclose(r["g.u"], 2.0 * r["src.y"] + 1.0, rtol=0, atol=1e-12)
    assert r["g.u"][0] == 1.0  # applied at initialization too


def test_unit_conversion_deg_to_rad(fixture_fmus, tmp_path):
    r = simulate(_system(fixture_fmus, tmp_path / "u", "deg", "rad"))
    assert_allclose(r["g.u"], r["src.y"] * math.pi / 180, rtol=1e-15, atol=0)
    assert r.units["src.y"] == "deg" and r.units["g.u"] == "rad"


def test_unit_conversion_with_offset(fixture_fmus, tmp_path):
    r = simulate(_system(fixture_fmus, tmp_path / "c", "degC", "K"))
    assert_allclose(r["g.u"], r["src.y"] + 273.15, rtol=0, atol=1e-12)


def test_unit_conversion_comes_before_the_linear_transformation(fixture_fmus, tmp_path):
    r = simulate(_system(fixture_fmus, tmp_path / "b", "deg", "rad", {"factor": 10.0, "offset": 0.5}))
    assert_allclose(r["g.u"], 10.0 * (r["src.y"] * math.pi / 180) + 0.5, rtol=1e-15, atol=1e-15)


def test_suppress_unit_conversion_keeps_only_the_transformation(fixture_fmus, tmp_path):
    r = simulate(_system(fixture_fmus, tmp_path / "s", "deg", "rad", {"suppress": True, "factor": 2.0, "offset": 0.0}))
    assert_allclose(r["g.u"], 2.0 * r["src.y"], rtol=0, atol=1e-12)


def test_incompatible_units_are_a_problem(fixture_fmus, tmp_path):
    with pytest.raises(InvalidSystemError, match="different SI base units") as info:
        simulate(_system(fixture_fmus, tmp_path / "bad", "m", "s"))
    assert any("src.y -> g.u" in p and "'m'" in p and "'s'" in p for p in info.value.problems)


def test_undefined_unit_is_a_problem(fixture_fmus, tmp_path):
    with pytest.raises(InvalidSystemError, match="unit 'furlong' is not defined") as info:
        simulate(_system(fixture_fmus, tmp_path / "bad", "furlong", "m"))
    assert any(p.startswith("connector 'src.y'") for p in info.value.problems)


def test_transformation_on_an_integer_connection_is_a_problem(fixture_fmus, tmp_path):
    comps = [
        dict(name="src", fmu="mfx_ramp", connectors=[("n", "output", "Integer")]),
        dict(name="t", fmu="mfx_types", connectors=[("ui", "input", "Integer")]),
    ]
    folder = write_system(tmp_path / "i", fixture_fmus, comps, [("src.n", "t.ui", {"factor": 2.0, "offset": 0.0})])
    with pytest.raises(InvalidSystemError, match="only allowed on Real connections"):
        simulate(folder)
