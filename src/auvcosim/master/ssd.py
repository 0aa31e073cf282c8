"""Read SSP 1.0 system structure (``.ssd``) and parameter (``.ssv``) files.

The result is a tree of plain dataclasses (:class:`System`, :class:`Component`,
:class:`Connector`, :class:`Connection`, :class:`ParameterSet`, :class:`Unit`,
:class:`DefaultExperiment`) that knows nothing of FMUs; checking the system
against the FMUs is :mod:`auvcosim.master.validate`'s job.

Supported subset of SSP 1.0
---------------------------
- One flat ``ssd:System`` whose ``ssd:Elements`` are FMU components
  (``ssd:Component`` with ``source`` relative to the SSD) and whose
  ``ssd:Connections`` join component connectors. Nested systems, signal
  dictionaries, connections to the system's own connectors, parameter
  mappings (``ssm:ParameterMapping``) and ``sourceBase="component"`` are
  reported as problems rather than silently ignored.
- Connector types ``ssc:Real`` (with optional ``unit``), ``ssc:Integer``,
  ``ssc:Boolean``, ``ssc:String``, ``ssc:Enumeration``. A ``unit`` attribute
  on the ``ssd:Connector`` itself (not SSP 1.0) is accepted as a fallback.
- ``ssd:Units`` with ``ssc:Unit``/``ssc:BaseUnit`` (SI exponents, factor,
  offset).
- ``ssc:LinearTransformation`` (factor, offset) on connections, and the
  ``suppressUnitConversion`` attribute.
- ``ssd:ParameterBindings`` on components (and on the system, with
  hierarchical names ``component.variable``), each with ``source`` pointing
  to an ``.ssv`` file or with inline ``ssd:ParameterValues``, and an optional
  ``prefix`` prepended to the parameter names.
- Variants declared in a component's annotation of type :data:`VARIANTS_ANNOTATION_TYPE`
  (namespace :data:`VARIANTS_NS`; see "Parameter sets" below).
- OSP annotations (namespace :data:`OSP_NS`) inside
  ``ssc:Annotation type="com.opensimulationplatform"``:
  ``osp:FixedStepAlgorithm baseStepSize`` in the ``ssd:DefaultExperiment``
  (directly or wrapped in ``osp:Algorithm``, which libcosim requires) and
  ``osp:StepSizeHint value`` on components.

Parameter sets (variants)
-------------------------
The ``name`` of each ``ssv:ParameterSet`` is a *variant* name, and a run
applies one variant: the bindings whose set has the selected name (later
bindings of the same name override earlier ones; system-level bindings override
component-level ones, as in SSP). Where each component has one binding, or all
bindings of a component carry one name, this is exactly SSP 1.0's rule (all
bindings of a component merged in order), which is the form this project's
systems use: one binding per component, the canonical variant.

Further variants are complete parameter sets that an SSP 1.0 importer does not
see: a component lists their ``.ssv`` files in an annotation of type
:data:`VARIANTS_ANNOTATION_TYPE`::

    <ssd:Annotations>
      <ssc:Annotation type="auvcosim.variants">
        <auv:Variants xmlns:auv="urn:auvcosim:ssp:variants">
          <auv:Variant source="resources/variants/C-pid/plant.ssv"/>
        </auv:Variants>
      </ssc:Annotation>
    </ssd:Annotations>

Each file is read as a parameter binding of that component (same format, set
name from the file); selecting its name applies these files *instead of* the
bound sets (a variant is complete: a component it gives no file runs with its
FMU's start values). A variant name that is also the name of a bound set is a
problem (which values are meant is ambiguous). The bound sets come first in
:attr:`System.parameter_sets`, so the default is the bound (canonical) one.
Units given on parameter values are not converted (they are recorded in
:class:`ParameterValue`).

Values refused while parsing
----------------------------
Every number (parameter values, linear transformations, units, the default
experiment, step size hints) must be a finite number: NaN and infinities are
problems, not values to pass on to an FMU. A parameter given twice in one
``ssv:ParameterSet`` is a problem (which value is meant is ambiguous), as is
an ``ssv:Integer`` outside the 32 bits of an FMI 2.0 Integer. SSP 2.x files
(``version="2.x"`` or an SSP2 namespace) are named as such. What is refused is
recorded in :attr:`System.refused`, so that the checks after parsing do not
report its consequences again.

All XML is parsed by :func:`auvcosim.master.xmlsafe.parse_xml`, which refuses
DOCTYPE and entity declarations; with ``schema=True`` the SSD and every
``.ssv`` file are also checked against the SSP 1.0 XML schemas.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lxml import etree

from .archive import SystemFiles
from .errors import InvalidSystemError
from .xmlsafe import parse_xml, schema_problems

__all__ = [
    "SSD_NS",
    "SSC_NS",
    "SSV_NS",
    "SSM_NS",
    "OSP_NS",
    "OSP_ANNOTATION_TYPE",
    "VARIANTS_NS",
    "VARIANTS_ANNOTATION_TYPE",
    "BASE_UNITS",
    "Unit",
    "Connector",
    "ParameterValue",
    "ParameterBinding",
    "Component",
    "Connection",
    "ParameterSet",
    "DefaultExperiment",
    "System",
    "parse_ssd",
    "parse_ssv",
]

SSD_NS = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC_NS = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSM_NS = "http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
OSP_NS = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_ANNOTATION_TYPE = "com.opensimulationplatform"
VARIANTS_NS = "urn:auvcosim:ssp:variants"
VARIANTS_ANNOTATION_TYPE = "auvcosim.variants"

BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
"""SI base units of ``ssc:BaseUnit``, in the order of :attr:`Unit.exponents`."""

CONNECTOR_KINDS = ("input", "output", "parameter", "calculatedParameter")
TYPES = ("Real", "Integer", "Boolean", "String", "Enumeration")
INT32 = (-(2**31), 2**31 - 1)
"""Range of an FMI 2.0 Integer (``fmi2Integer`` is a C ``int``)."""

Value = float | int | bool | str


def _q(ns: str, tag: str) -> str:
    return f"{{{ns}}}{tag}"


@dataclass(frozen=True)
class Unit:
    """A unit as ``value_SI = factor * value + offset`` with SI base-unit exponents.

    Attributes
    ----------
    name : str
    exponents : tuple of int
        Exponents of :data:`BASE_UNITS` (kg, m, s, A, K, mol, cd, rad).
    factor, offset : float
    """

    name: str
    exponents: tuple[int, ...] = (0,) * len(BASE_UNITS)
    factor: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class Connector:
    """A connector of a component as declared in the SSD.

    Attributes
    ----------
    name : str
        Name of the FMU variable it stands for.
    kind : str
        ``input``, ``output``, ``parameter`` or ``calculatedParameter``.
    type : str or None
        ``Real``, ``Integer``, ``Boolean``, ``String``, ``Enumeration``, or
        None if the SSD gives no type (the FMU's type is then used).
    unit : str or None
        Name of a unit of :attr:`System.units` (Real connectors only).
    """

    name: str
    kind: str
    type: str | None = None
    unit: str | None = None


@dataclass(frozen=True)
class ParameterValue:
    """One parameter of an ``ssv:ParameterSet``: name, type, value and (unconverted) unit."""

    name: str
    type: str
    value: Value
    unit: str | None = None


@dataclass(frozen=True)
class ParameterBinding:
    """One ``ssd:ParameterBinding``: the set name and its values (prefix already applied).

    Attributes
    ----------
    set_name : str
        The ``name`` of the ``ssv:ParameterSet`` (the variant name).
    source : str or None
        The ``.ssv`` path relative to the SSD, or None for inline values.
    values : tuple of ParameterValue
    """

    set_name: str
    source: str | None
    values: tuple[ParameterValue, ...] = ()


@dataclass(frozen=True)
class Component:
    """An FMU instance of the system.

    Attributes
    ----------
    name : str
        Instance name (unique in the system).
    source : str
        Path of the ``.fmu`` relative to the SSD.
    connectors : tuple of Connector
    step_size_hint : float or None
        ``osp:StepSizeHint`` [s]; must be an integer multiple of the base step.
    parameter_bindings : tuple of ParameterBinding
    variant_bindings : tuple of ParameterBinding
        The files of the ``auvcosim.variants`` annotation (variants not bound in the SSD).
    """

    name: str
    source: str
    connectors: tuple[Connector, ...] = ()
    step_size_hint: float | None = None
    parameter_bindings: tuple[ParameterBinding, ...] = ()
    variant_bindings: tuple[ParameterBinding, ...] = ()

    def connector(self, name: str) -> Connector | None:
        """The connector called ``name``, or None."""
        for c in self.connectors:
            if c.name == name:
                return c
        return None


@dataclass(frozen=True)
class Connection:
    """A connection ``start_element.start_connector -> end_element.end_connector``.

    The value passed on is ``factor * convert(x) + offset``, where ``convert``
    is the unit conversion between the two connectors' units (identity if
    either has no unit or ``suppress_unit_conversion`` is true), as SSP 1.0
    specifies (unit conversion first, then the linear transformation).

    Attributes
    ----------
    start_element, start_connector, end_element, end_connector : str
        The SSD attributes ``startElement``, ``startConnector``, ``endElement``,
        ``endConnector``.
    factor, offset : float
        ``ssc:LinearTransformation`` (1 and 0 if absent).
    suppress_unit_conversion : bool
    transformation : str or None
        Name of an unsupported transformation element, if the SSD has one.
    """

    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    factor: float = 1.0
    offset: float = 0.0
    suppress_unit_conversion: bool = False
    transformation: str | None = None

    @property
    def label(self) -> str:
        """``"a.y -> b.u"``, as used in problem messages."""
        return f"{self.start_element}.{self.start_connector} -> {self.end_element}.{self.end_connector}"


@dataclass
class ParameterSet:
    """All values of one variant: ``values[component][variable] -> ParameterValue``.

    ``bound`` is False for a variant of the ``auvcosim.variants`` annotation (not a ParameterBinding).
    """

    name: str
    values: dict[str, dict[str, ParameterValue]] = field(default_factory=dict)
    bound: bool = True


@dataclass(frozen=True)
class DefaultExperiment:
    """``ssd:DefaultExperiment``: start and stop time [s]."""

    start: float = 0.0
    stop: float | None = None


@dataclass
class System:
    """A parsed SSD.

    Attributes
    ----------
    name : str
    components : tuple of Component
        In document order.
    connections : tuple of Connection
    units : dict of str to Unit
    parameter_sets : dict of str to ParameterSet
        The bound sets in order of first appearance (the first is the
        default variant), then the annotated variants.
    default_experiment : DefaultExperiment
    base_step : float or None
        ``osp:FixedStepAlgorithm baseStepSize`` [s].
    origin : Path or None
        What the system was loaded from (``.ssp``, folder or ``.ssd``).
    fmus : dict
        Component name -> :class:`auvcosim.master.fmuinfo.FmuInfo`; filled
        by :func:`auvcosim.master.load_system`, empty after a bare parse.
    readable : bool
        False if the SSD could not be read at all (the problem says why; no
        check of its content is meaningful then).
    refused : set of str
        What the SSD gives but was refused while parsing (a problem says why),
        so that no later check reports a consequence of it again:
        ``"element:NAME"`` (an element of ``ssd:Elements`` that is no usable
        component), ``"unit:NAME"`` (a unit whose definition is invalid), and
        ``"experiment:startTime"``, ``"experiment:stopTime"``,
        ``"experiment:baseStepSize"`` (a value of the default experiment).
    """

    name: str
    components: tuple[Component, ...] = ()
    connections: tuple[Connection, ...] = ()
    units: dict[str, Unit] = field(default_factory=dict)
    parameter_sets: dict[str, ParameterSet] = field(default_factory=dict)
    default_experiment: DefaultExperiment = field(default_factory=DefaultExperiment)
    base_step: float | None = None
    origin: Path | None = None
    fmus: dict[str, Any] = field(default_factory=dict, repr=False)
    readable: bool = True
    refused: set[str] = field(default_factory=set, repr=False)

    def component(self, name: str) -> Component | None:
        """The component called ``name``, or None."""
        for c in self.components:
            if c.name == name:
                return c
        return None


# --------------------------------------------------------------------------- helpers


def _float(node: etree._Element, attr: str, label: str, problems: list[str], default=None) -> float | None:
    """The attribute as a finite float; ``default`` if absent; a problem (and ``default``) if not a finite number."""
    text = node.get(attr)
    if text is None:
        return default
    try:
        value = float(text)
    except ValueError:
        problems.append(f"{label}: attribute {attr}='{text}' is not a number")
        return default
    if not math.isfinite(value):
        problems.append(f"{label}: attribute {attr}='{text}' is not a finite number")
        return default
    return value


def _bool_text(text: str) -> bool | None:
    return {"true": True, "1": True, "false": False, "0": False}.get(text.strip())


def _annotations(node: etree._Element):
    """``ssc:Annotation`` elements of type com.opensimulationplatform under ``node``."""
    anns = node.find(_q(SSD_NS, "Annotations"))
    if anns is None:
        return []
    return [a for a in anns.findall(_q(SSC_NS, "Annotation")) if a.get("type") == OSP_ANNOTATION_TYPE]


def _type_of(node: etree._Element, ns: str) -> tuple[str | None, etree._Element | None]:
    for t in TYPES + ("Binary",):
        child = node.find(_q(ns, t))
        if child is not None:
            return t, child
    return None, None


# --------------------------------------------------------------------------- SSV


def parse_ssv(root: etree._Element, label: str, problems: list[str]) -> tuple[str | None, list[ParameterValue]]:
    """Read an ``ssv:ParameterSet`` element.

    Returns
    -------
    name : str or None
        The set's ``name`` (None if missing, which is a problem).
    values : list of ParameterValue
    """
    if root.tag != _q(SSV_NS, "ParameterSet"):
        problems.append(f"{label}: root element is {root.tag}, expected ssv:ParameterSet ({SSV_NS})")
        return None, []
    name = root.get("name")
    if not name:
        problems.append(f"{label}: ssv:ParameterSet has no name")
    values = []
    seen: set[str] = set()
    params = root.find(_q(SSV_NS, "Parameters"))
    for p in [] if params is None else params.findall(_q(SSV_NS, "Parameter")):
        pname = p.get("name")
        plabel = f"{label}, parameter '{pname}'"
        if not pname:
            problems.append(f"{label}: a parameter has no name")
            continue
        if pname in seen:
            problems.append(f"{plabel}: given twice in this parameter set; which value is meant is ambiguous")
            continue
        seen.add(pname)
        ptype, node = _type_of(p, SSV_NS)
        if ptype is None or node is None:
            problems.append(f"{plabel}: has no value element (ssv:Real, ssv:Integer, ssv:Boolean, ssv:String)")
            continue
        text = node.get("value")
        if text is None:
            problems.append(f"{plabel}: ssv:{ptype} has no value attribute")
            continue
        value: Value | None
        if ptype == "Real":
            value = _float(node, "value", plabel, problems)
        elif ptype == "Integer":
            try:
                value = int(text)
            except ValueError:
                problems.append(f"{plabel}: value '{text}' is not an integer")
                value = None
            if value is not None and not INT32[0] <= value <= INT32[1]:
                problems.append(f"{plabel}: value {value} is outside the range of an FMI 2.0 Integer (32 bits)")
                value = None
        elif ptype == "Boolean":
            value = _bool_text(text)
            if value is None:
                problems.append(f"{plabel}: value '{text}' is not a boolean (true/false/1/0)")
        elif ptype == "String":
            value = text
        else:
            problems.append(f"{plabel}: ssv:{ptype} parameters are not supported")
            value = None
        if value is not None:
            values.append(ParameterValue(pname, ptype, value, node.get("unit")))
    return name, values


def _parse_bindings(
    owner: etree._Element, label: str, files: SystemFiles, problems: list[str], schema: bool = False
) -> list[ParameterBinding]:
    bindings_node = owner.find(_q(SSD_NS, "ParameterBindings"))
    if bindings_node is None:
        return []
    return _read_bindings(bindings_node.findall(_q(SSD_NS, "ParameterBinding")), label, files, problems, schema)


def _parse_variants(
    owner: etree._Element, label: str, files: SystemFiles, problems: list[str], schema: bool = False
) -> list[ParameterBinding]:
    """The ``auv:Variant`` files of ``owner``'s ``auvcosim.variants`` annotations, read as bindings."""
    nodes = []
    anns = owner.find(_q(SSD_NS, "Annotations"))
    for ann in [] if anns is None else anns.findall(_q(SSC_NS, "Annotation")):
        if ann.get("type") != VARIANTS_ANNOTATION_TYPE:
            continue
        listing = ann.find(_q(VARIANTS_NS, "Variants"))
        if listing is None:
            problems.append(f"{label}: annotation '{VARIANTS_ANNOTATION_TYPE}' has no auv:Variants ({VARIANTS_NS})")
            continue
        for v in listing.findall(_q(VARIANTS_NS, "Variant")):
            if not v.get("source"):
                problems.append(f"{label}: an auv:Variant of annotation '{VARIANTS_ANNOTATION_TYPE}' has no source")
                continue
            nodes.append(v)
    return _read_bindings(nodes, label, files, problems, schema, what="variant")


