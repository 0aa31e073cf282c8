"""Generic FMI 2.0 co-simulation master for SSP systems, built on fmpy.

It runs any SSP 1.0 system of FMI 2.0 Co-Simulation FMUs with a fixed base
step, Gauss-Seidel or Jacobi communication and per-component step sizes; it
knows nothing about what the FMUs model.

- :func:`load_system` reads and checks a system (:mod:`.system`);
- :func:`simulate` runs it (:mod:`.engine`, timing semantics there);
- :class:`Result` holds the recorded values (:mod:`.result`, CSV format there);
- :class:`InvalidSystemError` lists every problem found before a run;
  :class:`SimulationError` reports a failed run with its partial result.
"""

from .engine import simulate
from .errors import InvalidSystemError, SimulationError
from .result import Result
from .ssd import System
from .system import load_system

__all__ = ["load_system", "simulate", "Result", "System", "InvalidSystemError", "SimulationError"]
