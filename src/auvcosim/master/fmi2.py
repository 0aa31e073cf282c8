"""FMI 2.0 Co-Simulation: instantiate an FMU with fmpy and bind the master's calls to its functions.

The calls keep their FMI 2.0 names and signatures; the other versions adapt to them
(:mod:`.fmi1`, :mod:`.fmi3`). Why the hot loop has a second set of function objects:
docs/master.md, "Cost per step".
"""

from __future__ import annotations

import ctypes
from ctypes import c_int
from typing import Any

from fmpy import calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

__all__ = ["FUNCTIONS", "bind", "instantiate", "load", "logger_callback"]

# Kept alive for the whole process: FMUs may call them until freed.
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(free)

# The FMI functions the master calls through its own ctypes function objects.
FUNCTIONS = (
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2FreeInstance",
    "fmi2DoStep",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
)

INSTANTIATE = "fmi2Instantiate"


def logger_callback(on_log) -> Any:
    """``on_log(env, instance_name, status, category, message)`` as an fmi2CallbackLogger."""
    return fmi2CallbackLoggerTYPE(on_log)


def load(inst) -> Any:
    """fmpy's FMU2Slave of ``inst`` (loads the shared library)."""
    info = inst.info
    return FMU2Slave(
        guid=info.guid,
        unzipDirectory=str(inst.unzip_dir),
        modelIdentifier=info.model_identifier,
        instanceName=inst.name,
    )


def instantiate(inst, fmu, log_callback) -> Any:
    """``fmi2Instantiate``: the component (``inst.callbacks`` keeps the callback structure alive)."""
    cb = fmi2CallbackFunctions()
    cb.logger = log_callback
    cb.allocateMemory = _ALLOCATE
    cb.freeMemory = _FREE
    cb.componentEnvironment = inst.index + 1
    inst.callbacks = cb
    fmu.instantiate(callbacks=cb, loggingOn=True)  # fmpy raises a bare Exception if it returns NULL
    return fmu.component


def bind(inst, lib) -> None:
    """The master's calls (``inst.fn``), the raw getters/setters and the hot loop's unchecked ones."""
    fns = {}
    for role in FUNCTIONS:
        fns[role] = inst.function(lib, role)
        inst.names[role] = role
    for family in ("Real", "Integer", "Boolean", "String"):
        inst.raw[f"Get{family}"], inst.raw[f"Set{family}"] = fns[f"fmi2Get{family}"], fns[f"fmi2Set{family}"]
    inst.fn = fns
    # a separate function object of the same symbol (changing argtypes on one does not touch
    # the other): called only with arguments of the exact C types, see docs/master.md
    unchecked_lib = (ctypes.PyDLL if inst.holds_gil else ctypes.CDLL)(None, handle=inst.fmu.dll._handle)
    inst.hot = {}
    for role in ("fmi2DoStep", *(f"fmi2{op}{f}" for op in ("Get", "Set") for f in ("Real", "Integer", "Boolean"))):
        f = getattr(unchecked_lib, role)
        f.restype = c_int
        inst.hot[role] = f