def _read_bindings(
    nodes, label: str, files: SystemFiles, problems: list[str], schema: bool = False, what: str = "parameter binding"
) -> list[ParameterBinding]:
    result: list[ParameterBinding] = []
    for i, b in enumerate(nodes, start=1):
        source = b.get("source")
        blabel = f"{label}, {what} #{i}" + (f" ('{source}')" if source else "")
        btype = b.get("type", "application/x-ssp-parameter-set")
        if btype != "application/x-ssp-parameter-set":
            problems.append(f"{blabel}: type '{btype}' is not supported")
            continue
        if b.get("sourceBase", "SSD") != "SSD":
            problems.append(f"{blabel}: sourceBase='{b.get('sourceBase')}' is not supported (only SSD)")
            continue
        if b.find(_q(SSD_NS, "ParameterMapping")) is not None:
            problems.append(f"{blabel}: ssd:ParameterMapping is not supported")
        inline = b.find(_q(SSD_NS, "ParameterValues"))
        if source:
            if inline is not None:
                problems.append(f"{blabel}: has both a source and inline ParameterValues")
            path = files.resolve(source, blabel, problems)
            if path is None:
                continue
            root = parse_xml(path, f"file '{source}'", problems)
            if root is None:
                continue
            if schema:
                problems.extend(schema_problems(root, "SystemStructureParameterValues.xsd", f"file '{source}'"))
            name, values = parse_ssv(root, f"file '{source}'", problems)
        elif inline is not None:
            sets = inline.findall(_q(SSV_NS, "ParameterSet"))
            if len(sets) != 1:
                problems.append(f"{blabel}: inline ParameterValues must hold exactly one ssv:ParameterSet")
                continue
            name, values = parse_ssv(sets[0], f"{blabel} (inline)", problems)
        else:
            problems.append(f"{blabel}: has neither a source nor inline ParameterValues")
            continue
        if name is None:
            continue
        prefix = b.get("prefix", "")
        values = [ParameterValue(prefix + v.name, v.type, v.value, v.unit) for v in values]
        result.append(ParameterBinding(name, source or None, tuple(values)))
    return result


