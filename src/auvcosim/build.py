"""Build the project's FMUs reproducibly (the logic behind ``python build_fmus.py``).

For each FMU under ``fmus/``:

1. stage the FMU script under a module name unique to its content
   (``<class>_<hash>.py``) next to a copy of the bundled code (the pure models and the FMI glue,
   standard library plus pythonfmu only) as the package ``auvcosim_<hash>``, and rewrite the
   script's ``from auvcosim.... import`` lines to that package. All pythonfmu FMUs of a process
   share one interpreter and ``sys.modules``; with these names an FMU built from other sources
   never picks up another build's code (pythonfmu issue #228);
2. build it with ``pythonfmu.builder.FmuBuilder``;
3. write a complete modelDescription.xml from the class's variable specification: units and
   display units, min/max, descriptions, ``ModelStructure`` Outputs with ``dependencies`` that
   state the real direct feedthrough, InitialUnknowns, a GUID derived from the content, no
   timestamp;
4. add ``documentation/index.html`` (equations from the FMU folder's readme, variable table);
5. repack the archive deterministically (sorted entries, fixed dates and permissions) so two
   builds of the same source are byte-identical;
6. validate with ``fmpy.validation.validate_fmu``; any problem stops the build naming the FMU.
"""

import hashlib
import html
import re
import shutil
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = Path(__file__).resolve().parent
FMU_SOURCES = {  # model identifier -> script, relative to the repository root
    "AuvHeadingPlant": "fmus/plant/AuvHeadingPlant.py",
    "RudderActuator": "fmus/actuator/RudderActuator.py",
    "AttitudeController": "fmus/controller/AttitudeController.py",
    "Auv6DofPlant": "fmus/plant6dof/Auv6DofPlant.py",
    "ClimbGuidance": "fmus/guidance/ClimbGuidance.py",
}
BUNDLE_DIRS = ("models", "fmi")
ZIP_DATE = (1980, 1, 1, 0, 0, 0)


class BuildError(RuntimeError):
    """A build problem; the message names the FMU and the problem."""


@dataclass
class BuiltFmu:
    name: str
    path: Path
    guid: str
    problems: list


BUNDLE = "auvcosim_bundle"  # placeholder root of the bundled files until the hash is known
_IMPORT = re.compile(rb"^(\s*)(from|import)(\s+)auvcosim(?=[.\s])", re.M)


def _bundle_files():
    """(relative path, bytes) of every file bundled into each FMU, sorted."""
    files = [
        (
            f"{BUNDLE}/__init__.py",
            b'"""Bundled copy of auvcosim.models and auvcosim.fmi under a build-unique name."""\n',
        )
    ]
    for sub in BUNDLE_DIRS:
        for f in sorted((PACKAGE / sub).glob("*.py")):
            files.append((f"{BUNDLE}/{sub}/{f.name}", f.read_bytes()))
    return files


def rewrite_imports(script_bytes, package):
    """The FMU script with ``from auvcosim.x import y`` / ``import auvcosim.x`` aimed at ``package``."""
    return _IMPORT.sub(lambda m: m.group(1) + m.group(2) + m.group(3) + package.encode(), script_bytes)


def _source_hash(script_bytes, bundle):
    h = hashlib.sha256(script_bytes)
    for name, data in bundle:
        h.update(name.encode())
        h.update(data)
    return h.hexdigest()


def _fmt(value, typ):
    if typ == "Boolean":
        return "true" if value else "false"
    if typ == "Integer":
        return str(int(value))
    return repr(float(value))


