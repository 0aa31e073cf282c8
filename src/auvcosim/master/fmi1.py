"""FMI 1.0 Co-Simulation: instantiate a slave and adapt its ``<modelIdentifier>_fmi*`` functions to the
master's FMI 2.0-shaped calls (no initialization mode, Boolean as a C char; docs/master.md, "FMI versions").
"""

from __future__ import annotations

import ctypes
from collections.abc import Callable
from ctypes import c_double, c_int, c_uint
from typing import Any

from fmpy import calloc, free
from fmpy.fmi1 import (
    FMU1Slave,
    fmi1CallbackAllocateMemoryTYPE,
    fmi1CallbackFreeMemoryTYPE,
    fmi1CallbackFunctions,
    fmi1CallbackLoggerTYPE,
)

from .fmitypes import FAMILY_SYMBOL

__all__ = ["bind", "instantiate", "load", "logger_callback"]

# Kept alive for the whole process: FMUs may call them until freed.
_ALLOCATE1 = fmi1CallbackAllocateMemoryTYPE(calloc)
_FREE1 = fmi1CallbackFreeMemoryTYPE(free)

INSTANTIATE = "fmiInstantiateSlave"


def logger_callback(on_log) -> Any:
    """``on_log(component, instance_name, status, category, message)`` as an fmiCallbackLogger."""
    return fmi1CallbackLoggerTYPE(on_log)


def load(inst) -> Any:
    """fmpy's FMU1Slave of ``inst`` (loads the shared library)."""
    info = inst.info
    return FMU1Slave(
        guid=info.guid,
        unzipDirectory=str(inst.unzip_dir),
        modelIdentifier=info.model_identifier,
        instanceName=inst.name,
    )


def instantiate(inst, fmu, log_callback) -> Any:
    """``fmiInstantiateSlave``: the component (``inst.callbacks`` keeps the callback structure alive)."""
    info = inst.info
    cb1 = fmi1CallbackFunctions()
    cb1.logger, cb1.allocateMemory, cb1.freeMemory = log_callback, _ALLOCATE1, _FREE1
    inst.callbacks = cb1
    f = getattr(fmu.dll, info.model_identifier + "_fmiInstantiateSlave")
    return f(
        inst.name.encode("utf-8"),
        info.guid.encode("utf-8"),
        inst.unzip_dir.resolve().as_uri().encode("utf-8"),
        b"application/x-fmu-sharedlibrary",
        0.0,
        b"\x00",
        b"\x00",
        cb1,
        b"\x01",
    )


def bind(inst, lib) -> None:
    """The master's calls (``inst.fn``) as adapters of the FMI 1.0 functions, and the raw getters/setters."""
    mid = inst.info.model_identifier + "_fmi"
    vp, u8, d = ctypes.c_void_p, ctypes.c_uint8, c_double
    init = inst.function(lib, mid + "InitializeSlave", [vp, d, u8, d], c_int)  # fmpy 0.3.32 says char*
    do_step = inst.function(lib, mid + "DoStep", [vp, d, d, u8], c_int)

    def setup(c, tol_defined, tol, t0, stop_defined, stop):
        inst.experiment = (t0, stop)
        return 0

    def enter(c):
        return init(c, inst.experiment[0], 1, inst.experiment[1])

    fns: dict[str, Callable] = {
        "fmi2SetupExperiment": setup,
        "fmi2EnterInitializationMode": enter,
        "fmi2ExitInitializationMode": lambda c: 0,
        "fmi2Terminate": inst.function(lib, mid + "TerminateSlave", restype=c_int),
        "fmi2Reset": inst.function(lib, mid + "ResetSlave", restype=c_int),
        "fmi2FreeInstance": inst.function(lib, mid + "FreeSlaveInstance", restype=None),
        "fmi2DoStep": do_step,
    }
    inst.names = {
        "fmi2SetupExperiment": "(none in FMI 1.0)",
        "fmi2EnterInitializationMode": "fmiInitializeSlave",
        "fmi2ExitInitializationMode": "(none in FMI 1.0)",
        "fmi2Terminate": "fmiTerminateSlave",
        "fmi2Reset": "fmiResetSlave",
        "fmi2FreeInstance": "fmiFreeSlaveInstance",
        "fmi2DoStep": "fmiDoStep",
    }
    for family in ("Real", "Integer", "fmi1Boolean", "String"):
        base = FAMILY_SYMBOL.get(family, family)
        for op in ("Get", "Set"):
            argtypes = None
            if family == "fmi1Boolean":
                argtypes = [vp, ctypes.POINTER(c_uint), ctypes.c_size_t, ctypes.POINTER(u8)]
            f = inst.function(lib, f"{mid}{op}{base}", argtypes, c_int)
            f.__name__ = f"fmi{op}{base}"
            inst.raw[f"{op}{family}"] = f
            fns[f"fmi2{op}{family}"] = f
            inst.names[f"fmi2{op}{family}"] = f"fmi{op}{base}"
    inst.fn = fns
