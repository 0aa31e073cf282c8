"""Declared bounds and the FMUs' own checks agree.

For every parameter of every FMU: a closed bound (min/max, declared in the model description)
is accepted at the bound and refused just outside; an open bound (exclusive_*, which FMI 2.0
cannot declare, so the description states it) is refused at the bound and accepted just inside;
a side without a bound takes any finite value (no hidden bound), except the relative
constraints named below. Outputs stay within the bounds they declare.
"""

import math
import random

import pytest

from auvcosim.build import FMU_SOURCES, ROOT
from auvcosim.models.errors import ParameterError
from auvcosim.readme_tables import load_class

# parameters whose allowed range depends on another parameter (stated in their descriptions)
RELATIVE = {
    "AttitudeController": {"b_min", "c3_min"},  # b_min < b_max, c3_min < c3bar
    "Auv6DofPlant": {"x_c", "lambda26", "lambda35"},  # both mass blocks of eq. (3) positive definite
}


def _classes():
    return {name: load_class(ROOT / rel, name) for name, rel in FMU_SOURCES.items()}


CLASSES = _classes()


def _accepts(cls, name, value):
    inst = cls(instance_name="bounds")
    v = inst.values()
    v[name] = value
    try:
        inst.make_model(v, 0.0)
        return True
    except ParameterError:
        return False


def _step(var, bound):
    return 1 if var.type == "Integer" else max(1e-6, 1e-6 * abs(bound))


CASES = [
    (fmu, v) for fmu, cls in CLASSES.items() for v in cls.VARIABLES if v.kind == "parameter" and v.type != "Boolean"
]


@pytest.mark.parametrize("fmu,var", CASES, ids=[f"{f}.{v.name}" for f, v in CASES])
def test_declared_bounds_are_the_models_checks(fmu, var):
    cls = CLASSES[fmu]
    for bound, closed, sign in (
        (var.min, True, -1),
        (var.max, True, 1),
        (var.exclusive_min, False, -1),
        (var.exclusive_max, False, 1),
    ):
        if bound is None:
            continue
        d = _step(var, bound)
        outside = bound + sign * d
        if closed:
            assert _accepts(cls, var.name, bound), f"{var.name} = {bound} (declared bound) refused"
            assert not _accepts(cls, var.name, outside), f"{var.name} = {outside} (outside) accepted"
        else:
            assert not _accepts(cls, var.name, bound), f"{var.name} = {bound} (open bound) accepted"
            assert _accepts(cls, var.name, bound - sign * d), f"{var.name} just inside {bound} refused"
    if var.name in RELATIVE.get(fmu, set()):
        return
    far = 10**6 if var.type == "Integer" else 1e6
    if var.min is None and var.exclusive_min is None:
        assert _accepts(cls, var.name, -far), f"{var.name} = {-far} refused: a lower bound is not declared"
    if var.max is None and var.exclusive_max is None:
        assert _accepts(cls, var.name, far), f"{var.name} = {far} refused: an upper bound is not declared"


def test_open_bounds_are_stated_in_the_descriptions():
    for fmu, cls in CLASSES.items():
        for v in cls.VARIABLES:
            if v.exclusive_min is not None or v.exclusive_max is not None:
                assert "open bound" in v.description or "> 0" in v.description, (fmu, v.name)


def test_dimensionless_reals_carry_unit_1_and_every_real_has_a_unit(fmu_dir, unzipped):
    from fmpy import read_model_description

    for name in FMU_SOURCES:
        md = read_model_description(unzipped[name])
        units = {u.name for u in md.unitDefinitions}
        for v in md.modelVariables:
            if v.type == "Real":
                assert v.unit and v.unit in units, (name, v.name)
        spec = {v.name: v for v in CLASSES[name].VARIABLES}
        dimensionless = {v.name for v in md.modelVariables if v.type == "Real" and v.unit == "1"}
        assert dimensionless == {n for n, s in spec.items() if s.type == "Real" and s.unit == "1"}
    ctl = {v.name: v.unit for v in read_model_description(unzipped["AttitudeController"]).modelVariables}
    assert (ctl["kp"], ctl["k1"], ctl["k2"], ctl["k05"]) == ("1", "1/rad2", "s4/rad2", "1/(rad2.s2)")


def test_outputs_stay_within_their_declared_bounds():
    from auvcosim.models import actuator as A
    from auvcosim.models import sixdof as S

    rng = random.Random(2)
    fins = {
        v.name: (v.min, v.max) for v in CLASSES["RudderActuator"].VARIABLES if v.kind == "output" and v.min is not None
    }
    assert set(fins) == {"fin1", "fin2", "fin3", "fin4", "delta_r", "delta_e", "delta_d"}
    for layout in (0, 1):
        for alloc in (0, 1):
            act = A.Actuator(A.ActuatorParams(layout=layout, allocation=alloc, delta_max=math.pi / 2, m_r=5.0, m_l=5.0))
            for _ in range(500):
                out = act.outputs(*(rng.uniform(-50, 50) for _ in range(3)))
                assert all(lo <= out[n] <= hi for n, (lo, hi) in fins.items())
    bounds = {
        v.name: (v.min, v.max) for v in CLASSES["Auv6DofPlant"].VARIABLES if v.kind == "output" and v.min is not None
    }
    for _ in range(500):
        x = [rng.uniform(-20, 20) for _ in range(12)]
        x[S.THETA] = rng.uniform(-1.5, 1.5)
        plant = S.SixDofPlant(x0=x)
        out = plant.outputs()
        assert all(lo <= out[n] and (hi is None or out[n] <= hi) for n, (lo, hi) in bounds.items())
