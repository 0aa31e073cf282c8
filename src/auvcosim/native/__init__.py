"""Native (C99) twins of the pure models in :mod:`auvcosim.models`, and their compiler driver.

``models/<model>.c`` (with ``<model>.h``) is one model, written to read like its Python twin
equation by equation and to perform the same floating-point operations in the same order, so that
back-to-back tests can demand bit-for-bit equality (``tests/native``). Every public C symbol of a
model is prefixed with the model's name (``heading_``, ``actuator_``, ``controller_``, ``sixdof_``,
``guidance_``).

:func:`compile_library` builds them with IEEE semantics: no fast-math, no contraction of a*b+c
into a fused multiply-add, SSE2 arithmetic on x86-64, and the libm functions the Python models
call (``math.sin`` is the C library's ``sin``).
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

HERE = Path(__file__).resolve().parent
MODELS = HERE / "models"

#: flags that keep C arithmetic identical to CPython's float arithmetic (IEEE 754 binary64, round
#: to nearest, every operation rounded on its own)
IEEE_FLAGS = ["-std=c99", "-O2", "-g0", "-fno-fast-math", "-ffp-contract=off", "-fno-strict-aliasing"]
X86_64_FLAGS = ["-msse2", "-mfpmath=sse"]


class NativeBuildError(RuntimeError):
    """The native models cannot be compiled; the message names the compiler and the reason."""


def model_sources() -> list[Path]:
    """Every model source file, in name order."""
    return sorted(MODELS.glob("*.c"))


def compiler() -> str:
    """The C compiler: ``$CC`` if set, else ``cc`` or ``gcc`` on PATH."""
    for cand in (os.environ.get("CC"), "cc", "gcc"):
        if cand and shutil.which(cand):
            return shutil.which(cand) or cand
    raise NativeBuildError("no C compiler found ($CC, cc or gcc on PATH); Debian: apt-get install gcc")


def compile_library(out: Path, sources: list[Path] | None = None, extra: list[str] | None = None) -> Path:
    """Compile ``sources`` (default: every model) into the shared library ``out`` and return it."""
    sources = model_sources() if sources is None else sources
    cmd = [compiler(), *IEEE_FLAGS]
    if os.uname().machine in ("x86_64", "AMD64"):
        cmd += X86_64_FLAGS
    cmd += ["-fPIC", "-shared", "-I", str(MODELS), *(str(s) for s in sources), "-o", str(out), "-lm", *(extra or [])]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise NativeBuildError(f"{Path(cmd[0]).name} failed (exit {proc.returncode}): {proc.stderr.strip()[:2000]}")
    return out