def model_description(cls, name, guid, source_hash):
    """The modelDescription.xml element tree for an FMU class with a VARIABLES spec."""
    from .fmi.spec import DISPLAY, UNITS

    variables = cls.VARIABLES
    index = {v.name: i + 1 for i, v in enumerate(variables)}
    root = ET.Element(
        "fmiModelDescription",
        {
            "fmiVersion": "2.0",
            "modelName": name,
            "guid": guid,
            "description": cls.description,
            "author": cls.author,
            "version": cls.version,
            "license": cls.license,
            "generationTool": f"auvcosim build_fmus.py (pythonfmu) source {source_hash[:16]}",
            "variableNamingConvention": "flat",
            "numberOfEventIndicators": "0",
        },
    )
    ET.SubElement(
        root,
        "CoSimulation",
        {
            "modelIdentifier": name,
            "needsExecutionTool": "true",
            "canHandleVariableCommunicationStepSize": "true",
            "canInterpolateInputs": "false",
            "canBeInstantiatedOnlyOncePerProcess": "false",
            "canNotUseMemoryManagementFunctions": "true",
            "canGetAndSetFMUstate": "true",
            "canSerializeFMUstate": "true",
            "providesDirectionalDerivative": "false",
        },
    )
    used = sorted({v.unit for v in variables if v.type == "Real"})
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
    for vr, v in enumerate(variables):
        attrs = {"name": v.name, "valueReference": str(vr), "description": v.description}
        if v.kind == "parameter":
            attrs.update(causality="parameter", variability="fixed", initial="exact")
        else:
            attrs.update(causality=v.kind, variability="continuous" if v.type == "Real" else "discrete")
        sv = ET.SubElement(mv, "ScalarVariable", attrs)
        tattrs = {}
        if v.type == "Real":
            tattrs["unit"] = v.unit  # "1" for a dimensionless quantity (defined in UnitDefinitions)
            if v.unit in DISPLAY:
                tattrs["displayUnit"] = DISPLAY[v.unit]
        if v.type != "Boolean":
            if v.min is not None:
                tattrs["min"] = _fmt(v.min, v.type)
            if v.max is not None:
                tattrs["max"] = _fmt(v.max, v.type)
        if v.kind != "output":
            tattrs["start"] = _fmt(v.start, v.type)
        ET.SubElement(sv, v.type, tattrs)
    ms = ET.SubElement(root, "ModelStructure")
    outs = [v for v in variables if v.kind == "output"]
    if outs:
        o = ET.SubElement(ms, "Outputs")
        for v in outs:
            ET.SubElement(
                o, "Unknown", {"index": str(index[v.name]), "dependencies": " ".join(str(index[d]) for d in v.depends)}
            )
        iu = ET.SubElement(ms, "InitialUnknowns")
        for v in outs:
            deps = sorted({index[d] for d in v.init_depends})
            ET.SubElement(iu, "Unknown", {"index": str(index[v.name]), "dependencies": " ".join(str(d) for d in deps)})
    ET.indent(root, space="  ")
    return root


def documentation_html(cls, name, readme_text):
    """documentation/index.html: the readme (equations) and the variable table."""
    rows = []
    for vr, v in enumerate(cls.VARIABLES):
        rng = v.bounds_text()  # open bounds in parentheses: stated here, checked by the FMU, not declared
        start = "" if v.kind == "output" else html.escape(_fmt(v.start, v.type))
        rows.append(
            f"<tr><td>{html.escape(v.name)}</td><td>{vr}</td><td>{v.kind}</td><td>{v.type}</td>"
            f"<td>{html.escape(v.unit)}</td><td>{start}</td><td>{html.escape(rng)}</td>"
            f"<td>{html.escape(v.description)}</td></tr>"
        )
    return (
        '<!DOCTYPE html>\n<html><head><meta charset="utf-8"><title>'
        + html.escape(name)
        + "</title><style>body{font-family:sans-serif;max-width:60em}td,th{border:1px solid #ccc;"
        "padding:2px 6px}table{border-collapse:collapse}pre{background:#f6f6f6;padding:8px}</style>"
        "</head><body>\n<h1>"
        + html.escape(name)
        + "</h1>\n<p>"
        + html.escape(cls.description)
        + "</p>\n<h2>Readme (equations by the paper's numbers)</h2>\n<pre>"
        + html.escape(readme_text)
        + "</pre>\n<h2>Variables</h2>\n<table><tr><th>name</th><th>vr</th><th>causality</th><th>type</th>"
        "<th>unit</th><th>start</th><th>range</th><th>description</th></tr>\n"
        + "\n".join(rows)
        + "\n</table>\n</body></html>\n"
    ).encode("utf-8")


def _guid(entries):
    h = hashlib.sha256()
    for name, data in entries:
        h.update(name.encode())
        h.update(hashlib.sha256(data).digest())
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=4)) + "}"


def _write_zip(path, entries):
    tmp = path.with_suffix(".fmu.partial")
    with zipfile.ZipFile(tmp, "w") as z:
        for name, data in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            info.create_system = 3
            z.writestr(info, data)
    tmp.replace(path)


