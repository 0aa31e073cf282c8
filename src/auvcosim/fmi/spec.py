"""Declarative FMU variable specifications and the unit table (standard library only).

The FMU classes declare their interface as a tuple of :class:`Var`; the same tuple drives the
pythonfmu registration at run time and the modelDescription.xml that ``build_fmus.py`` writes
(units, display units, min/max, descriptions, output dependencies).
"""

from dataclasses import dataclass

# unit name -> (SI base-unit exponents, display units {name: (factor, offset)})
# FMI 2.0: value_in_display_unit = factor*value + offset.
DEG_PER_RAD = 57.29577951308232
UNITS = {
    "rad": ({"rad": 1}, {"deg": (DEG_PER_RAD, 0.0)}),
    "rad/s": ({"rad": 1, "s": -1}, {"deg/s": (DEG_PER_RAD, 0.0)}),
    "rad/s2": ({"rad": 1, "s": -2}, {"deg/s2": (DEG_PER_RAD, 0.0)}),
    "s": ({"s": 1}, {}),
    "s2": ({"s": 2}, {}),
    "s4": ({"s": 4}, {}),
    "1/s": ({"s": -1}, {}),
    "1/s2": ({"s": -2}, {}),
    "1/rad2": ({"rad": -2}, {}),
    "m": ({"m": 1}, {}),
    "m/s": ({"m": 1, "s": -1}, {}),
    "m/s2": ({"m": 1, "s": -2}, {}),
    "kg.m": ({"kg": 1, "m": 1}, {}),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, {}),
    "1/rad": ({"rad": -1}, {}),
    "rad/m": ({"rad": 1, "m": -1}, {}),
    "rad.s/m": ({"rad": 1, "s": 1, "m": -1}, {}),
    "N": ({"kg": 1, "m": 1, "s": -2}, {}),
    "kg": ({"kg": 1}, {}),
    "kg.m2": ({"kg": 1, "m": 2}, {}),
    "m2": ({"m": 2}, {}),
    "kg/m3": ({"kg": 1, "m": -3}, {}),
    "1": ({}, {}),
}
DISPLAY = {"rad": "deg", "rad/s": "deg/s", "rad/s2": "deg/s2"}


@dataclass(frozen=True)
class Var:
    """One FMU variable.

    kind: "input", "output" or "parameter". type: "Real", "Integer" or "Boolean".
    depends: for outputs, the names of the inputs it may depend on at the same instant
    (direct feedthrough); ``()`` means none.
    init_depends: for outputs, the parameters (initial="exact") and inputs its initial value
    depends on.
    """

    name: str
    kind: str
    description: str
    unit: str = "1"
    start: object = 0.0
    type: str = "Real"
    min: object = None
    max: object = None
    depends: tuple = ()
    init_depends: tuple = ()

    def __post_init__(self):
        if self.kind not in ("input", "output", "parameter"):
            raise ValueError(f"variable {self.name}: kind {self.kind!r} not allowed (input, output, parameter)")
        if self.type not in ("Real", "Integer", "Boolean"):
            raise ValueError(f"variable {self.name}: type {self.type!r} not allowed (Real, Integer, Boolean)")
        if self.type == "Real" and self.unit not in UNITS:
            raise ValueError(f"variable {self.name}: unit {self.unit!r} is not in the unit table")
