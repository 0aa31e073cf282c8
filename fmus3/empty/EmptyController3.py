"""An FMI 3.0 FMU with the controller's width and no model: 6 Float64 inputs, 17 Float64 outputs.

The floor of our FMI 3.0 adapter's per-step cost (``benchmarks/bench_fmi3.py``) and the FMU the
FMI 3.0 build tests use; not one of the product FMUs (``auvcosim.build3.EXTRA_SOURCES``). The build
points the ``auvcosim`` imports at the FMU's bundled copy (src/auvcosim/build3.py).
"""

from auvcosim.fmi3 import slave as _slave
from auvcosim.fmi3 import spec as _spec

Var = _spec.Var
N_IN, N_OUT = 6, 17  # the AttitudeController's inputs and outputs


class EmptyController3(_slave.Fmi3Slave):
    """No dynamics: the outputs keep their initial value 0."""

    description = "Empty FMI 3.0 FMU of the attitude controller's width (benchmark floor; no model)"
    VARIABLES = tuple(Var(f"in{i}", "input", f"Input {i} (unused)", "rad") for i in range(N_IN)) + tuple(
        Var(f"out{i}", "output", f"Output {i} (always 0)", "rad", init_depends=()) for i in range(N_OUT)
    )