# --------------------------------------------------------------------------- SSD


def _parse_units(root: etree._Element, problems: list[str], refused: set[str]) -> dict[str, Unit]:
    """``ssd:Units``; a unit defined twice or with an invalid definition is refused (``"unit:NAME"``)."""
    units: dict[str, Unit] = {}
    node = root.find(_q(SSD_NS, "Units"))
    for u in [] if node is None else node.findall(_q(SSC_NS, "Unit")):
        name = u.get("name")
        label = f"unit '{name}'"
        if not name:
            problems.append("ssd:Units: a unit has no name")
            continue
        if name in units or f"unit:{name}" in refused:
            if f"unit:{name}" not in refused:
                problems.append(f"{label}: defined twice in ssd:Units; which definition is meant is ambiguous")
            units.pop(name, None)
            refused.add(f"unit:{name}")
            continue
        n = len(problems)
        base = u.find(_q(SSC_NS, "BaseUnit"))
        if base is None:
            problems.append(f"{label}: has no ssc:BaseUnit")
            refused.add(f"unit:{name}")
            continue
        exps = []
        for b in BASE_UNITS:
            text = base.get(b, "0")
            try:
                exps.append(int(text))
            except ValueError:
                problems.append(f"{label}: exponent {b}='{text}' is not an integer")
        factor = _float(base, "factor", label, problems, 1.0)
        offset = _float(base, "offset", label, problems, 0.0)
        if factor == 0.0:
            problems.append(f"{label}: factor must not be zero")
        if len(problems) > n or factor is None or offset is None:
            refused.add(f"unit:{name}")
            continue
        units[name] = Unit(name, tuple(exps), factor, offset)
    return units


