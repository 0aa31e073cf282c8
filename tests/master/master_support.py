"""Helpers for the master's tests: build the fixture FMUs and write small SSD/SSP files.

The fixture FMUs are pythonfmu scripts in ``fixtures/`` (module names prefixed
``mfx_`` because all pythonfmu FMUs of a process share one ``sys.modules``).
pythonfmu writes no output ``dependencies``; :func:`declare_dependencies`
rewrites modelDescription.xml inside the .fmu so feedthrough is declared.
"""

from __future__ import annotations

import zipfile
from collections.abc import Iterable, Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

from lxml import etree
from pythonfmu.builder import FmuBuilder

FIXTURES = Path(__file__).resolve().parent / "fixtures"

# fixture script -> {output: inputs it depends on}
DEPENDENCIES: dict[str, dict[str, Sequence[str]]] = {
    "mfx_ramp": {"y": (), "n": (), "odd": ()},
    "mfx_gain": {"y": ("u",)},
    "mfx_integrator": {"x": (), "h_last": (), "t_last": ()},
    "mfx_faulty": {"y": ()},
    "mfx_types": {"yi": ("ui",), "yb": ("ub",), "ylen": ()},
    "mfx_pair": {"y1": ("u1",), "y2": ("u1", "u2")},
}

SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
VARIANTS = "urn:auvcosim:ssp:variants"


def declare_dependencies(fmu: Path, deps: dict[str, Sequence[str]]) -> None:
    """Rewrite ModelStructure of ``fmu`` with Outputs and InitialUnknowns carrying ``deps``."""
    with zipfile.ZipFile(fmu) as zf:
        entries = [(info, zf.read(info.filename)) for info in zf.infolist()]
    out = []
    for info, data in entries:
        if info.filename == "modelDescription.xml":
            root = etree.fromstring(data)
            variables = root.find("ModelVariables").findall("ScalarVariable")
            index = {v.get("name"): i + 1 for i, v in enumerate(variables)}
            old = root.find("ModelStructure")
            if old is not None:
                root.remove(old)
            structure = etree.SubElement(root, "ModelStructure")
            outputs = etree.SubElement(structure, "Outputs")
            initial = etree.SubElement(structure, "InitialUnknowns")
            for name, inputs in deps.items():
                attrs = {"index": str(index[name]), "dependencies": " ".join(str(index[i]) for i in inputs)}
                etree.SubElement(outputs, "Unknown", attrs)
                etree.SubElement(initial, "Unknown", attrs)
            data = etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
        out.append((info, data))
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        for info, data in out:
            zf.writestr(info, data)


def build_fixture_fmus(dest: Path) -> dict[str, Path]:
    """Build every fixture FMU into ``dest``; returns script stem -> .fmu path."""
    built = {}
    for stem, deps in DEPENDENCIES.items():
        fmu = Path(FmuBuilder.build_FMU(FIXTURES / f"{stem}.py", dest=dest, project_files=[]))
        declare_dependencies(fmu, deps)
        built[stem] = fmu
    return built


# ----------------------------------------------------------------------------- SSD writing

Conn = tuple[str, str] | tuple[str, str, dict]


def _connector_xml(name: str, kind: str, type_: str = "Real", unit: str | None = None) -> str:
    unit_attr = f" unit={quoteattr(unit)}" if unit else ""
    type_xml = f"<ssc:{type_}{unit_attr}/>" if type_ else ""
    return f'<ssd:Connector name="{name}" kind="{kind}">{type_xml}</ssd:Connector>'


def ssv_xml(set_name: str, values: dict[str, object]) -> str:
    """An ssv:ParameterSet document; values typed by their Python type."""
    params = []
    for name, value in values.items():
        if isinstance(value, bool):
            elem = f'<ssv:Boolean value="{str(value).lower()}"/>'
        elif isinstance(value, int):
            elem = f'<ssv:Integer value="{value}"/>'
        elif isinstance(value, float):
            elem = f'<ssv:Real value="{value!r}"/>'
        else:
            elem = f"<ssv:String value={quoteattr(str(value))}/>"
        params.append(f'<ssv:Parameter name="{name}">{elem}</ssv:Parameter>')
    return (
        f'<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet xmlns:ssv="{SSV}" version="1.0" '
        f'name="{set_name}"><ssv:Parameters>{"".join(params)}</ssv:Parameters></ssv:ParameterSet>\n'
    )


