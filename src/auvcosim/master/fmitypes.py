"""What every FMI version shares in the master: status names, value families and their C types.

The families are those of :func:`auvcosim.master.plan.family_of`; the bindings of each version
are in :mod:`.fmi1`, :mod:`.fmi2` and :mod:`.fmi3` (see docs/master.md, "FMI versions").
"""

from __future__ import annotations

import ctypes
import logging
from ctypes import c_char_p, c_double, c_int
from typing import Any

import numpy as np

__all__ = ["STATUS_NAMES", "CTYPES", "BOOLEAN_FAMILIES", "NUMPY", "KIND", "FAMILY_SYMBOL", "CallFailed"]

STATUS_NAMES = {
    0: "fmi2OK",
    1: "fmi2Warning",
    2: "fmi2Discard",
    3: "fmi2Error",
    4: "fmi2Fatal",
    5: "fmi2Pending",
    6: "fmi2OK with terminateSimulation=true (the FMU asks to end the simulation)",
}
LOG_LEVELS = {0: logging.INFO, 1: logging.WARNING, 2: logging.ERROR, 3: logging.ERROR, 4: logging.CRITICAL}
FMI_ERROR, FMI_FATAL = 3, 4
TERMINATE_REQUESTED = 6  # fmi3DoStep succeeded with terminateSimulation set (not an FMI status)

# buffer type of each get/set family (plan.family_of): FMI 2.0, FMI 1.0 (Boolean is a C char), FMI 3.0
CTYPES: dict[str, Any] = {
    "Real": c_double,
    "Integer": c_int,
    "Boolean": c_int,
    "String": c_char_p,
    "fmi1Boolean": ctypes.c_uint8,
    "Float64": c_double,
    "Float32": ctypes.c_float,
    "Int8": ctypes.c_int8,
    "UInt8": ctypes.c_uint8,
    "Int16": ctypes.c_int16,
    "UInt16": ctypes.c_uint16,
    "Int32": ctypes.c_int32,
    "UInt32": ctypes.c_uint32,
    "Int64": ctypes.c_int64,
    "UInt64": ctypes.c_uint64,
    "fmi3Boolean": ctypes.c_bool,
    "fmi3String": c_char_p,
}
BOOLEAN_FAMILIES = ("Boolean", "fmi1Boolean", "fmi3Boolean")
NUMPY = {f: ("?" if f in BOOLEAN_FAMILIES else np.dtype(t).str) for f, t in CTYPES.items() if t is not c_char_p}
KIND = {f: ("b" if f in BOOLEAN_FAMILIES else np.dtype(t).kind) for f, t in CTYPES.items() if t is not c_char_p}
# the FMI function that gets/sets a family, per FMI version
FAMILY_SYMBOL = {"fmi1Boolean": "Boolean", "fmi3Boolean": "Boolean", "fmi3String": "String"}


class CallFailed(Exception):
    """An FMI call returned a status other than OK/Warning (internal)."""

    def __init__(self, component: str, function: str, status: int):
        super().__init__(component, function, status)
        self.component, self.function, self.status = component, function, status
