"""FMI 3.0 variable specifications: the FMI 2.0 :class:`~auvcosim.fmi.spec.Var` plus array dimensions.

Standard library only (bundled into every FMI 3.0 FMU). The unit table and the display units are
those of :mod:`auvcosim.fmi.spec`, so an FMI 2.0 and an FMI 3.0 FMU of the same model declare the
same units.

Types: the specification keeps the FMI 2.0 names ("Real", "Integer", "Boolean"); FMI 3.0 writes
them as ``Float64``, ``Int32`` (FMI 2.0 Integer is 32 bits) and ``Boolean`` (:data:`FMI3_TYPE`).

Value references: variable ``i`` of ``VARIABLES`` has value reference ``i``, the same numbering
as the FMI 2.0 FMUs (an FMU without arrays has the FMI 2.0 value references), and the
independent variable ``time`` that FMI 3.0 requires takes the next one, ``len(VARIABLES)``
(:func:`value_references`). An array variable has one value reference for all its elements,
serialized in row-major order (FMI 3.0 section 2.2.7.2 "serialization of arrays").
"""

import math
from dataclasses import dataclass

from ..fmi import spec as _spec

UNITS = _spec.UNITS
DISPLAY = _spec.DISPLAY
FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}
TIME = "time"  # name of the independent variable (FMI 3.0 requires exactly one)
INT32_RANGE = (-(2**31), 2**31 - 1)


@dataclass(frozen=True)
class Var(_spec.Var):
    """One FMI 3.0 variable: :class:`auvcosim.fmi.spec.Var` and ``dims``.

    dims: sizes of the array dimensions (``()`` for a scalar, ``(4,)`` for four fin deflections).
    An array's ``start`` is a sequence of ``prod(dims)`` values in row-major order, or a single
    value that every element starts from; ``min``/``max`` apply to every element.
    """

    dims: tuple = ()

    def __post_init__(self):
        super().__post_init__()
        if self.name == TIME:
            raise ValueError(f"variable {self.name}: the name is reserved for the independent variable")
        if not isinstance(self.dims, tuple) or any(not isinstance(d, int) or d < 1 for d in self.dims):
            raise ValueError(f"variable {self.name}: dims {self.dims!r} must be a tuple of integers >= 1")
        if self.dims and isinstance(self.start, (list, tuple)) and len(self.start) != self.size:
            raise ValueError(
                f"variable {self.name}: start has {len(self.start)} values, dims {self.dims} need {self.size}"
            )
        if not self.dims and isinstance(self.start, (list, tuple)):
            raise ValueError(f"variable {self.name}: a scalar needs one start value, not {self.start!r}")

    @property
    def size(self):
        """Number of scalar elements (1 for a scalar)."""
        return math.prod(self.dims) if self.dims else 1

    @property
    def starts(self):
        """The start value of every element, as a list (length :attr:`size`)."""
        if isinstance(self.start, (list, tuple)):
            return list(self.start)
        return [self.start] * self.size


def as_fmi3(variables):
    """The FMI 2.0 specification tuple ``variables`` as FMI 3.0 :class:`Var` (scalars, same order)."""
    out = []
    for v in variables:
        if isinstance(v, Var):
            out.append(v)
        else:
            out.append(
                Var(
                    v.name,
                    v.kind,
                    v.description,
                    v.unit,
                    v.start,
                    type=v.type,
                    min=v.min,
                    max=v.max,
                    depends=v.depends,
                    init_depends=v.init_depends,
                    exclusive_min=v.exclusive_min,
                    exclusive_max=v.exclusive_max,
                )
            )
    return tuple(out)


def value_references(variables):
    """{name: value reference} of ``variables`` and of the independent variable ``time``."""
    refs = {v.name: vr for vr, v in enumerate(variables)}
    if len(refs) != len(variables):
        seen = set()
        dup = sorted({v.name for v in variables if v.name in seen or seen.add(v.name)})
        raise ValueError(f"variable names are not unique: {', '.join(dup)}")
    refs[TIME] = len(variables)
    return refs