def write_system(
    folder: Path,
    fmus: dict[str, Path],
    components: list[dict],
    connections: Iterable[Conn] = (),
    *,
    start: float = 0.0,
    stop: float | None = 1.0,
    step: float | None = 0.1,
    units: dict[str, dict] | None = None,
    ssp: bool = False,
    wrap_algorithm: bool = True,
) -> Path:
    """Write a system folder (SystemStructure.ssd + resources/), optionally zipped to ``<folder>.ssp``.

    ``components`` items: ``{"name", "fmu" (fixture stem), "connectors": [(name, kind, type, unit?)],
    "hint": float, "bindings": [(set_name, {param: value})], "variants": [(set_name, {param: value})]
    (files listed in the component's auvcosim.variants annotation), "source": override}``.
    ``connections`` items: ``("a.y", "b.u")`` or ``("a.y", "b.u", {"factor": 2, "offset": 1,
    "suppress": True})``. ``units``: ``{"deg": {"rad": 1, "factor": 0.0174...}}``.
    Returns the folder, or the .ssp path if ``ssp``.
    """
    folder.mkdir(parents=True, exist_ok=True)
    res = folder / "resources"
    res.mkdir(exist_ok=True)
    elements = []
    for comp in components:
        name = comp["name"]
        source = comp.get("source")
        if source is None:
            target = res / f"{comp['fmu']}.fmu"
            if not target.exists():
                target.write_bytes(fmus[comp["fmu"]].read_bytes())
            source = f"resources/{comp['fmu']}.fmu"
        connectors = "".join(_connector_xml(*c) for c in comp.get("connectors", ()))
        bindings = []
        for set_name, values in comp.get("bindings", ()):
            ssv = f"{name}_{set_name}.ssv"
            (res / ssv).write_text(ssv_xml(set_name, values))
            bindings.append(f'<ssd:ParameterBinding source="resources/{ssv}"/>')
        binding_xml = f"<ssd:ParameterBindings>{''.join(bindings)}</ssd:ParameterBindings>" if bindings else ""
        hint = comp.get("hint")
        anns = []
        if hint:
            anns.append(
                '<ssc:Annotation type="com.opensimulationplatform">'
                f'<osp:StepSizeHint value="{hint!r}"/></ssc:Annotation>'
            )
        listed = []
        for set_name, values in comp.get("variants", ()):
            (res / "variants" / set_name).mkdir(parents=True, exist_ok=True)
            (res / "variants" / set_name / f"{name}.ssv").write_text(ssv_xml(set_name, values))
            listed.append(f'<auv:Variant source="resources/variants/{set_name}/{name}.ssv"/>')
        if listed:
            anns.append(
                f'<ssc:Annotation type="auvcosim.variants"><auv:Variants xmlns:auv="{VARIANTS}">{"".join(listed)}'
                "</auv:Variants></ssc:Annotation>"
            )
        ann = f"<ssd:Annotations>{''.join(anns)}</ssd:Annotations>" if anns else ""
        elements.append(
            f'<ssd:Component name="{name}" source="{source}">'
            f"<ssd:Connectors>{connectors}</ssd:Connectors>{binding_xml}{ann}</ssd:Component>"
        )
    conns = []
    for c in connections:
        (se, sc), (ee, ec) = c[0].split(".", 1), c[1].split(".", 1)
        opts = c[2] if len(c) > 2 else {}
        suppress = ' suppressUnitConversion="true"' if opts.get("suppress") else ""
        lt = ""
        if "factor" in opts or "offset" in opts:
            lt = (
                f'<ssc:LinearTransformation factor="{opts.get("factor", 1.0)!r}" offset="{opts.get("offset", 0.0)!r}"/>'
            )
        conns.append(
            f'<ssd:Connection startElement="{se}" startConnector="{sc}" endElement="{ee}" '
            f'endConnector="{ec}"{suppress}>{lt}</ssd:Connection>'
        )
    unit_xml = ""
    if units:
        defs = "".join(
            f'<ssc:Unit name="{n}"><ssc:BaseUnit {" ".join(f"{k}={quoteattr(repr(v))}" for k, v in u.items())}/>'
            f"</ssc:Unit>"
            for n, u in units.items()
        )
        unit_xml = f"<ssd:Units>{defs}</ssd:Units>"
    stop_attr = f' stopTime="{stop!r}"' if stop is not None else ""
    algo = ""
    if step is not None:
        algo = f'<osp:FixedStepAlgorithm baseStepSize="{step!r}"/>'
        if wrap_algorithm:
            algo = f"<osp:Algorithm>{algo}</osp:Algorithm>"
        algo = (
            f'<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">{algo}'
            f"</ssc:Annotation></ssd:Annotations>"
        )
    ssd = (
        f'<?xml version="1.0" encoding="UTF-8"?>\n'
        f'<ssd:SystemStructureDescription xmlns:ssd="{SSD}" xmlns:ssc="{SSC}" xmlns:ssv="{SSV}" '
        f'xmlns:osp="{OSP}" version="1.0" name="test">'
        f'<ssd:System name="test"><ssd:Elements>{"".join(elements)}</ssd:Elements>'
        f"<ssd:Connections>{''.join(conns)}</ssd:Connections></ssd:System>{unit_xml}"
        f'<ssd:DefaultExperiment startTime="{start!r}"{stop_attr}>{algo}</ssd:DefaultExperiment>'
        f"</ssd:SystemStructureDescription>\n"
    )
    (folder / "SystemStructure.ssd").write_text(ssd)
    if not ssp:
        return folder
    archive = folder.with_suffix(".ssp")
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as zf:
        for f in sorted(folder.rglob("*")):
            if f.is_file():
                zf.write(f, f.relative_to(folder).as_posix())
    return archive


# connector lists of the fixture FMUs, for convenience
RAMP = [("y", "output", "Real")]
FAULTY = [("u", "input", "Real"), ("y", "output", "Real")]
GAIN = [("u", "input", "Real"), ("y", "output", "Real")]
INTEGRATOR = [("u", "input", "Real"), ("x", "output", "Real")]
PAIR = [("u1", "input", "Real"), ("u2", "input", "Real"), ("y1", "output", "Real"), ("y2", "output", "Real")]


def chain_system(
    folder: Path,
    fmus: dict[str, Path],
    *,
    slope: float = 1.0,
    k: float = 3.0,
    stop: float = 1.0,
    step: float = 0.1,
    ssp: bool = False,
) -> Path:
    """ramp (slope) -> gain (k, feedthrough) -> integrator (no feedthrough), one variant 'base'."""
    return write_system(
        folder,
        fmus,
        [
            dict(name="src", fmu="mfx_ramp", connectors=RAMP, bindings=[("base", {"slope": slope})]),
            dict(name="gain", fmu="mfx_gain", connectors=GAIN, bindings=[("base", {"k": k})]),
            dict(name="int", fmu="mfx_integrator", connectors=INTEGRATOR),
        ],
        [("src.y", "gain.u"), ("gain.y", "int.u")],
        stop=stop,
        step=step,
        ssp=ssp,
    )