def _parse_component(
    node: etree._Element, index: int, files: SystemFiles, problems: list[str], schema: bool = False
) -> Component | None:
    """One ``ssd:Component``; None (after a problem) if it cannot be used at all."""
    name = node.get("name")
    if not name:
        problems.append(f"component #{index} in ssd:Elements: has no name")
        return None
    label = f"component '{name}'"
    ctype = node.get("type", "application/x-fmu-sharedlibrary")
    if ctype != "application/x-fmu-sharedlibrary":
        problems.append(f"{label}: type '{ctype}' is not supported (only FMUs, application/x-fmu-sharedlibrary)")
        return None
    source = node.get("source") or ""
    if not source:
        problems.append(f"{label}: has no source (the FMU to instantiate)")
        return None
    connectors: list[Connector] = []
    seen = set()
    cnode = node.find(_q(SSD_NS, "Connectors"))
    for c in [] if cnode is None else cnode.findall(_q(SSD_NS, "Connector")):
        cname = c.get("name")
        if not cname:
            problems.append(f"{label}: a connector has no name")
            continue
        clabel = f"connector '{name}.{cname}'"
        if cname in seen:
            problems.append(f"{clabel}: declared twice")
            continue
        seen.add(cname)
        # a refused kind, type or unit is recorded as unknown, so that no check reports it again
        kind = c.get("kind", "")
        if kind not in CONNECTOR_KINDS:
            problems.append(f"{clabel}: kind '{kind}' is not one of {', '.join(CONNECTOR_KINDS)}")
            kind = ""
        ctype_name, tnode = _type_of(c, SSC_NS)
        if ctype_name == "Binary":
            problems.append(f"{clabel}: Binary connectors are not supported")
            ctype_name = None
        unit = tnode.get("unit") if tnode is not None else None
        unit = unit or c.get("unit")
        if unit and ctype_name not in (None, "Real"):
            problems.append(f"{clabel}: a unit is only allowed on Real connectors, not on {ctype_name}")
            unit = None
        connectors.append(Connector(cname, kind, ctype_name, unit or None))
    hint = None
    for ann in _annotations(node):
        h = ann.find(_q(OSP_NS, "StepSizeHint"))
        if h is not None:
            hint = _float(h, "value", f"{label}: osp:StepSizeHint", problems)
    if hint is not None and not hint > 0.0:
        problems.append(f"{label}: osp:StepSizeHint value={hint:g} s must be positive")
        hint = None
    bindings = _parse_bindings(node, label, files, problems, schema)
    variants = _parse_variants(node, label, files, problems, schema)
    return Component(name, source, tuple(connectors), hint, tuple(bindings), tuple(variants))


