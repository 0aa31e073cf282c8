"""Helpers of the native-FMU tests: the build tree, bit-for-bit comparison with a precise report."""

import shutil
from pathlib import Path

import numpy as np

NATIVE = ("AuvHeadingPlant", "RudderActuator", "AttitudeController", "Auv6DofPlant", "ClimbGuidance")


def build_native_tree(fmu_dir, ssp_dir, out, fmi3_build=None):
    """``out/{fmus,ssp}`` copied from the session's build and ``out/native/{fmus,ssp}`` built from them as
    ``build_fmus.py`` does; ``out/fmus3`` and ``out/native/fmus3`` copied from ``fmi3_build`` (the output
    of the session's ``build_fmus.py --fmi 3``) or else built here (pythonfmu3, then native)."""
    from auvcosim.build3 import build_all3
    from auvcosim.native.build import build_native

    out = Path(out)
    shutil.copytree(fmu_dir, out / "fmus")
    shutil.copytree(ssp_dir, out / "ssp")
    if fmi3_build is not None:
        shutil.copytree(Path(fmi3_build) / "fmus3", out / "fmus3")
        shutil.copytree(Path(fmi3_build) / "native" / "fmus3", out / "native" / "fmus3")
        build_native(out, log=lambda *a: None, versions=(2,))
    else:
        build_all3(out / "fmus3", log=lambda *a: None)
        build_native(out, log=lambda *a: None)
    return out


def first_difference(names, a, b, time=None):
    """None when every column of ``a`` and ``b`` (mappings name -> array) is equal bit for bit (NaN equal
    to NaN), else a message naming the first differing variable, its step and both values."""
    for name in names:
        x = np.asarray(a[name], dtype=float)
        y = np.asarray(b[name], dtype=float)
        if x.shape != y.shape:
            return f"{name}: {x.shape[0]} rows against {y.shape[0]}"
        same = (x.view(np.uint64) == y.view(np.uint64)) | (np.isnan(x) & np.isnan(y))
        if not same.all():
            i = int(np.argmin(same))
            at = f" (t = {time[i]!r} s)" if time is not None else ""
            return f"{name} differs first at step {i}{at}: {x[i]!r} against {y[i]!r} (hex {x[i].hex()} / {y[i].hex()})"
    return None


# ---------------------------------------------------------------------------- one FMU, call by call


class Driver:
    """One FMI 2.0 instance through fmpy's FMU2Slave that records, for every call, its status and the
    messages the FMU logged during it (status, text), and never raises for an FMI status."""

    def __init__(self, unzipdir, name="inst", logging_on=True):
        from fmpy import read_model_description
        from fmpy.fmi2 import (
            FMU2Slave,
            calloc,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
            fmi2StepFinishedTYPE,
            free,
        )

        self.md = read_model_description(unzipdir)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.log = []

        def logger(env, instance, status, category, message):
            self.log.append((int(status), message.decode("utf-8", "replace").replace("%%", "%")))

        self._logger = fmi2CallbackLoggerTYPE(logger)  # kept alive as long as the instance
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = self._logger
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._callbacks.stepFinished = fmi2StepFinishedTYPE()
        self._callbacks.componentEnvironment = None
        self.fmu = FMU2Slave(
            guid=self.md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate(loggingOn=logging_on, callbacks=self._callbacks)

    def call(self, fn, *args):
        """(status, value, messages logged during the call)."""
        from fmpy.fmi1 import FMICallException

        start = len(self.log)
        try:
            value, status = getattr(self.fmu, fn)(*args), 0
        except FMICallException as exc:
            value, status = None, exc.status
        return status, value, self.log[start:]

    def set(self, name, value):
        var = self.vars[name]
        fn = {"Real": "setReal", "Integer": "setInteger", "Boolean": "setBoolean"}[var.type]
        conv = {"Real": float, "Integer": int, "Boolean": bool}[var.type]
        return self.call(fn, [var.valueReference], [conv(value)])

    def get_reals(self, names):
        return self.call("getReal", [self.vars[n].valueReference for n in names])

    def free(self):
        try:
            self.fmu.freeInstance()
        except Exception:
            pass


def effective(status, messages):
    """The status a call of a pythonfmu FMU means: pythonfmu can only return fmi2OK for a refusal its
    Python code logs with status Error (the C layer under it is being taught to pass it on as fmi2Error),
    so an fmi2OK call that logged an error counts as fmi2Error; any other status is taken as returned."""
    if status == 0 and any(s >= 3 for s, _ in messages):
        return 3
    return status


def pack_system(native_dir, system, fmi3=None, native=None, out_name=None):
    """Pack ``system`` (heading or climb) with the components ``native`` (None: all) taken from the
    native FMUs and ``fmi3`` (None: none, "all": all) as FMI 3.0 FMUs; the path of the .ssp."""
    import dataclasses

    from auvcosim.build import systems
    from auvcosim.native.build import native_id
    from auvcosim.systems.fmi3 import with_fmi3
    from auvcosim.systems.sspwriter import pack_ssp

    spec = systems()[system]
    chosen = {c.name for c in spec.components} if native is None else set(native)
    comps = [
        dataclasses.replace(c, fmu=f"{native_id(Path(c.fmu).stem)}.fmu") if c.name in chosen else c
        for c in spec.components
    ]
    spec = dataclasses.replace(spec, components=comps)
    if fmi3 is not None:
        spec = with_fmi3(spec, spec.name, None if fmi3 == "all" else fmi3)
    folder = Path(native_dir) / "mixed"
    folder.mkdir(exist_ok=True)
    fmus = {2: folder / "fmus2", 3: folder / "fmus3"}
    for version, sub in ((2, "fmus"), (3, "fmus3")):
        fmus[version].mkdir(exist_ok=True)
        for src in (Path(native_dir) / sub, Path(native_dir) / "native" / sub):
            for f in src.glob("*.fmu") if src.is_dir() else ():
                if not (fmus[version] / f.name).exists():
                    shutil.copy(f, fmus[version] / f.name)
    return pack_ssp(spec, fmus, folder / f"{out_name or system}.ssp")
