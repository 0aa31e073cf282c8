"""What the master needs to know about an FMU, read from its modelDescription.xml.

The description is read by :func:`fmpy.read_model_description` after the file
has passed :func:`auvcosim.master.xmlsafe.parse_xml` (no DOCTYPE, no entities)
and :func:`fmi_version_problem`, the one place that decides which FMI versions
this master runs (FMI 1.0, 2.0 and 3.0 Co-Simulation). Before a
component is accepted, :func:`read_fmu_info` also checks what the FMU needs to
be instantiated: a guid, a Co-Simulation interface, a model identifier that is
a C identifier, and a binary for this platform whose header is that of a
shared library for it.

Direct feedthrough
------------------
``ModelStructure/Outputs/Unknown`` gives, for each output, the variables it
depends on. Following FMI 2.0: a missing ``dependencies`` attribute means the
output may depend on every input; an empty string means it depends on none.
Only dependencies on variables with causality ``input`` matter to the master.
FMI 1.0 Co-Simulation declares no dependencies (fmpy reads none): every output
counts as depending on every input. FMI 3.0 declares them as FMI 2.0 does.

Types and arrays (FMI 3.0)
--------------------------
:attr:`Variable.type` is the type *class* the SSP and the checks use: ``Real``
(FMI 3.0 Float64, Float32), ``Integer`` (Int8 ... UInt64), ``Boolean``,
``String``, ``Enumeration``, or ``Binary``/``Clock`` (not supported by the
master); :attr:`Variable.fmi_type` is the type as the FMU declares it. An FMI
3.0 array variable (``Dimension`` elements; fixed sizes only) is listed under
its name with its :attr:`Variable.shape`, and each element is listed too under
the FMI structured name ``name[i]`` (1-based, row-major, ``name[i,j]`` for more
dimensions) with :attr:`Variable.parent` and :attr:`Variable.element` (0-based
flat index). An SSD connector may name either: the whole array (connected to
an array of the same size) or one element (connected to a scalar). Array
elements take part in dependencies through their array.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path

import fmpy
from fmpy import read_model_description
from lxml import etree

from .archive import MODEL_DESCRIPTION, SSD_NAME
from .xmlsafe import one_line, parse_xml

__all__ = [
    "Variable",
    "FmuInfo",
    "read_fmu_info",
    "fmi_version_problem",
    "fmu_schema_problems",
    "SUPPORTED_FMI_VERSIONS",
]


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
    items : tuple of int or None
        The values an Enumeration variable may take (its declared type's items).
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
    items: tuple[int, ...] | None = None
    fmi_type: str = ""
    shape: tuple[int, ...] = ()
    parent: str | None = None
    element: int | None = None
    fmi_version: str = "2.0"

    @property
    def size(self) -> int:
        """Number of values (1 for a scalar or an element, the product of the shape for an array)."""
        n = 1
        for d in self.shape:
            n *= d
        return n


_TYPE_CLASS = {
    "Float64": "Real",
    "Float32": "Real",
    **{t: "Integer" for t in ("Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")},
}


def _element_names(name: str, shape: tuple[int, ...]) -> list[str]:
    """``name[1]``, ``name[2]``, ... (row-major, 1-based; ``name[i,j]`` for two dimensions)."""
    import itertools

    return [f"{name}[{','.join(str(i + 1) for i in idx)}]" for idx in itertools.product(*[range(d) for d in shape])]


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
        """Inputs that ``output`` depends on directly (all inputs if undeclared); arrays with their elements."""
        var = self.variables.get(output)
        if var is not None and var.parent is not None:
            output = var.parent
        deps = self.output_dependencies.get(output)
        if deps is None:
            return frozenset(v.name for v in self.inputs())
        expanded = set(deps)
        for name in deps:
            arr = self.variables.get(name)
            if arr is not None and arr.shape:
                expanded.update(_element_names(name, arr.shape))
        return frozenset(expanded)


def _num(text) -> float | None:
    if text is None:
        return None
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


# --------------------------------------------------------------------------- FMI version (one place)

SUPPORTED_FMI_VERSIONS = ("1.0", "2.0", "3.0")
"""FMI versions this master runs (the only place that says so)."""


def fmi_version_problem(root: etree._Element, shown: str) -> str | None:
    """Why an FMU's ``modelDescription.xml`` root cannot be run by this master, or None.

    The one place that decides which FMI versions are supported
    (:data:`SUPPORTED_FMI_VERSIONS`); an FMI 1.0 or 3.0 FMU is named as such.

    Parameters
    ----------
    root : lxml.etree._Element
        The parsed root element.
    shown : str
        How the text names the FMU, e.g. ``"FMU 'resources/plant.fmu'"``.
    """
    tag = etree.QName(root).localname if isinstance(root.tag, str) else ""
    version = (root.get("fmiVersion") or "").strip()
    if tag != "fmiModelDescription":
        return f"{shown}: {MODEL_DESCRIPTION} has root element '{tag}', not fmiModelDescription"
    if version in SUPPORTED_FMI_VERSIONS:
        return None
    if not version:
        return f"{shown}: {MODEL_DESCRIPTION} has no fmiVersion attribute"
    if re.match(r"^3\.\d", version):  # FMI 3.0.x releases write "3.0", "3.0.1", ...
        return None
    return (
        f"{shown}: fmiVersion '{version}' is not a known FMI version; this master runs FMI "
        f"{', '.join(SUPPORTED_FMI_VERSIONS)} Co-Simulation FMUs"
    )


# --------------------------------------------------------------------------- binaries

_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
# platform -> (magic bytes at offset 0, description); ELF: class 2 = 64-bit, e_machine 62 = x86-64
_BINARY_MAGIC = {"linux64": (b"\x7fELF\x02", "a 64-bit ELF shared library")}
_ELF_MACHINE_X86_64 = 62


def _binary_problem(binary: Path, platform: str) -> str | None:
    """Why ``binary`` is not a shared library this process can load, or None (checked by its header only)."""
    try:
        with open(binary, "rb") as f:
            head = f.read(20)
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})"
    expected = _BINARY_MAGIC.get(platform)
    if expected is None:
        return None if head else "is empty"
    magic, what = expected
    if not head.startswith(magic):
        return f"is not {what}"
    if platform == "linux64" and int.from_bytes(head[18:20], "little") != _ELF_MACHINE_X86_64:
        return "is an ELF library for another processor than x86-64"
    return None


def _md_problems_one_line(problems: list) -> list[str]:
    return [one_line(p) for p in problems]


def fmu_schema_problems(unzip_dir: Path, shown: str) -> list[str]:
    """fmpy's checks of an extracted FMU's model description (:func:`fmpy.validation.validate_fmu`), one line each."""
    from fmpy.validation import validate_fmu

    try:
        found = validate_fmu(str(unzip_dir))
    except Exception as exc:  # noqa: BLE001 - fmpy raises bare Exception for unreadable descriptions
        found = [f"cannot be checked ({exc})"]
    return [f"{shown}: fmpy validate_fmu: {p}" for p in _md_problems_one_line(found)]


# --------------------------------------------------------------------------- reading


def read_fmu_info(
    fmu: Path, unzip_dir: Path, label: str, problems: list[str], shown: str | None = None
) -> FmuInfo | None:
    """Read an extracted FMU's description and check that this master can run it.

    Parameters
    ----------
    fmu : Path
        The ``.fmu`` file (for :attr:`FmuInfo.path`).
    unzip_dir : Path
        Where it was extracted.
    label : str
        How problems name the user of the FMU, e.g. ``"component 'plant'"``.
    problems : list of str
        Appended to (one problem) when the FMU cannot be used by this master:
        no or unreadable ``modelDescription.xml`` (an SSP archive renamed ``.fmu``
        is named as such), not FMI 2.0 (:func:`fmi_version_problem`), no
        Co-Simulation interface, a model identifier that is no C identifier, no
        binary for this platform or one that is no shared library for it,
        duplicate variable names.
    shown : str, optional
        How problems name the file (default its name), e.g. ``resources/plant.fmu``.

    Returns
    -------
    FmuInfo or None
    """
    shown_fmu = f"{label}: FMU '{shown or fmu.name}'"
    xml = unzip_dir / MODEL_DESCRIPTION
    if not xml.is_file():
        if (unzip_dir / SSD_NAME).is_file():
            problems.append(f"{shown_fmu} is an SSP archive (it has {SSD_NAME}), not an FMU")
        else:
            problems.append(f"{shown_fmu} has no {MODEL_DESCRIPTION} at its root; it is not an FMU")
        return None
    root = parse_xml(xml, f"{shown_fmu}: {MODEL_DESCRIPTION}", problems)
    if root is None:
        return None
    version_problem = fmi_version_problem(root, shown_fmu)
    if version_problem:
        problems.append(version_problem)
        return None
    version = (root.get("fmiVersion") or "").strip()
    required = {"1.0": ("modelIdentifier", "guid", "numberOfContinuousStates"), "3.0": ("instantiationToken",)}
    for attribute in required.get("3.0" if version.startswith("3") else version, ()):
        if root.get(attribute) is None:
            problems.append(
                f"{shown_fmu}: {MODEL_DESCRIPTION} (FMI {version}) has no {attribute} attribute, which FMI "
                f"{version} requires"
            )
            return None
    try:
        md = read_model_description(str(xml), validate=False)
    except Exception as exc:  # noqa: BLE001 - fmpy raises bare Exception (and others) for invalid descriptions
        problems.append(f"{shown_fmu}: {MODEL_DESCRIPTION} cannot be read ({type(exc).__name__}: {one_line(exc)})")
        return None
    if not md.guid:
        problems.append(f"{shown_fmu}: {MODEL_DESCRIPTION} has no guid (FMI requires one to instantiate)")
        return None
    cs = md.coSimulation
    if cs is None:
        kind = "a Model Exchange FMU only" if md.modelExchange is not None else "an FMU without Co-Simulation"
        problems.append(f"{shown_fmu} is {kind}; this master runs Co-Simulation FMUs")
        return None
    ident = cs.modelIdentifier or ""
    if not _IDENTIFIER.match(ident):
        problems.append(f"{shown_fmu}: modelIdentifier '{ident}' is not a valid C identifier (FMI 2.0 requires one)")
        return None
    platform = fmpy.platform_tuple if md.fmiVersion.startswith("3") else fmpy.platform  # FMI 3.0: x86_64-linux
    binary = unzip_dir / "binaries" / platform / (ident + fmpy.sharedLibraryExtension)
    if not binary.is_file():
        folder = unzip_dir / "binaries"
        have = sorted(p.name for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []
        listed = f"it has {', '.join(have)}" if have else "it has no binaries"
        problems.append(
            f"{shown_fmu} has no binary for platform {platform} "
            f"(binaries/{platform}/{ident}{fmpy.sharedLibraryExtension}; {listed})"
        )
        return None
    why = _binary_problem(binary, fmpy.platform)
    if why:
        problems.append(f"{shown_fmu}: binary 'binaries/{platform}/{binary.name}' {why}")
        return None
    variables: dict[str, Variable] = {}
    for v in md.modelVariables:
        if v.name in variables:
            problems.append(f"{shown_fmu}: variable name '{v.name}' is declared twice in {MODEL_DESCRIPTION}")
            return None
        declared = v.declaredType
        unit = v.unit or (declared.unit if declared is not None else None)
        items = None
        if v.type == "Enumeration" and declared is not None and getattr(declared, "items", None):
            items = tuple(int(item.value) for item in declared.items)
        kind = _TYPE_CLASS.get(v.type, v.type)
        shape = tuple(int(d) for d in (getattr(v, "shape", None) or ()))
        if getattr(v, "dimensions", None) and not shape:
            problems.append(f"{shown_fmu}: array variable '{v.name}' has a size this master cannot resolve")
            return None
        variables[v.name] = Variable(
            name=v.name,
            value_reference=int(v.valueReference),
            type=kind,
            causality=v.causality or "local",
            variability=v.variability or ("continuous" if kind == "Real" else "discrete"),
            initial=v.initial,
            start=v.start,
            unit=unit,
            min=_num(v.min if v.min is not None else getattr(declared, "min", None)),
            max=_num(v.max if v.max is not None else getattr(declared, "max", None)),
            items=items,
            fmi_type=v.type,
            shape=shape,
            fmi_version="3.0" if md.fmiVersion.startswith("3") else md.fmiVersion,
        )
        if shape:
            starts = str(v.start).split() if v.start is not None else []
            for i, element in enumerate(_element_names(v.name, shape)):
                if element not in variables:
                    variables[element] = dataclasses.replace(
                        variables[v.name],
                        name=element,
                        shape=(),
                        parent=v.name,
                        element=i,
                        start=starts[i] if i < len(starts) else (starts[0] if len(starts) == 1 else None),
                    )
    inputs = {n for n, v in variables.items() if v.causality == "input" and v.parent is None}
    deps: dict[str, frozenset[str] | None] = {
        v.name: None for v in variables.values() if v.causality == "output" and v.parent is None
    }
    for unknown in md.outputs:
        if unknown.dependencies is None:
            deps[unknown.variable.name] = None
        else:
            deps[unknown.variable.name] = frozenset(d.name for d in unknown.dependencies if d.name in inputs)
    return FmuInfo(
        path=fmu,
        model_identifier=ident,
        guid=md.guid,
        fmi_version="3.0" if md.fmiVersion.startswith("3") else md.fmiVersion,
        variables=variables,
        output_dependencies=deps,
        can_handle_variable_step=bool(cs.canHandleVariableCommunicationStepSize),
        only_one_per_process=bool(cs.canBeInstantiatedOnlyOncePerProcess),
    )