def _parse_connection(node: etree._Element, index: int, problems: list[str]) -> Connection | None:
    se, sc = node.get("startElement"), node.get("startConnector")
    ee, ec = node.get("endElement"), node.get("endConnector")
    label = f"connection '{se or '(system)'}.{sc} -> {ee or '(system)'}.{ec}'"
    if not sc or not ec:
        problems.append(f"connection #{index}: has no startConnector or endConnector")
        return None
    if not se or not ee:
        problems.append(
            f"{label}: connections to the system's own connectors (no startElement/endElement) are not supported"
        )
        return None
    factor, offset, unsupported = 1.0, 0.0, None
    lt = node.find(_q(SSC_NS, "LinearTransformation"))
    if lt is not None:
        f = _float(lt, "factor", f"{label}: ssc:LinearTransformation", problems, None)
        o = _float(lt, "offset", f"{label}: ssc:LinearTransformation", problems, None)
        factor = factor if f is None else f
        offset = offset if o is None else o
    for other in ("BooleanMappingTransformation", "IntegerMappingTransformation", "EnumerationMappingTransformation"):
        if node.find(_q(SSC_NS, other)) is not None:
            unsupported = other
    suppress = _bool_text(node.get("suppressUnitConversion", "false"))
    if suppress is None:
        problems.append(f"{label}: suppressUnitConversion='{node.get('suppressUnitConversion')}' is not a boolean")
        suppress = False
    return Connection(se, sc, ee, ec, factor, offset, suppress, unsupported)


