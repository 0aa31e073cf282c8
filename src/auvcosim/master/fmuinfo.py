"""What the master needs to know about an FMU, read from its modelDescription.xml.

The description is read by :func:`fmpy.read_model_description` after the file
has passed :func:`auvcosim.master.xmlsafe.parse_xml` (no DOCTYPE, no entities).

Direct feedthrough
------------------
``ModelStructure/Outputs/Unknown`` gives, for each output, the variables it
depends on. Following FMI 2.0: a missing ``dependencies`` attribute means the
output may depend on every input; an empty string means it depends on none.
Only dependencies on variables with causality ``input`` matter to the master.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import fmpy
from fmpy import read_model_description

from .xmlsafe import parse_xml

__all__ = ["Variable", "FmuInfo", "read_fmu_info"]


@dataclass(frozen=True)
class Variable:
    """One scalar variable of an FMU.

    Attributes
    ----------
    name : str
    value_reference : int
    type : str
        ``Real``, ``Integer``, ``Boolean``, ``String`` or ``Enumeration``.
    causality, variability, initial : str or None
        As in the modelDescription (FMI defaults applied for causality and
        variability: ``local`` and ``continuous``/``discrete``).
    start : str or None
        Start value as written in the XML.
    unit : str or None
        The variable's unit (or its declared type's).
    min, max : float or None
    """

    name: str
    value_reference: int
    type: str
    causality: str
    variability: str
    initial: str | None = None
    start: str | None = None
    unit: str | None = None
    min: float | None = None
    max: float | None = None


@dataclass
class FmuInfo:
    """Summary of one FMU's modelDescription.xml.

    Attributes
    ----------
    path : Path
        The ``.fmu`` file.
    model_identifier, guid, fmi_version : str
    variables : dict of str to Variable
        In value-reference order of the XML.
    output_dependencies : dict of str to frozenset of str or None
        Output name -> names of the inputs it depends on; None means "may
        depend on all inputs" (no ``dependencies`` attribute).
    can_handle_variable_step : bool
    only_one_per_process : bool
    """

    path: Path
    model_identifier: str
    guid: str
    fmi_version: str
    variables: dict[str, Variable] = field(default_factory=dict)
    output_dependencies: dict[str, frozenset[str] | None] = field(default_factory=dict)
    can_handle_variable_step: bool = True
    only_one_per_process: bool = False

    def inputs(self) -> list[Variable]:
        """Variables with causality input."""
        return [v for v in self.variables.values() if v.causality == "input"]

    def outputs(self) -> list[Variable]:
        """Variables with causality output."""
        return [v for v in self.variables.values() if v.causality == "output"]

    def depends_on(self, output: str) -> frozenset[str]:
        """Inputs that ``output`` depends on directly (all inputs if undeclared)."""
        deps = self.output_dependencies.get(output)
        if deps is None:
            return frozenset(v.name for v in self.inputs())
        return deps


def _num(text) -> float | None:
    if text is None:
        return None
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def read_fmu_info(fmu: Path, unzip_dir: Path, label: str, problems: list[str]) -> FmuInfo | None:
    """Read an extracted FMU's description.

    Parameters
    ----------
    fmu : Path
        The ``.fmu`` file (for messages and :attr:`FmuInfo.path`).
    unzip_dir : Path
        Where it was extracted.
    label : str
        How problems name it, e.g. ``"component 'plant'"``.
    problems : list of str
        Appended to when the FMU cannot be used by this master (not FMI 2.0,
        no Co-Simulation interface, no binary for this platform, unreadable
        XML).

    Returns
    -------
    FmuInfo or None
    """
    xml = unzip_dir / "modelDescription.xml"
    if parse_xml(xml, f"{label}: file '{fmu.name}/modelDescription.xml'", problems) is None:
        return None
    try:
        md = read_model_description(str(xml), validate=False)
    except Exception as exc:  # fmpy raises bare Exception for invalid descriptions
        problems.append(f"{label}: modelDescription.xml of '{fmu.name}' cannot be read ({exc})")
        return None
    if md.fmiVersion != "2.0":
        problems.append(f"{label}: '{fmu.name}' is FMI {md.fmiVersion}; only FMI 2.0 is supported")
        return None
    cs = md.coSimulation
    if cs is None:
        problems.append(f"{label}: '{fmu.name}' has no Co-Simulation interface")
        return None
    binary = unzip_dir / "binaries" / fmpy.platform / (cs.modelIdentifier + fmpy.sharedLibraryExtension)
    if not binary.is_file():
        problems.append(f"{label}: '{fmu.name}' has no binary for platform {fmpy.platform}")
        return None
    variables: dict[str, Variable] = {}
    for v in md.modelVariables:
        declared = v.declaredType
        unit = v.unit or (declared.unit if declared is not None else None)
        variables[v.name] = Variable(
            name=v.name,
            value_reference=int(v.valueReference),
            type=v.type,
            causality=v.causality or "local",
            variability=v.variability or ("continuous" if v.type == "Real" else "discrete"),
            initial=v.initial,
            start=v.start,
            unit=unit,
            min=_num(v.min if v.min is not None else getattr(declared, "min", None)),
            max=_num(v.max if v.max is not None else getattr(declared, "max", None)),
        )
    inputs = {n for n, v in variables.items() if v.causality == "input"}
    deps: dict[str, frozenset[str] | None] = {v.name: None for v in variables.values() if v.causality == "output"}
    for unknown in md.outputs:
        if unknown.dependencies is None:
            deps[unknown.variable.name] = None
        else:
            deps[unknown.variable.name] = frozenset(d.name for d in unknown.dependencies if d.name in inputs)
    return FmuInfo(
        path=fmu,
        model_identifier=cs.modelIdentifier,
        guid=md.guid,
        fmi_version=md.fmiVersion,
        variables=variables,
        output_dependencies=deps,
        can_handle_variable_step=bool(cs.canHandleVariableCommunicationStepSize),
        only_one_per_process=bool(cs.canBeInstantiatedOnlyOncePerProcess),
    )
