"""FMI 3.0 FMU class of the reduced heading plant (auvcosim.models.heading), served through pythonfmu3.

The model, its parameters and its checks are those of the FMI 2.0 FMU ``fmus/plant/AuvHeadingPlant.py``
(bundled as ``auvcosim.fmus2.AuvHeadingPlant``, a package that exists only inside the FMI 3.0 FMU,
src/auvcosim/build3.py); the FMI 3.0 interface is src/auvcosim/fmi3/adapter.py.
"""

from auvcosim.fmi3 import adapter as _adapter
from auvcosim.fmus2 import AuvHeadingPlant as _fmi2


class AuvHeadingPlant(_adapter.Fmi3Slave):
    """AuvHeadingPlant as an FMI 3.0 Co-Simulation FMU."""

    FMI2 = _fmi2.AuvHeadingPlant
    description = _fmi2.AuvHeadingPlant.description
    VARIABLES = _adapter.variables(FMI2, ())
