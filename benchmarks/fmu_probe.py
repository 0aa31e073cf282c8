"""What the benchmarks share about an instance of our FMUs: which path of the C layer it takes.

``fast_path(on)`` sets ``AUVCOSIM_FMU_FAST`` (read by the C layer at fmi2Instantiate and fmi2Reset)
for the FMUs instantiated inside it; :func:`instantiate_traced` instantiates one and says whether
the layer put it on its fast path (fmi2DoStep and fmi2Get/SetReal reading and writing the Python
instance's values directly, see src/auvcosim/native/fmi/backend_python.c).
"""

import os
import sys
import tempfile


class fast_path:
    """``with fast_path(False):`` FMUs instantiated inside have their methods called by name
    (``AUVCOSIM_FMU_FAST=0``, read by the C layer at fmi2Instantiate and fmi2Reset)."""

    def __init__(self, on: bool):
        self.on = on

    def __enter__(self):
        self.old = os.environ.get("AUVCOSIM_FMU_FAST")
        os.environ["AUVCOSIM_FMU_FAST"] = "1" if self.on else "0"

    def __exit__(self, *exc):
        if self.old is None:
            os.environ.pop("AUVCOSIM_FMU_FAST", None)
        else:
            os.environ["AUVCOSIM_FMU_FAST"] = self.old


def instantiate_traced(fmu):
    """``fmu.instantiate()`` with the C layer's trace on (AUVCOSIM_FMU_TRACE=1, on stderr, captured
    here): 1 if the layer put the instance on its fast path, else 0."""
    old = os.environ.get("AUVCOSIM_FMU_TRACE")
    os.environ["AUVCOSIM_FMU_TRACE"] = "1"
    with tempfile.TemporaryFile() as f:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(f.fileno(), 2)
        try:
            fmu.instantiate()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            if old is None:
                del os.environ["AUVCOSIM_FMU_TRACE"]
            else:
                os.environ["AUVCOSIM_FMU_TRACE"] = old
        f.seek(0)
        return int(b": fast path on" in f.read())
