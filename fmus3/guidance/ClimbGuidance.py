"""FMI 3.0 FMU class of the climb guidance (auvcosim.models.guidance), served through pythonfmu3.

The model, its parameters and its checks are those of the FMI 2.0 FMU ``fmus/guidance/ClimbGuidance.py``
(bundled as ``auvcosim.fmus2.ClimbGuidance``, a package that exists only inside the FMI 3.0 FMU,
src/auvcosim/build3.py); the FMI 3.0 interface is src/auvcosim/fmi3/adapter.py.
"""

from auvcosim.fmi3 import adapter as _adapter
from auvcosim.fmus2 import ClimbGuidance as _fmi2


class ClimbGuidance(_adapter.Fmi3Slave):
    """ClimbGuidance as an FMI 3.0 Co-Simulation FMU."""

    FMI2 = _fmi2.ClimbGuidance
    description = _fmi2.ClimbGuidance.description
    VARIABLES = _adapter.variables(FMI2, ())
