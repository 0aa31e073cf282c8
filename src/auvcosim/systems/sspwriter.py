"""Write SSP 1.0 system structure files (SSD + SSV) and pack .ssp archives.

The output follows the portability profile of ``docs/interop.md``: ``version="1.0"``, literal
namespace prefixes ``ssd:``, ``ssc:``, ``ssv:``, ``osp:``; one flat system with
component-to-component connections only; every connector typed; parameter bindings with
``source="resources/..."`` and a ParameterSet name equal to the variant name in every .ssv;
linear transformations with both factor and offset; ``ssd:DefaultExperiment`` with start/stop
time and ``osp:Algorithm/osp:FixedStepAlgorithm`` (libcosim requires the ``osp:Algorithm``
wrapper); per-component ``osp:StepSizeHint``.

Parameter sets (variants)
-------------------------
SSP 1.0 merges all ParameterBindings of a component, so several complete bindings per component
(one per variant) are read differently by every importer (a conforming one ends with the last,
libcosim applies the first, Ecos the one named). The writer therefore binds exactly one
parameter set per component, the *canonical* variant (``SystemSpec.default_variant``, else the
first): ``resources/<component>.ssv``. Every other variant is a complete parameter set of its
own, one file per component, ``resources/variants/<variant>/<component>.ssv`` (the same format
as the bound file: ``ssv:ParameterSet name="<variant>"``, names relative to the component),
listed in the component's annotation of type :data:`VARIANTS_ANNOTATION`::

    <ssd:Annotations>
      <ssc:Annotation type="auvcosim.variants">
        <auv:Variants><auv:Variant source="resources/variants/C-pid/plant.ssv"/> ...</auv:Variants>
      </ssc:Annotation>
    </ssd:Annotations>

Any SSP 1.0 importer runs the canonical variant; this project's master also applies a listed
variant by name (``--parameter-set``), in place of the bound set; :func:`rebind_ssp` writes a copy
of an archive whose one binding per component is another variant, for importers that know only
the bindings (libcosim, Ecos, fmpy).

FMI 3.0 components (``docs/fmi3.md``): SSP 1.0 describes systems of FMI 1.0/2.0 FMUs with scalar
connectors; SSP 2.0 adds FMI 3.0 (its types Float64, Int32, ..., array connectors with
``ssc:Dimension`` and connections restricted to array elements with ``startIndices``/``endIndices``)
and keeps every SSP 1.0 document conforming. The writer uses the lowest version that expresses a
system (:func:`ssp_version`): a system whose connectors are all scalar stays SSP 1.0 (an FMI 3.0
Float64 connector is written ``ssc:Real``, which fmpy's SSP 1.0 reader and libcosim accept), and
only a system with an array connector, an FMI 3.0 type name or element indices is written as SSP
2.0. A component's ``fmi`` says which folder its FMU is packed from (:func:`pack_ssp`).
"""

import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "auv": "urn:auvcosim:ssp:variants",
}
OSP_ANNOTATION = "com.opensimulationplatform"
VARIANTS_ANNOTATION = "auvcosim.variants"  # ssc:Annotation type listing a component's other variants
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


#: connector types only SSP 2.0 knows (FMI 3.0's); Real, Integer, Boolean, String are SSP 1.0
SSP2_TYPES = ("Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64")
UNIT_TYPES = ("Real", "Float64", "Float32")  # types that carry a unit (and linear transformations)


@dataclass(frozen=True)
class Connector:
    name: str
    kind: str  # "input" | "output" | "parameter"
    type: str = "Real"  # "Real" | "Integer" | "Boolean" (SSP 1.0) or an SSP2_TYPES name
    unit: str | None = None
    dims: tuple = ()  # array connector (SSP 2.0): the size of each dimension


@dataclass
class ComponentSpec:
    name: str
    fmu: str  # file name of the FMU under resources/
    connectors: list = field(default_factory=list)
    step_size: float | None = None  # osp:StepSizeHint (s); None = the base step
    fmi: int = 2  # FMI version of the FMU: chooses its folder when pack_ssp gets {version: folder}


@dataclass(frozen=True)
class ConnectionSpec:
    start: str  # "component.connector"
    end: str
    factor: float | None = None
    offset: float | None = None
    start_indices: tuple = ()  # element indices (1-based) of an array start connector (SSP 2.0)
    end_indices: tuple = ()  # element indices (1-based) of an array end connector (SSP 2.0)


