"""The FMU instances of one Simulator: instantiate or reset them per run, terminate, free, and what may
still be called on them after an FMU failed (docs/master.md, "Instances" and "Failures").
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .errors import SimulationError
from .fmitypes import FMI_ERROR, FMI_FATAL, LOG_LEVELS, STATUS_NAMES
from .fmuinfo import FmuInfo
from .instance import BINDINGS, Instance, is_pythonfmu

__all__ = ["InstancePool", "CALL_CONVENTIONS"]

CALL_CONVENTIONS = ("auto", "release", "hold")

_LEAKED: list[tuple] = []  # instances that may not be freed (fmi2Fatal), kept with their callbacks


def _log_handler(by_env: dict[int, Instance], logger: logging.Logger | None, by_name: dict | None = None):
    """The logger callback of a Simulator: store each message with its component, forward it to ``logger``.

    FMI 2.0 and 3.0 pass our ``componentEnvironment`` (the instance's index + 1) first; FMI 1.0
    passes the component pointer, so the instance is found by its name.
    """

    def on_log(env, instance_name, status, category, message):
        # Called from C: must never raise. The message is the FMU's text as sent; printf
        # arguments cannot be received through ctypes, and fmpy's native formatting proxy
        # crashes on a plain '%' in a message, which pythonfmu FMUs send (see docs/interop.md).
        try:
            inst = by_env.get(env)
            if inst is None and by_name is not None and instance_name:
                inst = by_name.get(instance_name.decode("utf-8", "replace"))
            text = (message or b"").decode("utf-8", "replace")
            cat = (category or b"").decode("utf-8", "replace")
            line = f"{inst.status_name(status) if inst else STATUS_NAMES.get(status, status)} [{cat}] {text}"
            if inst is not None:
                inst.log.append(line)
            if logger is not None:
                name = inst.name if inst is not None else (instance_name or b"?").decode("utf-8", "replace")
                logger.log(LOG_LEVELS.get(status, logging.ERROR), "%s: %s", name, line)
        except Exception:  # noqa: BLE001 - an exception here would be lost inside ctypes
            pass

    return on_log


class InstancePool:
    """The instances of one Simulator, and what may still be called on them."""

    def __init__(
        self,
        names: Sequence[str],
        infos: dict[str, FmuInfo],
        dirs: dict[str, Path],
        logger: logging.Logger | None,
        call: str = "auto",
    ):
        if call not in CALL_CONVENTIONS:
            raise ValueError(f"call = {call!r} is not one of {', '.join(CALL_CONVENTIONS)}")
        self.instances: dict[str, Instance] = {}
        for i, n in enumerate(names):
            holds = call == "hold" or (call == "auto" and is_pythonfmu(dirs[n]))
            self.instances[n] = Instance(i, n, infos[n], dirs[n], holds)
        self.by_env = {inst.index + 1: inst for inst in self.instances.values()}
        # closures over the instances, not over a run: an instance that cannot be freed then keeps
        # only this small mapping alive
        by_name = {inst.name: inst for inst in self.instances.values()}
        self.log_callbacks: dict[str, Any] = {
            "2.0": BINDINGS["2.0"].logger_callback(_log_handler(self.by_env, logger)),
            "1.0": BINDINGS["1.0"].logger_callback(_log_handler(self.by_env, logger, by_name)),
            "3.0": BINDINGS["3.0"].logger_callback(_log_handler(self.by_env, logger)),
        }
        self.dead_fmus: set[Path] = set()  # FMU files that returned fmi2Fatal: no further call at all

    @property
    def usable(self) -> bool:
        return not self.dead_fmus

    def prepare(self, inst: Instance, t0: float) -> None:
        """Bring ``inst`` to the instantiated state: reset it, or instantiate it (again)."""
        inst.log.clear()
        if inst.state in ("initialized", "terminated", "error", "instantiated") and inst.c is not None:
            status = inst.fn["fmi2Reset"](inst.c)
            if status <= 1:
                inst.state = "instantiated"
                return
            inst.log.append(f"master: fmi2Reset returned {STATUS_NAMES.get(status, status)}; instantiating again")
            self._free(inst)
        if inst.state == "none":
            self._instantiate(inst, t0)

    def _instantiate(self, inst: Instance, t0: float) -> None:
        binding = inst.binding
        function = binding.INSTANTIATE
        fmu: Any = None
        try:
            fmu = binding.load(inst)
            component = binding.instantiate(inst, fmu, self.log_callbacks.get(inst.version, self.log_callbacks["2.0"]))
            if not component:
                raise RuntimeError(f"{function} returned NULL")
        except Exception as exc:  # fmpy raises bare Exception when fmi2Instantiate returns NULL
            try:
                if fmu is not None:
                    fmu.freeLibrary()
            except Exception:  # noqa: BLE001
                pass
            inst.fmu = None
            log = list(inst.log)
            tail = f"; FMU log: {' | '.join(log[-3:])}" if log else ""
            raise SimulationError(
                f"component '{inst.name}': {function} failed ({exc}){tail}",
                component=inst.name,
                time=t0,
                fmu_log=log,
            ) from None
        inst.fmu = fmu
        inst.c = component
        inst.bind()
        inst.state = "instantiated"

    def end_run(self, failed: dict[str, int], warnings: list[str]) -> None:
        """After a run: terminate what may be terminated; note FMUs that returned fmi2Fatal."""
        newly_dead = set()
        for name, status in failed.items():
            inst = self.instances[name]
            if status == FMI_FATAL:
                if inst.info.path not in self.dead_fmus:
                    newly_dead.add(inst.info.path)
                self.dead_fmus.add(inst.info.path)
            elif status == FMI_ERROR:
                inst.state = "error"
        for inst in reversed(list(self.instances.values())):
            if inst.info.path in self.dead_fmus:
                if inst.info.path in newly_dead and inst.fmu is not None:
                    warnings.append(f"component '{inst.name}': not freed, its FMU returned fmi2Fatal")
                inst.state = "fatal"
                continue
            if inst.state == "initialized" and inst.c is not None:
                status = inst.fn["fmi2Terminate"](inst.c)
                if status > 1:
                    warnings.append(
                        f"component '{inst.name}': fmi2Terminate returned {STATUS_NAMES.get(status, status)}"
                    )
                    inst.state = "error"
                else:
                    inst.state = "terminated"

    def close(self) -> list[str]:
        """Free every instance except those of an FMU that returned fmi2Fatal; returns warnings.

        FMI 2.0 (section 2.1.3) forbids any further call to any instance of an FMU after
        fmi2Fatal; pythonfmu FMUs indeed corrupt the heap if freed then. Those instances and
        their library are left loaded for the rest of the process.
        """
        warnings = []
        for inst in reversed(list(self.instances.values())):
            if inst.fmu is None:
                continue
            if inst.info.path in self.dead_fmus:
                warnings.append(f"component '{inst.name}': not freed, its FMU returned fmi2Fatal")  # again
                _LEAKED.append((inst.fmu, inst.callbacks, self.log_callbacks))
                inst.fmu = None
                inst.c = None
                continue
            self._free(inst, warnings)
        return warnings

    def _free(self, inst: Instance, warnings: list[str] | None = None) -> None:
        fmu = inst.fmu
        try:
            if inst.c is not None:
                inst.fn["fmi2FreeInstance"](inst.c)
        except Exception as exc:  # noqa: BLE001 - free the others whatever happens
            if warnings is not None:
                warnings.append(f"component '{inst.name}': freeing failed ({exc!r})")
        finally:
            inst.c = None
            inst.fn = {}
            try:
                if fmu is not None:
                    fmu.freeLibrary()
            except Exception:  # noqa: BLE001
                pass
            inst.fmu = None
            inst.state = "none"
