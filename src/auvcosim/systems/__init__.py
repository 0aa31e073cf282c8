"""SSP system descriptions of this project and a small, generic SSP 1.0 writer.

:mod:`.sspwriter` turns a :class:`~.sspwriter.SystemSpec` into ``SystemStructure.ssd`` plus one
``.ssv`` per component and parameter set (the canonical variant bound, the others listed per
component), in the portability profile of ``docs/interop.md`` (literal prefixes ssd/ssc/ssv/osp,
one flat system, typed connectors, OSP step-size annotations), and packs ``.ssp`` archives.
:mod:`.heading` describes the Section 5 heading system and its variants, :mod:`.climb` the
Section 6 climb, :mod:`.fmi3` the systems with FMI 3.0 components.
"""