@dataclass
class SystemSpec:
    name: str
    components: list
    connections: list
    parameter_sets: dict  # variant -> {component: {parameter: value}}
    units: dict  # unit name -> {base unit: exponent}
    start_time: float = 0.0
    stop_time: float = 1.0
    base_step: float = 1e-3
    description: str = ""
    default_variant: str | None = None  # the bound (canonical) variant; defaults to the first key of parameter_sets


def _a(**attrs):
    return "".join(f" {k}={quoteattr(str(v))}" for k, v in attrs.items() if v is not None)


def _num(v):
    return repr(float(v))


def _value_xml(v):
    if isinstance(v, bool):
        return f'<ssv:Boolean value="{"true" if v else "false"}"/>'
    if isinstance(v, int):
        return f'<ssv:Integer value="{v}"/>'
    return f'<ssv:Real value="{_num(v)}"/>'


def ssp_version(spec):
    """ "1.0", or "2.0" when the system uses what only SSP 2.0 has (arrays, FMI 3.0 type names, indices)."""
    for c in spec.components:
        for k in c.connectors:
            if k.dims or k.type in SSP2_TYPES:
                return "2.0"
    for con in spec.connections:
        if con.start_indices or con.end_indices:
            return "2.0"
    return "1.0"


def ssv_text(set_name, values, version="1.0"):
    """One ParameterSet (.ssv) with the given {parameter: value} (bool, int or float)."""
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<ssv:ParameterSet xmlns:ssv="{NS["ssv"]}" xmlns:ssc="{NS["ssc"]}" version="{version}"{_a(name=set_name)}>',
        "  <ssv:Parameters>",
    ]
    for name in values:
        lines.append(f"    <ssv:Parameter{_a(name=name)}>{_value_xml(values[name])}</ssv:Parameter>")
    lines += ["  </ssv:Parameters>", "</ssv:ParameterSet>", ""]
    return "\n".join(lines)


def canonical_variant(spec):
    """The variant bound in the SSD: ``spec.default_variant``, else the first parameter set (None if none)."""
    if spec.default_variant is not None:
        if spec.default_variant not in spec.parameter_sets:
            raise ValueError(f"system {spec.name}: default variant {spec.default_variant!r} is not a parameter set")
        return spec.default_variant
    return next(iter(spec.parameter_sets), None)


def binding_source(component):
    """The .ssv of the one ParameterBinding of ``component`` (the canonical variant)."""
    return f"resources/{component}.ssv"


def variant_source(variant, component):
    """The .ssv of ``component`` in a variant other than the canonical one."""
    return f"resources/variants/{variant}/{component}.ssv"


def _parameter_files(spec):
    """[(component, variant, source)] of every .ssv: the canonical variant's bindings first."""
    canonical = canonical_variant(spec)
    out = []
    for c in spec.components:
        if canonical is not None and c.name in spec.parameter_sets[canonical]:
            out.append((c.name, canonical, binding_source(c.name)))
        for v, comps in spec.parameter_sets.items():
            if v != canonical and c.name in comps:
                out.append((c.name, v, variant_source(v, c.name)))
    return out