def build_fmu(name, out_dir, validate=True, patch=None, script=None):
    """Build one FMU into ``out_dir``; returns a BuiltFmu. Raises BuildError on any problem.

    ``patch(relative_path, data) -> data`` may rewrite bundled files (tests use it to build an
    "older version" of the package beside the current one).
    """
    from pythonfmu.builder import FmuBuilder

    if script is None:
        if name not in FMU_SOURCES:
            raise BuildError(f"{name}: unknown FMU; known: {', '.join(FMU_SOURCES)}")
        script = ROOT / FMU_SOURCES[name]
    script = Path(script)
    if not script.is_file():
        raise BuildError(f"{name}: FMU script {script} not found")
    bundle = _bundle_files()
    if patch is not None:
        bundle = [(rel, patch(rel, data)) for rel, data in bundle]
    script_bytes = script.read_bytes()
    shash = _source_hash(script_bytes, bundle)
    module = f"{name.lower()}_{shash[:12]}"
    package = f"auvcosim_{shash[:12]}"
    bundle = [(package + rel[len(BUNDLE) :], data) for rel, data in bundle]
    staged_script = rewrite_imports(script_bytes, package)
    if re.search(rb"\bauvcosim[.]", re.sub(rb"(?m)#.*$|\"\"\"[\s\S]*?\"\"\"", b"", staged_script)):
        raise BuildError(
            f"{name}: {script} refers to auvcosim other than by 'from auvcosim.x import y' "
            "lines; the FMU would depend on the installed package"
        )
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=f"auvcosim_build_{name}_") as tmp:
        tmp = Path(tmp)
        stage = tmp / "stage"
        (stage / package).mkdir(parents=True)
        (stage / f"{module}.py").write_bytes(staged_script)
        for rel, data in bundle:
            f = stage / rel
            f.parent.mkdir(parents=True, exist_ok=True)
            f.write_bytes(data)
        raw = tmp / "raw"
        raw.mkdir()
        try:
            built = FmuBuilder.build_FMU(
                stage / f"{module}.py",
                dest=raw,
                project_files=[stage / package],
                canGetAndSetFMUstate=True,
                canSerializeFMUstate=True,
            )
        except Exception as exc:  # pythonfmu raises bare exceptions; report which FMU failed
            raise BuildError(f"{name}: pythonfmu build failed: {type(exc).__name__}: {exc}") from exc
        finally:
            if str(stage) in sys.path:
                sys.path.remove(str(stage))
        cls = getattr(sys.modules[module], name)
        with zipfile.ZipFile(built) as z:
            entries = [
                (i.filename, z.read(i.filename))
                for i in z.infolist()
                if not i.is_dir() and i.filename != "modelDescription.xml" and "__pycache__" not in i.filename
            ]
    readme = script.parent / "readme.md"
    if not readme.is_file():
        raise BuildError(f"{name}: {readme} is missing (each FMU folder documents its equations)")
    entries.append(("documentation/index.html", documentation_html(cls, name, readme.read_text("utf-8"))))
    placeholder = "{00000000-0000-0000-0000-000000000000}"
    md0 = ET.tostring(model_description(cls, name, placeholder, shash), encoding="utf-8", xml_declaration=True)
    guid = _guid(entries + [("modelDescription.xml", md0)])
    md = md0.replace(placeholder.encode(), guid.encode())
    entries.append(("modelDescription.xml", md + b"\n"))
    path = out_dir / f"{name}.fmu"
    _write_zip(path, entries)
    problems = []
    if validate:
        from fmpy.validation import validate_fmu

        problems = list(validate_fmu(str(path)))
        if problems:
            path.unlink()
            raise BuildError(
                f"{name}: fmpy.validation.validate_fmu reports {len(problems)} problem(s): "
                + "; ".join(str(p) for p in problems)
            )
    return BuiltFmu(name, path, guid, problems)


def build_all(out_dir, names=None, validate=True, log=print):
    """Build every FMU (or ``names``) into ``out_dir``; returns {name: BuiltFmu}."""
    result = {}
    for name in names or FMU_SOURCES:
        fmu = build_fmu(name, out_dir, validate=validate)
        log(f"{name}: {fmu.path} guid {fmu.guid}, validate_fmu: {len(fmu.problems)} problems")
        result[name] = fmu
    return result


SSD_FOLDER = ROOT / "ssp"


def systems():
    """{name: SystemSpec} of every SSP system the build packs."""
    from .systems.climb import climb_system
    from .systems.heading import heading_system

    return {"heading": heading_system(), "climb": climb_system()}


def build_systems(fmu_dir, out_dir, log=print, ssd_folder=SSD_FOLDER):
    """Pack every system as ``out_dir/<name>.ssp`` and check it with fmpy's SSD reader.

    Also rewrites ``ssd_folder/<name>/`` (SSD + .ssv, no FMUs) when ``ssd_folder`` is given.
    """
    from fmpy.ssp.ssd import read_ssd

    from .systems.sspwriter import pack_ssp, write_ssd_folder

    out = {}
    for name, spec in systems().items():
        try:
            path = pack_ssp(spec, fmu_dir, Path(out_dir) / f"{name}.ssp")
            read_ssd(str(path), validate=True)
        except Exception as exc:
            raise BuildError(f"system {name}: {type(exc).__name__}: {exc}") from exc
        if ssd_folder is not None:
            target = Path(ssd_folder) / name
            if target.exists():
                shutil.rmtree(target)
            write_ssd_folder(spec, target)
        log(f"{name}: {path} ({len(spec.parameter_sets)} parameter sets), read_ssd(validate=True): ok")
        out[name] = path
    return out
