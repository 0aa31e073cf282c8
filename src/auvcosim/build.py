"""Build the project's FMUs reproducibly (the logic behind ``python build_fmus.py``).

For each FMU under ``fmus/``:

1. stage the FMU script as ``auvcosim_<hash>/<class>.py`` in a copy of the bundled code (the
   pure models and the FMI glue, standard library plus pythonfmu only), the package
   ``auvcosim_<hash>`` unique to the content, rewrite the script's ``from auvcosim.... import``
   lines to that package, and give pythonfmu a stub slave module ``<class>_<hash>.py`` that
   imports the class (:func:`slave_module`). All pythonfmu FMUs of a process
   share one interpreter and ``sys.modules``; with these names an FMU built from other sources
   never picks up another build's code (https://github.com/NTNU-IHB/PythonFMU/issues/228);
2. build it with ``pythonfmu.builder.FmuBuilder``;
3. write a complete modelDescription.xml from the class's variable specification: units and
   display units, min/max, descriptions, ``ModelStructure`` Outputs with ``dependencies`` that
   state the real direct feedthrough, InitialUnknowns, a GUID derived from the content, no
   timestamp;
4. add ``documentation/index.html`` (equations from the FMU folder's readme, variable table);
5. put the project's C FMI layer with its python backend (:mod:`auvcosim.fmi.layer`) in place of
   pythonfmu's library: pythonfmu's ``binaries/<platform>/<id>.{so,dll}`` (its C++ wrapper) is
   dropped and the layer, compiled for this FMU (GUID, variable table, state identity, slave module
   and class), is ``binaries/<platform>/<id>.{so,dll}``; it serves the FMU's Python class in
   ``resources/`` itself through the CPython stable ABI;
6. repack the archive deterministically (sorted entries, fixed dates and permissions) so two
   builds of the same source with the same compilers are byte-identical;
7. validate with ``fmpy.validation.validate_fmu``; any problem stops the build naming the FMU.

The GUID is a hash of every entry of the archive in name order (independent of the order in
which pythonfmu or the interpreter lists them) and of the layer's C source, computed before the
layer is compiled and then compiled into it: it depends on the content, never on the compiler's
output, so an FMU built with another gcc has the same GUID and another binary.
"""

import hashlib
import os
import re
import shutil
import sys
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from . import sources
from .fmi import layer as _layer

ROOT = sources.root()  # holds fmus/ and fmus3/ (the repository, or the wheel's copy)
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
#: platforms the build compiles the C FMI layer for (pythonfmu's binaries of others are left out of the FMU)
PLATFORMS = ("linux64", "win64")
#: what a build makes unless AUVCOSIM_FMU_PLATFORMS (comma-separated) or build_fmus.py --platforms says
#: otherwise: linux64 needs only gcc, which every supported machine has; win64 needs MinGW-w64
DEFAULT_PLATFORMS = ("linux64",)


class BuildError(RuntimeError):
    """A build problem; the message names the FMU and the problem."""


@dataclass
class BuiltFmu:
    name: str
    path: Path
    guid: str
    problems: list
    platforms: tuple = ()
    state_check: bool = False  # the layer checks serialized states (the FMU's encoder writes AUVS)
    layer: dict = field(default_factory=dict)  # platform -> SHA-256 (hex) of the layer's library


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


def slave_module(name, package):
    """The slave module (``resources/<module>.py``, named by ``slavemodule.txt``): imports the FMU class.

    The FMU script itself lives in the bundled package; the C FMI layer imports this module once per
    process (the first instantiation) and takes the class ``name`` from it.
    """
    return (
        f'"""The slave module of {name}: imports the FMU class (see auvcosim.build.slave_module)."""\n\n'
        f"from {package}.{name} import {name}  # noqa: F401\n"
    ).encode("ascii")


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
            continuous = v.type == "Real" and not (getattr(cls, "SAMPLED", False) and v.kind == "output")
            attrs.update(causality=v.kind, variability="continuous" if continuous else "discrete")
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


def documentation_html(cls, name, readme_text, md_bytes):
    """documentation/index.html: title, description, the readme's equations, and the variables and
    units of the model description ``md_bytes`` (:mod:`auvcosim.fmudoc`)."""
    from .fmudoc import index_html

    return index_html(name, "2.0", cls.description, readme_text, md_bytes)


