"""FMI 3.0 glue (pythonfmu3) shared by the FMI 3.0 FMUs: the counterpart of :mod:`auvcosim.fmi`.

:mod:`.spec` (standard library only) extends the FMI 2.0 variable specification with array
dimensions and maps it onto FMI 3.0 types and value references; :mod:`.description` writes the
FMI 3.0 modelDescription.xml from it (build time); :mod:`.slave` is the pythonfmu3 ``Fmi3Slave``
subclass that serves those variables by value reference without numpy. Facts about pythonfmu3
that shape this package: ``docs/fmi3.md``.
"""
