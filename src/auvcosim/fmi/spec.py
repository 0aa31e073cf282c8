"""Declarative FMU variable specifications and the unit table (standard library only).

The FMU classes declare their interface as a tuple of :class:`Var`; the same tuple drives the
pythonfmu registration at run time and the modelDescription.xml that ``build_fmus.py`` writes
(units, display units, min/max, descriptions, output dependencies).

Units: the SI unit of every Real variable, ``"1"`` for a dimensionless one; the radian is kept
as a base unit (``rad``), so a gain of a law quadratic in an angle carries ``rad`` to the power
-2 (reading U1 of paper notes §4 scales exactly those by (180/pi)^2).

Bounds: ``min``/``max`` are closed bounds, declared in the model description; FMI 2.0 cannot
express an open bound, so ``exclusive_min``/``exclusive_max`` (the value must be strictly
greater/less) are stated in the description and the documentation, not declared, and checked
by the model. The model's own checks and these bounds agree (a test tries every bound).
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
    "s4/rad2": ({"s": 4, "rad": -2}, {}),
    "1/(rad2.s2)": ({"rad": -2, "s": -2}, {}),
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
    min, max: closed bounds (declared); exclusive_min, exclusive_max: open bounds (stated in
    the description, checked by the model; FMI 2.0 has no open bounds).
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
    exclusive_min: object = None
    exclusive_max: object = None

    def __post_init__(self):
        if self.kind not in ("input", "output", "parameter"):
            raise ValueError(f"variable {self.name}: kind {self.kind!r} not allowed (input, output, parameter)")
        if self.type not in ("Real", "Integer", "Boolean"):
            raise ValueError(f"variable {self.name}: type {self.type!r} not allowed (Real, Integer, Boolean)")
        if self.type == "Real" and self.unit not in UNITS:
            raise ValueError(f"variable {self.name}: unit {self.unit!r} is not in the unit table")
        if (
            self.min is not None
            and self.exclusive_min is not None
            or self.max is not None
            and self.exclusive_max is not None
        ):
            raise ValueError(f"variable {self.name}: a bound is either closed (min/max) or open (exclusive_*)")
        if self.kind != "output" and self.type != "Boolean":
            # a sequence is the start of every element of an array (FMI 3.0 subclass)
            starts = self.start if isinstance(self.start, (list, tuple)) else (self.start,)
            for x in starts:
                low_ok = (self.min is None or x >= self.min) and (self.exclusive_min is None or x > self.exclusive_min)
                high_ok = (self.max is None or x <= self.max) and (self.exclusive_max is None or x < self.exclusive_max)
                if not (low_ok and high_ok):
                    raise ValueError(f"variable {self.name}: start {self.start!r} is outside its bounds")

    def bounds_text(self):
        """The allowed range as text, open ends with parentheses, e.g. ``(0.0, +inf)``; '' if none."""
        lo = self.min if self.min is not None else self.exclusive_min
        hi = self.max if self.max is not None else self.exclusive_max
        if lo is None and hi is None:
            return ""
        left = "[" if self.min is not None else "("
        right = "]" if self.max is not None else ")"
        return f"{left}{'-inf' if lo is None else lo}, {'+inf' if hi is None else hi}{right}"