def ssd_text(spec):
    """SystemStructure.ssd of a SystemSpec."""
    version = ssp_version(spec)
    canonical = canonical_variant(spec)
    files = _parameter_files(spec)
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        "<ssd:SystemStructureDescription "
        + " ".join(f'xmlns:{p}="{u}"' for p, u in NS.items())
        + f' version="{version}"{_a(name=spec.name, description=spec.description or None)}>',
        f"  <ssd:System{_a(name=spec.name)}>",
        "    <ssd:Elements>",
    ]
    for c in spec.components:
        attrs = _a(name=c.name, type="application/x-fmu-sharedlibrary", source="resources/" + c.fmu)
        out.append(f"      <ssd:Component{attrs}>")
        out.append("        <ssd:Connectors>")
        for k in c.connectors:
            t = f"<ssc:{k.type}{_a(unit=k.unit)}/>" if k.type in UNIT_TYPES else f"<ssc:{k.type}/>"
            t += "".join(f'<ssc:Dimension size="{int(d)}"/>' for d in k.dims)
            out.append(f"          <ssd:Connector{_a(name=k.name, kind=k.kind)}>{t}</ssd:Connector>")
        out.append("        </ssd:Connectors>")
        if canonical is not None and c.name in spec.parameter_sets[canonical]:
            out.append("        <ssd:ParameterBindings>")
            out.append(f"          <ssd:ParameterBinding{_a(source=binding_source(c.name))}/>")
            out.append("        </ssd:ParameterBindings>")
        others = [src for comp, v, src in files if comp == c.name and v != canonical]
        hint = None
        if c.step_size is not None:
            hint = (
                f'<ssc:Annotation type="{OSP_ANNOTATION}"><osp:StepSizeHint value="{_num(c.step_size)}"/>'
                "</ssc:Annotation>"
            )
        if hint and not others:
            out.append(f"        <ssd:Annotations>{hint}</ssd:Annotations>")
        elif others:
            out.append("        <ssd:Annotations>")
            if hint:
                out.append(f"          {hint}")
            out += [f'          <ssc:Annotation type="{VARIANTS_ANNOTATION}">', "            <auv:Variants>"]
            out += [f"              <auv:Variant{_a(source=src)}/>" for src in others]
            out += ["            </auv:Variants>", "          </ssc:Annotation>", "        </ssd:Annotations>"]
        out.append("      </ssd:Component>")
    out += ["    </ssd:Elements>", "    <ssd:Connections>"]
    for con in spec.connections:
        se, sc = con.start.split(".", 1)
        ee, ec = con.end.split(".", 1)
        attrs = _a(
            startElement=se,
            startConnector=sc,
            startIndices=" ".join(map(str, con.start_indices)) or None,
            endElement=ee,
            endConnector=ec,
            endIndices=" ".join(map(str, con.end_indices)) or None,
        )
        if con.factor is None and con.offset is None:
            out.append(f"      <ssd:Connection{attrs}/>")
        else:
            out.append(
                f"      <ssd:Connection{attrs}><ssc:LinearTransformation"
                f"{_a(factor=_num(con.factor if con.factor is not None else 1.0), offset=_num(con.offset or 0.0))}/>"
                "</ssd:Connection>"
            )
    out += ["    </ssd:Connections>", "  </ssd:System>"]
    if spec.units:
        out.append("  <ssd:Units>")
        for u, base in spec.units.items():
            out.append(
                f"    <ssc:Unit{_a(name=u)}><ssc:BaseUnit{_a(**{k: str(e) for k, e in base.items()})}/></ssc:Unit>"
            )
        out.append("  </ssd:Units>")
    out += [
        f"  <ssd:DefaultExperiment{_a(startTime=_num(spec.start_time), stopTime=_num(spec.stop_time))}>",
        f'    <ssd:Annotations><ssc:Annotation type="{OSP_ANNOTATION}">'
        f'<osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{_num(spec.base_step)}"/></osp:Algorithm>'
        "</ssc:Annotation></ssd:Annotations>",
        "  </ssd:DefaultExperiment>",
        "</ssd:SystemStructureDescription>",
        "",
    ]
    return "\n".join(out)


def system_files(spec):
    """{relative path: text} of the SSD and every .ssv of a system (FMUs not included)."""
    files = {"SystemStructure.ssd": ssd_text(spec)}
    version = ssp_version(spec)
    for comp, variant, source in _parameter_files(spec):
        files[source] = ssv_text(variant, spec.parameter_sets[variant][comp], version)
    return files


def write_ssd_folder(spec, folder):
    """Write the SSD and .ssv files under ``folder`` (an SSD folder without the FMUs)."""
    folder = Path(folder)
    for rel, text in system_files(spec).items():
        path = folder / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, "utf-8")


def pack_ssp(spec, fmu_dir, out_path):
    """Pack an .ssp: SystemStructure.ssd at the root, the .ssv and FMUs under resources/.

    ``fmu_dir``: the folder of every FMU, or {FMI version: folder}; a component's FMU is
    ``<folder of its fmi version>/<file name of c.fmu>`` and is packed as ``resources/<c.fmu>``
    (``c.fmu`` may name a subfolder, e.g. ``fmi3/AttitudeController.fmu``).

    Deterministic (sorted entries, fixed dates); written to a temporary name and renamed, so an
    interrupted build leaves no archive that looks complete.
    """
    out_path = Path(out_path)
    entries = {rel: text.encode("utf-8") for rel, text in system_files(spec).items()}
    for c in spec.components:
        if isinstance(fmu_dir, dict):
            if c.fmi not in fmu_dir:
                raise FileNotFoundError(
                    f"system {spec.name}: component {c.name} is an FMI {c.fmi} FMU; no folder given for it"
                )
            fmu = Path(fmu_dir[c.fmi]) / Path(c.fmu).name
        else:
            fmu = Path(fmu_dir) / c.fmu
        if not fmu.is_file():
            raise FileNotFoundError(f"system {spec.name}: component {c.name} needs {fmu}, which does not exist")
        entries[f"resources/{c.fmu}"] = fmu.read_bytes()
    return _write_archive(entries, out_path)