LICENSES = "documentation/licenses"  # the FMI 3.0 folder of licence texts (FMI 2.0 FMUs use the same)
#: the licence attribute of the FMI 2.0 model descriptions (the FMI 3.0 ones: auvcosim.fmi3.adapter)
LICENSE_FMI2 = "MIT (model); bundled: pythonfmu MIT; see documentation/licenses"
CPPFMU_NOTICE = """cppfmu - Mozilla Public License, version 2.0 (MPL-2.0)

The library in this FMU's binaries/<platform>/ folder that {wrapper} built (its C++ FMI
export layer, shipped as {shipped}) contains cppfmu, a C++ wrapper of the FMI C API by
the cppfmu authors (SINTEF Ocean and others), distributed under the Mozilla Public License,
version 2.0.

  Licence text: https://mozilla.org/MPL/2.0/
  Source of cppfmu: https://github.com/viproma/cppfmu
  Source of the export layer that includes it: {wrapper_source}

cppfmu is used unmodified as the wrapper ships it; its source files carry the MPL-2.0 notice
"This Source Code Form is subject to the terms of the Mozilla Public License, v. 2.0. If a copy
of the MPL was not distributed with this file, You can obtain one at https://mozilla.org/MPL/2.0/."
The rest of this FMU is under the licences of the other files in this folder.
"""


def _license_text(dist_name):
    """The licence file of the installed distribution ``dist_name`` (its dist-info), as bytes."""
    from importlib import metadata

    try:
        dist = metadata.distribution(dist_name)
    except metadata.PackageNotFoundError:
        raise BuildError(f"{dist_name} is not installed; its licence text cannot be bundled") from None
    files = sorted(str(f) for f in (dist.files or ()) if Path(str(f)).name.upper().startswith(("LICENSE", "LICENCE")))
    if not files:
        raise BuildError(f"{dist_name}: no LICENSE file in its installed metadata")
    return Path(dist.locate_file(files[0])).read_bytes()


def license_entries(bundled, wrapper=None, wrapper_source=None, shipped=None):
    """(archive path, bytes) of ``documentation/licenses/``: this project's licence (MIT), the
    licence of every bundled distribution (``bundled``, names as installed, from their dist-info)
    and, when the C++ export layer of ``wrapper`` is shipped, the MPL-2.0 notice of cppfmu it contains."""
    ours = ROOT / "LICENSE"
    out = [(f"{LICENSES}/LICENSE-auvcosim.txt", ours.read_bytes() if ours.is_file() else _license_text("auvcosim"))]
    for dist_name in bundled:
        out.append((f"{LICENSES}/LICENSE-{dist_name}.txt", _license_text(dist_name)))
    if wrapper is not None:
        notice = CPPFMU_NOTICE.format(wrapper=wrapper, wrapper_source=wrapper_source, shipped=shipped)
        out.append((f"{LICENSES}/NOTICE-cppfmu-MPL-2.0.txt", notice.encode("utf-8")))
    return out


def _guid(entries, extra=b""):
    """GUID from the archive entries, taken in name order (the order pythonfmu's zip lists them
    in differs between interpreters), and ``extra`` bytes (the layer's source digest)."""
    h = hashlib.sha256()
    for name, data in sorted(entries):
        h.update(name.encode())
        h.update(hashlib.sha256(data).digest())
    h.update(extra)
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=4)) + "}"


def platforms_from_env():
    """The platforms to build: AUVCOSIM_FMU_PLATFORMS (comma-separated) or :data:`DEFAULT_PLATFORMS`."""
    raw = os.environ.get("AUVCOSIM_FMU_PLATFORMS", "").strip()
    if not raw:
        return DEFAULT_PLATFORMS
    chosen = tuple(p.strip() for p in raw.split(",") if p.strip())
    bad = [p for p in chosen if p not in _layer.PLATFORMS]
    if bad or not chosen:
        raise BuildError(
            f"AUVCOSIM_FMU_PLATFORMS={raw!r}: {', '.join(bad) or 'nothing'} is not a platform "
            f"(choose from {', '.join(_layer.PLATFORMS)})"
        )
    return chosen


def _drop_wrapper(name, entries):
    """The entries without pythonfmu's libraries (its C++ wrapper): the C FMI layer replaces them."""
    out = []
    for rel, data in entries:
        parts = rel.split("/")
        if parts[0] == "binaries":
            if len(parts) != 3 or parts[2].rsplit(".", 1)[0] != name:
                raise BuildError(f"{name}: unexpected file {rel} in pythonfmu's binaries")
            continue
        out.append((rel, data))
    return out


