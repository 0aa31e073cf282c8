"""FMI 3.0 Co-Simulation: instantiate without event mode or early return and adapt the FMI 3.0 functions
to the master's FMI 2.0-shaped calls (``nValues``, doStep's out-parameters, terminateSimulation;
docs/master.md, "FMI versions").
"""

from __future__ import annotations

import ctypes
import os
from collections.abc import Callable
from typing import Any

from fmpy.fmi3 import FMU3Slave, fmi3IntermediateUpdateCallback, fmi3LogMessageCallback

from .fmitypes import CTYPES, FAMILY_SYMBOL, TERMINATE_REQUESTED

__all__ = ["bind", "instantiate", "load", "logger_callback", "accessor"]

_NO_INTERMEDIATE_UPDATE = fmi3IntermediateUpdateCallback()  # NULL

INSTANTIATE = "fmi3InstantiateCoSimulation"


def logger_callback(on_log) -> Any:
    """``on_log(env, instance_name, status, category, message)`` as an fmi3LogMessageCallback
    (which passes no instance name)."""

    def on_log3(env, status, category, message):
        on_log(env, None, status, category, message)

    return fmi3LogMessageCallback(on_log3)


def load(inst) -> Any:
    """fmpy's FMU3Slave of ``inst`` (loads the shared library)."""
    info = inst.info
    return FMU3Slave(
        guid=info.guid,
        unzipDirectory=str(inst.unzip_dir),
        modelIdentifier=info.model_identifier,
        instanceName=inst.name,
    )


def instantiate(inst, fmu, log_callback) -> Any:
    """``fmi3InstantiateCoSimulation``: the component (``inst.callbacks`` keeps the callback alive)."""
    inst.callbacks = log_callback
    resources = os.path.join(str(inst.unzip_dir), "resources") + os.sep
    return fmu.dll.fmi3InstantiateCoSimulation(
        inst.name.encode("utf-8"),
        inst.info.guid.encode("utf-8"),
        resources.encode("utf-8"),
        False,
        True,
        False,
        False,
        None,
        0,
        ctypes.c_void_p(inst.index + 1),
        log_callback,
        _NO_INTERMEDIATE_UPDATE,
    )


def bind(inst, lib) -> None:
    """The master's calls (``inst.fn``) as adapters of the FMI 3.0 functions, and the raw getters/setters."""
    enter = inst.function(lib, "fmi3EnterInitializationMode")
    do_step = inst.function(lib, "fmi3DoStep")
    event, terminate, early, last = inst.flags3
    e_ref, t_ref, r_ref, l_ref = (
        ctypes.byref(event),
        ctypes.byref(terminate),
        ctypes.byref(early),
        ctypes.byref(last),
    )

    def setup(c, tol_defined, tol, t0, stop_defined, stop):
        inst.experiment = (t0, stop)
        return 0

    def enter_init(c):
        return enter(c, False, 0.0, inst.experiment[0], True, inst.experiment[1])

    def step3(c, t, h, flag):
        status = do_step(c, t, h, True, e_ref, t_ref, r_ref, l_ref)
        if status <= 1 and terminate.value:
            return TERMINATE_REQUESTED
        return status

    step3.__name__ = "fmi3DoStep"
    fns: dict[str, Callable] = {
        "fmi2SetupExperiment": setup,
        "fmi2EnterInitializationMode": enter_init,
        "fmi2ExitInitializationMode": inst.function(lib, "fmi3ExitInitializationMode"),
        "fmi2Terminate": inst.function(lib, "fmi3Terminate"),
        "fmi2Reset": inst.function(lib, "fmi3Reset"),
        "fmi2FreeInstance": inst.function(lib, "fmi3FreeInstance"),
        "fmi2DoStep": step3,
    }
    inst.names = {
        "fmi2SetupExperiment": "(none in FMI 3.0)",
        "fmi2EnterInitializationMode": "fmi3EnterInitializationMode",
        "fmi2ExitInitializationMode": "fmi3ExitInitializationMode",
        "fmi2Terminate": "fmi3Terminate",
        "fmi2Reset": "fmi3Reset",
        "fmi2FreeInstance": "fmi3FreeInstance",
        "fmi2DoStep": "fmi3DoStep",
    }
    for family in [f for f in CTYPES if f[0].isupper() and f not in ("Real", "Integer", "Boolean", "String")] + [
        "fmi3Boolean",
        "fmi3String",
    ]:
        base = FAMILY_SYMBOL.get(family, family)
        for op in ("Get", "Set"):
            f = inst.function(lib, f"fmi3{op}{base}")
            inst.raw[f"{op}{family}"] = f
            inst.names[f"fmi2{op}{family}"] = f"fmi3{op}{base}"
    inst.fn = fns


def accessor(inst, op: str, family: str, n_values: int) -> Callable:
    """``f(c, vr, nvr, values)`` getting or setting ``family``, with FMI 3.0's ``nValues`` bound in."""
    raw = inst.raw[f"{op}{family}"]

    def call(c, vr, nvr, values, _f=raw, _n=n_values):
        return _f(c, vr, nvr, values, _n)

    call.__name__ = inst.names[f"fmi2{op}{family}"]
    return call
