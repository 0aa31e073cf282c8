"""Helpers of the native-FMU tests: the build tree, bit-for-bit comparison with a precise report."""

import shutil
from pathlib import Path

import numpy as np

NATIVE = ("AuvHeadingPlant", "RudderActuator", "AttitudeController", "Auv6DofPlant", "ClimbGuidance")


def build_native_tree(fmu_dir, ssp_dir, out):
    """``out/{fmus,ssp,fmus3}`` copied from the session's build, ``out/native/...`` built from them."""
    from auvcosim.native.build import build_native

    out = Path(out)
    shutil.copytree(fmu_dir, out / "fmus")
    shutil.copytree(ssp_dir, out / "ssp")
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
