"""FMI 3.0 glue (pythonfmu3) shared by the FMI 3.0 FMUs: the counterpart of :mod:`auvcosim.fmi`.

:mod:`.spec` (standard library only) extends the FMI 2.0 variable specification with array
dimensions and maps it onto FMI 3.0 types and value references; :mod:`.description` writes the
FMI 3.0 modelDescription.xml from it (build time); :mod:`.adapter` serves an FMI 2.0 FMU class of
:mod:`auvcosim.fmi` (model, checks, error policy, state) as a pythonfmu3 ``Fmi3Slave`` (the five
model FMUs); :mod:`.slave` is a pythonfmu3 ``Fmi3Slave`` subclass that serves a specification by
value reference without numpy (the empty FMU). Facts about pythonfmu3
that shape this package: ``docs/fmi3.md``.
"""
