"""FMI 3.0 FMU class of the 6-DOF plant (auvcosim.models.sixdof), served through pythonfmu3.

The model, its parameters and its checks are those of the FMI 2.0 FMU ``fmus/plant6dof/Auv6DofPlant.py``
(bundled as ``auvcosim.fmus2.Auv6DofPlant``, a package that exists only inside the FMI 3.0 FMU,
src/auvcosim/build3.py); the FMI 3.0 interface is src/auvcosim/fmi3/adapter.py.
"""

from auvcosim.fmi3 import adapter as _adapter
from auvcosim.fmus2 import Auv6DofPlant as _fmi2


class Auv6DofPlant(_adapter.Fmi3Slave):
    """Auv6DofPlant as an FMI 3.0 Co-Simulation FMU."""

    FMI2 = _fmi2.Auv6DofPlant
    description = _fmi2.Auv6DofPlant.description
    VARIABLES = _adapter.variables(FMI2, ())