def _write_archive(entries, out_path):
    """Write {name: bytes} as a deterministic zip (sorted entries, fixed dates) via a temporary name."""
    out_path = Path(out_path)
    tmp = out_path.with_name(out_path.name + ".partial")
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(tmp, "w") as z:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            info.create_system = 3
            z.writestr(info, entries[name])
    tmp.replace(out_path)
    return out_path


def _q(prefix, tag):
    return f"{{{NS[prefix]}}}{tag}"


def rebind_ssp(ssp_path, variant, out_path):
    """Copy an .ssp written by this module with ``variant`` as its one bound parameter set.

    For importers that apply only the SSD's ParameterBindings (libcosim, Ecos, fmpy): each component
    is bound to its file of ``variant`` (no binding if the variant gives it none), and the files
    bound before join the component's ``auvcosim.variants`` list, so this project's master still
    offers every variant by name. Only ``SystemStructure.ssd`` changes; the archive is written to a
    temporary name and renamed.

    Raises
    ------
    ValueError
        If no component has a parameter file of ``variant`` (the message lists the known ones), or
        the archive is not one this module writes (not a zip, no SSD, a listed file missing or not XML).
    """
    from lxml import etree

    parser = etree.XMLParser(resolve_entities=False, no_network=True)
    try:
        with zipfile.ZipFile(ssp_path) as z:
            entries = {i.filename: z.read(i.filename) for i in z.infolist() if not i.is_dir()}
    except (zipfile.BadZipFile, OSError) as exc:
        raise ValueError(f"{ssp_path}: cannot be read as an .ssp archive ({exc})") from None

    def xml(name):
        if name not in entries:
            raise ValueError(f"{ssp_path}: has no entry '{name}'")
        try:
            return etree.fromstring(entries[name], parser)
        except etree.XMLSyntaxError as exc:
            raise ValueError(f"{ssp_path}: entry '{name}' is not well-formed XML ({exc})") from None

    root = xml("SystemStructure.ssd")

    def set_name(source):
        return xml(source).get("name")

    known, found = [], False
    for comp in root.iter(_q("ssd", "Component")):
        bindings = comp.find(_q("ssd", "ParameterBindings"))
        bound = [b.get("source") for b in ([] if bindings is None else bindings)]
        anns = comp.find(_q("ssd", "Annotations"))
        listing = None
        for ann in [] if anns is None else anns.findall(_q("ssc", "Annotation")):
            if ann.get("type") == VARIANTS_ANNOTATION:
                listing = ann
        listed = [] if listing is None else [v.get("source") for v in listing.iter(_q("auv", "Variant"))]
        names = {src: set_name(src) for src in bound + listed}
        known += [n for n in names.values() if n not in known]
        chosen = [src for src in bound + listed if names[src] == variant]
        found = found or bool(chosen)
        rest = [src for src in bound + listed if src not in chosen]
        if bindings is not None:
            comp.remove(bindings)
        if listing is not None:
            anns.remove(listing)
            if len(anns) == 0:
                comp.remove(anns)
                anns = None
        if chosen:
            bindings = etree.Element(_q("ssd", "ParameterBindings"))
            for src in chosen:
                etree.SubElement(bindings, _q("ssd", "ParameterBinding"), source=src)
            anchor = comp.find(_q("ssd", "ParameterMappings"))
            anchor = anchor if anchor is not None else anns
            if anchor is not None:
                anchor.addprevious(bindings)
            else:
                comp.append(bindings)
        if rest:
            if anns is None:
                anns = etree.SubElement(comp, _q("ssd", "Annotations"))
            ann = etree.SubElement(anns, _q("ssc", "Annotation"), type=VARIANTS_ANNOTATION)
            listing_el = etree.SubElement(ann, _q("auv", "Variants"))
            for src in rest:
                etree.SubElement(listing_el, _q("auv", "Variant"), source=src)
    if not found:
        raise ValueError(f"{ssp_path}: no variant {variant!r}; known: {', '.join(known)}")
    etree.indent(root, space="  ")
    entries["SystemStructure.ssd"] = etree.tostring(root, xml_declaration=True, encoding="UTF-8") + b"\n"
    return _write_archive(entries, out_path)