def parse_ssd(files: SystemFiles, problems: list[str] | None = None, *, schema: bool = False) -> System:
    """Parse ``files.ssd`` and the ``.ssv`` files it references.

    Parameters
    ----------
    files : SystemFiles
        From :meth:`auvcosim.master.archive.Workspace.open_system`.
    problems : list of str, optional
        If given, problems are appended and a best-effort :class:`System` is
        returned; otherwise :class:`InvalidSystemError` is raised when there
        are any.
    schema : bool
        Also check the SSD and every ``.ssv`` file against the SSP 1.0 schemas
        (:func:`auvcosim.master.xmlsafe.schema_problems`).

    Returns
    -------
    System
    """
    found: list[str] = [] if problems is None else problems
    system = _parse_ssd(files, found, schema)
    if problems is None and found:
        raise InvalidSystemError(found, source=str(files.origin))
    return system


def _root_problem(root: etree._Element, label: str) -> str | None:
    """Why the root element is not an SSP 1.0 system structure description, or None."""
    qname = etree.QName(root)
    version = (root.get("version") or "").strip()
    if qname.localname == "SystemStructureDescription" and qname.namespace != SSD_NS:
        ns = qname.namespace or "no namespace"
        if qname.namespace and "ssp-standard.org/SSP" in qname.namespace:
            return (
                f"{label}: namespace '{ns}' is not SSP 1.0's; this master reads SSP 1.0 "
                f"(ssd:SystemStructureDescription in {SSD_NS})"
            )
        return f"{label}: root element SystemStructureDescription is in {ns}, expected SSP 1.0's {SSD_NS}"
    if root.tag != _q(SSD_NS, "SystemStructureDescription"):
        return f"{label}: root element is {root.tag}, expected ssd:SystemStructureDescription of SSP 1.0 ({SSD_NS})"
    if version and not version.startswith("1."):
        major = version.split(".")[0]
        return f"{label}: is SSP {major}.x (version='{version}'); this master reads SSP 1.0 only"
    if root.find(_q(SSD_NS, "System")) is None:
        return f"{label}: has no ssd:System"
    return None


