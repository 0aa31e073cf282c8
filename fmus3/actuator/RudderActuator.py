"""FMI 3.0 FMU class of the rudder actuator (auvcosim.models.actuator), served through pythonfmu3.

The model, its parameters and its checks are those of the FMI 2.0 FMU ``fmus/actuator/RudderActuator.py``
(bundled as ``auvcosim.fmus2.RudderActuator``, a package that exists only inside the FMI 3.0 FMU,
src/auvcosim/build3.py); the FMI 3.0 interface is src/auvcosim/fmi3/adapter.py.
"""

from auvcosim.fmi3 import adapter as _adapter
from auvcosim.fmus2 import RudderActuator as _fmi2


class RudderActuator(_adapter.Fmi3Slave):
    """RudderActuator as an FMI 3.0 Co-Simulation FMU."""

    FMI2 = _fmi2.RudderActuator
    description = _fmi2.RudderActuator.description
    # the four fin deflections fin1..fin4 of the FMI 2.0 FMU as one Float64[4] (value reference 11)
    ARRAYS = (
        (
            "fin",
            "Fin deflections [fin 1, fin 2, fin 3, fin 4] (the 'x' layout's X-fin deflections with layout = 1; "
            "see the fin table in the documentation)",
            ("fin1", "fin2", "fin3", "fin4"),
        ),
    )
    VARIABLES = _adapter.variables(FMI2, ARRAYS)
