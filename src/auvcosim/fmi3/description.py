"""The FMI 3.0 modelDescription.xml and documentation/index.html of an FMU class (build time).

Written from the class's ``VARIABLES`` (:class:`~.spec.Var`), never from what pythonfmu3 writes
(pythonfmu3 0.3.4 writes a random ``instantiationToken`` from uuid1, a timestamp, no
descriptions on units, no display units, no bounds and Outputs without ``dependencies``, which
FMI 3.0 reads as "depends on every input"; see ``docs/fmi3.md``). What the writer puts in:

* every variable with its FMI 3.0 type (Float64, Int32, Boolean), description, unit and display
  unit (degrees for angles), min/max, start values (space-separated for arrays) and
  ``<Dimension start="n"/>`` for array variables; the independent variable ``time``;
* ``UnitDefinitions`` with base units and display units (FMI 3.0: value_in_display_unit =
  factor*value + offset, the same convention as FMI 2.0);
* ``ModelStructure``: one ``Output`` per output with ``dependencies`` listing the value
  references of the inputs it feeds through at the same instant (``""``: none), and one
  ``InitialUnknown`` per output with the inputs and parameters its initial value depends on;
* an ``instantiationToken`` that the build derives from the content (:func:`token`), never a
  timestamp, so two builds of the same source are byte-identical.
"""

import hashlib
import uuid
import xml.etree.ElementTree as ET

from .spec import DISPLAY, FMI3_TYPE, TIME, UNITS, value_references

PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"


def _fmt(value, typ):
    if typ == "Boolean":
        return "true" if value else "false"
    if typ == "Integer":
        return str(int(value))
    return repr(float(value))


def _fmt_all(v, values):
    return " ".join(_fmt(x, v.type) for x in values)


def model_description(cls, name, token, generation_tool, capabilities=None):
    """The FMI 3.0 modelDescription.xml element tree of an FMU class with a ``VARIABLES`` spec.

    Parameters
    ----------
    cls : type
        FMU class: ``VARIABLES`` (tuple of :class:`~.spec.Var`), ``description``, ``author``,
        ``version``, ``license``, ``log_categories`` ({name: description}).
    name : str
        Model identifier (also the model name).
    token : str
        The instantiationToken (the build passes :data:`PLACEHOLDER` first, then the real one).
    generation_tool : str
        Value of ``generationTool``.
    capabilities : dict, optional
        Extra or overriding ``CoSimulation`` attributes ({name: "true"/"false"/str}).

    Returns
    -------
    xml.etree.ElementTree.Element
    """
    variables = cls.VARIABLES
    refs = value_references(variables)
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "3.0",
            "modelName": name,
            "instantiationToken": token,
            "description": cls.description,
            "author": cls.author,
            "version": cls.version,
            "license": cls.license,
            "generationTool": generation_tool,
            "variableNamingConvention": "flat",
        },
    )
    cs = {
        "modelIdentifier": name,
        "needsExecutionTool": "true",
        "canBeInstantiatedOnlyOncePerProcess": "false",
        "canGetAndSetFMUState": "true",
        "canSerializeFMUState": "true",
        "providesDirectionalDerivative": "false",
        "providesAdjointDerivatives": "false",
        "canHandleVariableCommunicationStepSize": "true",
        "providesIntermediateUpdate": "false",
        "mightReturnEarlyFromDoStep": "false",
        "hasEventMode": "false",
    }
    cs.update(capabilities or {})
    ET.SubElement(root, "CoSimulation", cs)
    used = sorted({v.unit for v in variables if v.type == "Real" and v.unit != "1"} | {"s"})
    units = ET.SubElement(root, "UnitDefinitions")
    for u in used:
        base, displays = UNITS[u]
        el = ET.SubElement(units, "Unit", {"name": u})
        ET.SubElement(el, "BaseUnit", {k: str(e) for k, e in base.items()})
        for dname, (factor, offset) in displays.items():
            ET.SubElement(el, "DisplayUnit", {"name": dname, "factor": repr(factor), "offset": repr(offset)})
    cats = ET.SubElement(root, "LogCategories")
    for cat, desc in cls.log_categories.items():
        ET.SubElement(cats, "Category", {"name": cat, "description": desc})
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stopTime": "10.0", "stepSize": "0.001"})
    mv = ET.SubElement(root, "ModelVariables")
    for v in variables:
        attrs = {"name": v.name, "valueReference": str(refs[v.name]), "description": v.description}
        if v.kind == "parameter":
            attrs.update(causality="parameter", variability="fixed", initial="exact")
        else:
            # a sample-and-hold model (the FMI 2.0 class's SAMPLED): its outputs are discrete
            sampled = getattr(getattr(cls, "FMI2", None), "SAMPLED", False) and v.kind == "output"
            attrs.update(causality=v.kind, variability="continuous" if v.type == "Real" and not sampled else "discrete")
        if v.type == "Real" and v.unit != "1":
            attrs["unit"] = v.unit
            if v.unit in DISPLAY:
                attrs["displayUnit"] = DISPLAY[v.unit]
        if v.type != "Boolean":
            if v.min is not None:
                attrs["min"] = _fmt(v.min, v.type)
            if v.max is not None:
                attrs["max"] = _fmt(v.max, v.type)
        if v.kind != "output":
            attrs["start"] = _fmt_all(v, v.starts)
        el = ET.SubElement(mv, FMI3_TYPE[v.type], attrs)
        for d in v.dims:
            ET.SubElement(el, "Dimension", {"start": str(d)})
    ET.SubElement(
        mv,
        "Float64",
        {
            "name": TIME,
            "valueReference": str(refs[TIME]),
            "description": "Simulation time",
            "causality": "independent",
            "variability": "continuous",
            "unit": "s",
        },
    )
    ms = ET.SubElement(root, "ModelStructure")
    outs = [v for v in variables if v.kind == "output"]
    for v in outs:
        deps = " ".join(str(refs[d]) for d in v.depends)
        ET.SubElement(ms, "Output", {"valueReference": str(refs[v.name]), "dependencies": deps})
    for v in outs:
        deps = " ".join(map(str, sorted({refs[d] for d in v.init_depends})))
        ET.SubElement(ms, "InitialUnknown", {"valueReference": str(refs[v.name]), "dependencies": deps})
    ET.indent(root, space="  ")
    return root


