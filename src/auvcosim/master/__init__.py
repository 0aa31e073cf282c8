"""Generic co-simulation master for SSP systems, built on fmpy.

It runs any SSP 1.0 system of FMI 1.0, 2.0 and 3.0 Co-Simulation FMUs with a fixed base
step, Gauss-Seidel or Jacobi communication and per-component step sizes; it
knows nothing about what the FMUs model.

- :func:`load_system` reads and checks a system (:mod:`.system`);
- :class:`Simulator` opens it once and runs it many times, reusing the FMU
  instances (:mod:`.simulator`); :func:`simulate` is one Simulator, one run
  (:mod:`.engine`; what a run does, its timing semantics and the layout of this
  package: docs/master.md);
- observers watch a run while it goes (:mod:`.observers`): :class:`Metrics`,
  :class:`MemoryRecorder`, :class:`CsvRecorder`, or your own :class:`Observer`;
- :class:`Result` holds the recorded values (:mod:`.result`, CSV format there);
- :class:`InvalidSystemError` lists every problem found before a run;
  :class:`SimulationError` reports a failed run with its partial result.
"""

from .errors import InvalidSystemError, SimulationError, SimulationTimeout
from .observers import CsvRecorder, EnvelopeRecorder, MemoryRecorder, Metrics, Observer, RunInfo, RunOutcome
from .result import Result
from .signals import Interrupted, Terminated
from .simulator import Simulator, simulate
from .ssd import System
from .system import load_system

__all__ = [
    "CsvRecorder",
    "EnvelopeRecorder",
    "Interrupted",
    "InvalidSystemError",
    "MemoryRecorder",
    "Metrics",
    "Observer",
    "Result",
    "RunInfo",
    "RunOutcome",
    "SimulationError",
    "SimulationTimeout",
    "Simulator",
    "System",
    "Terminated",
    "load_system",
    "simulate",
]
