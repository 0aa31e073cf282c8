"""The systems with FMI 3.0 components: the heading and climb systems of FMI 3.0 FMUs, and mixed ones.

Each is the FMI 2.0 system (:mod:`.heading`, :mod:`.climb`) with some or all components taken
from the FMI 3.0 FMUs (``build/fmus3``, packed as ``resources/fmi3/<id>.fmu``): the same
connections, parameter sets, step sizes and default variant, so the same parameters give the same
system. Their connectors are all scalar, so they stay SSP 1.0 documents (the FMI 3.0 Float64
connectors written ``ssc:Real``; see :mod:`.sspwriter` and ``docs/fmi3.md``).

    heading3       plant, actuator, controller: FMI 3.0
    climb3         plant, actuator, yaw, pitch, guidance: FMI 3.0
    heading-mixed  plant and controller FMI 3.0, actuator FMI 2.0 (every connection but
                   plant -> controller crosses FMI versions)
    climb-mixed    plant and guidance FMI 3.0; actuator, yaw, pitch FMI 2.0
"""

import dataclasses

from .climb import climb_system
from .heading import heading_system

FMI3_FOLDER = "fmi3"  # FMI 3.0 FMUs are packed as resources/fmi3/<id>.fmu (FMI 2.0 ones: resources/<id>.fmu)

#: system name -> (FMI 2.0 system factory, components taken from the FMI 3.0 FMUs; None = all)
FMI3_SYSTEMS = {
    "heading3": (heading_system, None),
    "climb3": (climb_system, None),
    "heading-mixed": (heading_system, ("plant", "controller")),
    "climb-mixed": (climb_system, ("plant", "guidance")),
}


def with_fmi3(spec, name, components=None, description=None):
    """A copy of the SystemSpec ``spec`` named ``name`` whose ``components`` (None: all) are FMI 3.0 FMUs."""
    chosen = {c.name for c in spec.components} if components is None else set(components)
    unknown = chosen - {c.name for c in spec.components}
    if unknown:
        raise ValueError(f"system {spec.name}: no component {', '.join(sorted(unknown))}")
    comps = [
        dataclasses.replace(c, fmi=3, fmu=f"{FMI3_FOLDER}/{c.fmu}") if c.name in chosen else c for c in spec.components
    ]
    which = "all FMI 3.0" if components is None else "FMI 3.0: " + ", ".join(sorted(chosen))
    return dataclasses.replace(
        spec, name=name, components=comps, description=description or f"{spec.description} ({which})"
    )


def systems3(variants=None):
    """{name: SystemSpec} of every system with FMI 3.0 components (the build packs these into ssp3/)."""
    out = {}
    for name, (factory, comps) in FMI3_SYSTEMS.items():
        out[name] = with_fmi3(factory() if variants is None else factory(variants), name, comps)
    return out