def _state_check(cls, module_dir, identity):
    """Whether the FMU class's state encoder writes the AUVS format the layer checks.

    A probe instance (as pythonfmu's builder makes one) encodes its initial state; bytes that
    start with the magic must then pass every check the layer makes, or the build stops (the
    encoder and the C checker disagree).
    """
    try:
        probe = cls(instance_name="build-probe", resources=str(module_dir))
        blob = cls._fmu_state_to_bytes(probe._get_fmu_state())
    except Exception as exc:
        raise BuildError(f"{identity}: encoding a probe state failed: {type(exc).__name__}: {exc}") from exc
    if bytes(blob[:4]) != _layer.STATE_MAGIC:
        return False
    problem = _layer.state_problem(bytes(blob), identity)
    if problem:
        raise BuildError(f"{identity}: the FMU's state encoder writes bytes the layer would refuse: {problem}")
    return True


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


def build_fmu(name, out_dir, validate=True, patch=None, script=None, platforms=None):
    """Build one FMU into ``out_dir``; returns a BuiltFmu. Raises BuildError on any problem.

    ``patch(relative_path, data) -> data`` may rewrite bundled files (tests use it to build an
    "older version" of the package beside the current one). ``platforms``: binaries to build
    (default :func:`platforms_from_env`).
    """
    from pythonfmu.builder import FmuBuilder

    platforms = tuple(platforms) if platforms is not None else platforms_from_env()
    missing = {}
    for platform in platforms:  # before any work: a missing compiler is named at once, with what works
        try:
            _layer.compiler_for(platform)
        except _layer.LayerBuildError as exc:
            missing[platform] = exc
    if missing:
        others = [p for p in platforms if p not in missing]
        if others:
            raise BuildError(f"{name}: {next(iter(missing.values()))}; or build only {','.join(others)} "
                             f"(--platforms {','.join(others)})")  # fmt: skip
        raise BuildError(f"{name}: {next(iter(missing.values()))}")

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
        (stage / package / f"{name}.py").write_bytes(staged_script)
        (stage / f"{module}.py").write_bytes(slave_module(name, package))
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
        identity = f"{name}:{shash[:12]}"
        state_check = _state_check(cls, stage, identity)
        with zipfile.ZipFile(built) as z:
            entries = [
                (i.filename, z.read(i.filename))
                for i in z.infolist()
                if not i.is_dir() and i.filename != "modelDescription.xml" and "__pycache__" not in i.filename
            ]
    entries = _drop_wrapper(name, entries)
    readme = script.parent / "readme.md"
    if not readme.is_file():
        raise BuildError(f"{name}: {readme} is missing (each FMU folder documents its equations)")
    placeholder = "{00000000-0000-0000-0000-000000000000}"
    md0 = ET.tostring(model_description(cls, name, placeholder, shash), encoding="utf-8", xml_declaration=True)
    entries.append(("documentation/index.html", documentation_html(cls, name, readme.read_text("utf-8"), md0)))
    entries += license_entries(("pythonfmu",))
    guid = _guid(entries + [("modelDescription.xml", md0)], _layer.source_digest())
    md = md0.replace(placeholder.encode(), guid.encode())
    entries.append(("modelDescription.xml", md + b"\n"))
    try:
        spec = _layer.spec_from_model_description(md, identity, state_check, module, name)
    except _layer.LayerBuildError as exc:
        raise BuildError(f"{name}: {exc}") from None
    libs = {}
    for platform in platforms:
        try:
            lib = _layer.compile_layer(spec, platform)
        except _layer.LayerBuildError as exc:
            raise BuildError(f"{name}: {exc}") from None
        entries.append((_layer.binary_path(spec, platform), lib))
        libs[platform] = hashlib.sha256(lib).hexdigest()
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
    return BuiltFmu(name, path, guid, problems, platforms, state_check, libs)


def build_all(out_dir, names=None, validate=True, log=print, platforms=None):
    """Build every FMU (or ``names``) into ``out_dir``; returns {name: BuiltFmu}."""
    result = {}
    for name in names or FMU_SOURCES:
        fmu = build_fmu(name, out_dir, validate=validate, platforms=platforms)
        log(
            f"{name}: {fmu.path} guid {fmu.guid}, validate_fmu: {len(fmu.problems)} problems, "
            f"C FMI layer: {'+'.join(fmu.platforms)}, state format check: {'on' if fmu.state_check else 'off'}"
        )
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
