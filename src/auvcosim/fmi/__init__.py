"""pythonfmu glue shared by the FMU classes (bundled into each FMU with the models).

:mod:`.spec` (standard library only) declares variables and units; :mod:`.base` is the
Fmi2Slave subclass that maps those variables onto a pure model object.
"""
