"""auvcosim: FMI 2.0 co-simulation components for AUV attitude control.

Layers (each importable on its own):

``auvcosim.models``
    The paper's equations as pure Python (standard library only). These modules are
    bundled into the FMUs and must run in a bare CPython 3.9+ interpreter.
``auvcosim.fmi``
    The thin pythonfmu glue shared by the three FMU classes under ``fmus/``.
``auvcosim.master``
    A generic FMI 2.0 co-simulation master for SSP systems, built on fmpy.
"""

__version__ = "0.1.0"