def _parse_ssd(files: SystemFiles, problems: list[str], schema: bool) -> System:
    label = f"file '{files.ssd.name}'"
    root = parse_xml(files.ssd, label, problems)
    empty = System(name="", origin=files.origin, readable=False)
    if root is None:
        return empty
    why = _root_problem(root, label)
    if why:
        problems.append(why)
        return empty
    if schema:
        problems.extend(schema_problems(root, "SystemStructureDescription.xsd", label))
    sysnode = root.find(_q(SSD_NS, "System"))

    refused: set[str] = set()
    units = _parse_units(root, problems, refused)

    components: list[Component] = []
    names = set()
    elements = sysnode.find(_q(SSD_NS, "Elements"))
    for i, el in enumerate([] if elements is None else list(elements), start=1):
        if not isinstance(el.tag, str):
            continue
        if el.tag == _q(SSD_NS, "Component"):
            if el.get("name") in names:
                problems.append(f"component '{el.get('name')}': name used twice in ssd:Elements")
                continue
            comp = _parse_component(el, i, files, problems, schema)
            if comp is None:
                if el.get("name"):
                    refused.add(f"element:{el.get('name')}")
                continue
            names.add(comp.name)
            components.append(comp)
        else:
            local = etree.QName(el).localname
            what = "nested systems are not supported" if local == "System" else "only ssd:Component is supported"
            problems.append(f"element '{el.get('name')}' (ssd:{local}): {what}")
            if el.get("name"):
                refused.add(f"element:{el.get('name')}")

    connections: list[Connection] = []
    cnode = sysnode.find(_q(SSD_NS, "Connections"))
    for i, c in enumerate([] if cnode is None else cnode.findall(_q(SSD_NS, "Connection")), start=1):
        conn = _parse_connection(c, i, problems)
        if conn is not None:
            connections.append(conn)

    sets: dict[str, ParameterSet] = {}
    for comp in components:
        for b in comp.parameter_bindings:
            ps = sets.setdefault(b.set_name, ParameterSet(b.set_name))
            target = ps.values.setdefault(comp.name, {})
            for v in b.values:
                target[v.name] = v
    for b in _parse_bindings(sysnode, f"system '{sysnode.get('name')}'", files, problems, schema):
        ps = sets.setdefault(b.set_name, ParameterSet(b.set_name))
        for v in b.values:
            comp_name, dot, var = v.name.partition(".")
            if f"element:{comp_name}" in refused:
                continue  # the element itself was refused
            if not dot or comp_name not in names:
                problems.append(
                    f"parameter set '{b.set_name}', system-level parameter '{v.name}': "
                    "must be named component.variable with an existing component"
                )
                continue
            ps.values.setdefault(comp_name, {})[var] = ParameterValue(var, v.type, v.value, v.unit)
    bound = set(sets)
    for comp in components:
        for b in comp.variant_bindings:
            if b.set_name in bound:
                problems.append(
                    f"parameter set '{b.set_name}': component '{comp.name}' lists it in annotation "
                    f"'{VARIANTS_ANNOTATION_TYPE}' ('{b.source}') but it is also a bound parameter set; "
                    "which values are meant is ambiguous"
                )
                continue
            ps = sets.setdefault(b.set_name, ParameterSet(b.set_name, bound=False))
            target = ps.values.setdefault(comp.name, {})
            for v in b.values:
                target[v.name] = v

    start = 0.0
    stop: float | None = None
    base_step: float | None = None
    de = root.find(_q(SSD_NS, "DefaultExperiment"))
    if de is not None:
        for attr in ("startTime", "stopTime"):
            n = len(problems)
            value = _float(de, attr, "ssd:DefaultExperiment", problems, None)
            if len(problems) > n:
                refused.add(f"experiment:{attr}")
            if attr == "startTime":
                start = 0.0 if value is None else value
            else:
                stop = value
        for ann in _annotations(de):
            for alg in ann.iter(_q(OSP_NS, "FixedStepAlgorithm")):
                n = len(problems)
                base_step = _float(alg, "baseStepSize", "osp:FixedStepAlgorithm", problems, None)
                if base_step is None and len(problems) == n:
                    problems.append("osp:FixedStepAlgorithm: has no baseStepSize attribute")
                elif base_step is not None and not base_step > 0.0:
                    problems.append(f"osp:FixedStepAlgorithm: baseStepSize={base_step:g} s must be positive")
                    base_step = None
                if base_step is None:
                    refused.add("experiment:baseStepSize")

    return System(
        name=sysnode.get("name") or root.get("name") or "",
        components=tuple(components),
        connections=tuple(connections),
        units=units,
        parameter_sets=sets,
        default_experiment=DefaultExperiment(start, stop),
        base_step=base_step,
        origin=files.origin,
        refused=refused,
    )