def to_bytes(root):
    """The XML document of ``root`` (UTF-8, with declaration, final newline)."""
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


def token(entries):
    """Instantiation token from the archive ``entries`` [(name, bytes)], taken in name order.

    A UUID-formatted digest of every entry's name and SHA-256, so it depends on the content only
    (not on the order in which pythonfmu3 or the interpreter lists files).
    """
    h = hashlib.sha256()
    for name, data in sorted(entries):
        h.update(name.encode())
        h.update(hashlib.sha256(data).digest())
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=4)) + "}"


def documentation_html(cls, name, readme_text, md_bytes):
    """documentation/index.html: title, description, the readme's equations, and the variables and
    units of the model description ``md_bytes`` (:mod:`auvcosim.fmudoc`)."""
    from ..fmudoc import index_html

    return index_html(name, "3.0", cls.description, readme_text, md_bytes)


README_BEGIN = "<!-- fmi3-variables:begin (generated by python -m auvcosim.build3 readmes) -->"
README_END = "<!-- fmi3-variables:end -->"


def readme_table(cls):
    """The FMI 3.0 variable table of a readme (markdown), from the class's ``VARIABLES``."""
    refs = value_references(cls.VARIABLES)
    lines = [
        "| name | vr | causality | type | dimensions | unit | display unit | start | range | description |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for v in cls.VARIABLES:
        rng = v.bounds_text()
        start = "" if v.kind == "output" else _fmt_all(v, v.starts)
        dims = "x".join(str(d) for d in v.dims) or "scalar"
        unit = "" if v.type != "Real" else v.unit
        lines.append(
            f"| `{v.name}` | {refs[v.name]} | {v.kind} | {FMI3_TYPE[v.type]} | {dims} | {unit} | "
            f"{DISPLAY.get(v.unit, '') if v.type == 'Real' else ''} | {start} | {rng} | {v.description} |"
        )
    lines.append(f"| `{TIME}` | {refs[TIME]} | independent | Float64 | scalar | s |  |  |  | Simulation time |")
    return "\n".join(lines)


def render_readme(readme_text, cls):
    """``readme_text`` with the part between the markers replaced by :func:`readme_table`."""
    if README_BEGIN not in readme_text:
        raise ValueError(f"the readme has no line {README_BEGIN!r}")
    head, _, rest = readme_text.partition(README_BEGIN)
    _, _, tail = rest.partition(README_END)
    return f"{head}{README_BEGIN}\n{readme_table(cls)}\n{README_END}{tail}"
