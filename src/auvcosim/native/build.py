"""Build the native FMUs: the five models in C behind the C FMI layer, no Python in the host.

For each pythonfmu FMU ``DIR/fmus/<Id>.fmu`` (FMI 2.0) and ``DIR/fmus3/<Id>.fmu`` (FMI 3.0) this
writes ``DIR/native/fmus/<Id>Native.fmu`` and ``DIR/native/fmus3/<Id>Native.fmu``, and packs the
SSP systems of :func:`auvcosim.build.systems` with the native FMUs as ``DIR/native/ssp/<name>.ssp``
(the same components, connections and parameter sets).

How a native FMU is tied to its pythonfmu twin:

* its ``modelDescription.xml`` *is* the pythonfmu FMU's, with only the model identifier
  (``<Id>Native``), the GUID / instantiation token, ``needsExecutionTool="false"``, the generation
  tool and the list of source files changed; so the variables, value references, start values,
  units, bounds and dependencies cannot drift;
* the backend's variable list (``fmi/backend_<model>.c``, the ``VARS`` X-macro) is compared with
  that model description variable for variable (name, value reference, causality, type); a
  mismatch stops the build;
* the start values and the output groups and their feedthrough (what a set makes stale) come from
  the model description and the FMU class, in a generated ``fmu_table.c``.

The binaries are compiled with the IEEE flags of :mod:`auvcosim.native`, link only the C library
and libm, bind libm's functions to their oldest symbol versions (``native/fmi/glibc_compat.h``) and
are stripped and marked not unloadable (``-z nodelete``: a host that unloads and reloads the library
while an instance exists keeps the one copy). Two builds give the same bytes: sorted archive
entries, fixed dates, content-derived GUIDs, no paths or build ids that vary.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib.util
import os
import re
import shutil
import subprocess
import tempfile
import uuid
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from . import IEEE_FLAGS, MODELS, X86_64_FLAGS, NativeBuildError, compiler

HERE = Path(__file__).resolve().parent
LAYER = HERE / "fmi"
ZIP_DATE = (1980, 1, 1, 0, 0, 0)
SUFFIX = "Native"
RESOURCE_FILE = "auvcosim-native.txt"  # NB_RESOURCE_FILE of fmu_table.c (fmi/resources.h)

#: pythonfmu FMU (model identifier) -> (backend, the model sources it needs, its FMU script)
NATIVE_FMUS = {
    "AuvHeadingPlant": ("heading", ("heading.c",), "fmus/plant/AuvHeadingPlant.py"),
    "RudderActuator": ("actuator", ("actuator.c",), "fmus/actuator/RudderActuator.py"),
    "AttitudeController": ("controller", ("controller.c",), "fmus/controller/AttitudeController.py"),
    "Auv6DofPlant": ("sixdof", ("sixdof.c",), "fmus/plant6dof/Auv6DofPlant.py"),
    "ClimbGuidance": ("guidance", ("guidance.c", "sixdof.c"), "fmus/guidance/ClimbGuidance.py"),
}
LAYER_SOURCES = ("fmi2.c", "fmi3.c", "instance.c", "checks.c", "state.c", "registry.c", "resources.c")

#: (FMI version, folder of the pythonfmu FMUs and of the native ones under native/)
FMI_FOLDERS = ((2, "fmus"), (3, "fmus3"))

#: FMI 2.0 platform folder -> FMI 3.0 platform tuple
FMI3_PLATFORM = {"linux64": "x86_64-linux", "win64": "x86_64-windows"}

#: platform -> (compiler, library file name pattern, extra flags)
PLATFORMS = {
    "linux64": ("gcc", "{}.so", ["-fPIC", "-fvisibility=hidden", "-Wl,-z,nodelete", "-Wl,--build-id=none", "-s"]),
    "win64": (
        "x86_64-w64-mingw32-gcc",
        "{}.dll",
        ["-D__USE_MINGW_ANSI_STDIO=1", "-static-libgcc", "-Wl,--no-insert-timestamp", "-s"],
    ),
}


def native_id(name: str) -> str:
    return name + SUFFIX


def compiler_for(platform: str) -> str | None:
    """The compiler of ``platform``, or None when it is not installed (win64 needs MinGW-w64)."""
    if platform == "linux64":
        try:
            return compiler()
        except NativeBuildError:
            return None
    return shutil.which(PLATFORMS[platform][0])


def available_platforms() -> tuple[str, ...]:
    """Every platform whose compiler is installed (linux64 with gcc; win64 with MinGW-w64)."""
    return tuple(p for p in PLATFORMS if compiler_for(p) is not None)


# ---------------------------------------------------------------------------- the backend's variables

_VAR = re.compile(r"\b(IN|OUT)\((\w+)\)|\bPAR\((\w+),\s*(REAL|INTEGER|BOOLEAN)\)")
_TYPES = {"REAL": "Real", "INTEGER": "Integer", "BOOLEAN": "Boolean"}


def backend_variables(backend: str) -> list[tuple[str, str, str]]:
    """``[(name, causality, FMI 2.0 type)]`` of ``fmi/backend_<backend>.c``'s VARS list, in value-reference order."""
    text = (LAYER / f"backend_{backend}.c").read_text("utf-8")
    m = re.search(r"#define VARS\(IN, PAR, OUT\)(.*?)\n\n", text, re.S)
    if not m:
        raise NativeBuildError(f"backend_{backend}.c: no VARS(IN, PAR, OUT) list")
    out = []
    for kind, name, pname, ptype in _VAR.findall(m.group(1)):
        if kind:
            out.append((name, "input" if kind == "IN" else "output", "Real"))
        else:
            out.append((pname, "parameter", _TYPES[ptype]))
    return out


def _description_variables(root, fmi: int) -> list[tuple[int, str, str, str, str | None]]:
    """``[(value reference, name, causality, FMI 2.0 type, start)]`` of a model description; an FMI 3.0
    array ``n`` of k elements is listed as its elements ``n1`` ... ``nk`` (one value reference)."""
    out = []
    if fmi == 2:
        for sv in root.find("ModelVariables"):
            (typ,) = list(sv)
            out.append((int(sv.get("valueReference")), sv.get("name"), sv.get("causality"), typ.tag, typ.get("start")))
        return out
    names = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}
    for v in root.find("ModelVariables"):
        vr, name, causality, typ = int(v.get("valueReference")), v.get("name"), v.get("causality"), names[v.tag]
        dims = [int(d.get("start")) for d in v.findall("Dimension")]
        if not dims:
            out.append((vr, name, causality, typ, v.get("start")))
            continue
        starts = (v.get("start") or "").split()
        for i in range(dims[0]):
            out.append((vr, f"{name}{i + 1}", causality, typ, starts[i] if i < len(starts) else None))
    return out


def check_backend(name: str, root, fmi: int = 2) -> list[tuple[int, str, str, str, str | None]]:
    """The pythonfmu FMU's variables after checking that the backend maps exactly these (NativeBuildError).

    FMI 2.0: the same names, causalities and types at the same value references; FMI 3.0: the same
    after listing an array's elements in order (``fin`` of 4 elements: ``fin1`` ... ``fin4``)."""
    backend = NATIVE_FMUS[name][0]
    mine = backend_variables(backend)
    theirs = [v for v in _description_variables(root, fmi) if v[2] != "independent"]
    want = [(vr if fmi == 2 else i, n, c, t) for i, (vr, n, c, t, _) in enumerate(theirs)]
    got = [(i, n, c, t) for i, (n, c, t) in enumerate(mine)]
    if want != got:
        diff = next((w, g) for w, g in zip(want + [None] * len(got), got + [None] * len(want)) if w != g)
        raise NativeBuildError(
            f"{name}: backend_{backend}.c does not map the variables of the pythonfmu FMU's modelDescription.xml: "
            f"first difference (value reference, name, causality, type): FMU {diff[0]}, backend {diff[1]}"
        )
    return theirs


def fmi3_map(root) -> list[tuple[int, int]]:
    """``[(first backend index, count)]`` per FMI 3.0 value reference (0, 0 for the independent variable)."""
    rows: dict[int, tuple[int, int]] = {}
    index = 0
    for v in root.find("ModelVariables"):
        vr = int(v.get("valueReference"))
        if v.get("causality") == "independent":
            rows[vr] = (0, 0)
            continue
        dims = [int(d.get("start")) for d in v.findall("Dimension")]
        count = dims[0] if dims else 1
        rows[vr] = (index, count)
        index += count
    if sorted(rows) != list(range(len(rows))):
        raise NativeBuildError("the FMI 3.0 value references are not 0 .. n-1")
    return [rows[i] for i in range(len(rows))]


@functools.cache
def fmu_class(name: str):
    """The pythonfmu FMU class (for its output groups), imported from its script (once per process)."""
    from .. import sources

    script = sources.root() / NATIVE_FMUS[name][2]
    spec = importlib.util.spec_from_file_location(f"_auvcosim_native_probe_{name}", script)
    if spec is None or spec.loader is None:
        raise NativeBuildError(f"{name}: cannot import {script}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return getattr(module, name)


def output_groups(name: str) -> tuple[tuple[str, ...], ...]:
    cls = fmu_class(name)
    if cls.OUTPUT_GROUPS is not None:
        return tuple(tuple(g) for g in cls.OUTPUT_GROUPS)
    return (tuple(v.name for v in cls.VARIABLES if v.kind == "output"),)


# ---------------------------------------------------------------------------- generated table


def _c_string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _c_double(x: float) -> str:
    if x != x or x in (float("inf"), float("-inf")):
        raise NativeBuildError(f"start value {x!r} is not finite")
    return float(x).hex()  # exact


def table_source(
    name: str,
    backend: str,
    variables,
    groups,
    depends: dict[str, tuple[str, ...]],
    guid,
    token,
    identity,
    categories,
    fmi3_rows=(),
) -> str:
    """``fmu_table.c`` of one native FMU (see fmi/fmu_table.h)."""
    group_of = {n: g for g, names in enumerate(groups) for n in names}
    if len(groups) > 64:
        raise NativeBuildError(f"{name}: more than 64 output groups")
    feeds: dict[str, int] = {}
    for out, deps in depends.items():
        for d in deps:
            feeds[d] = feeds.get(d, 0) | (1 << group_of[out])
    rows = []
    for _vr, vname, causality, typ, start in variables:
        if causality == "output":
            s = 0.0
        elif typ == "Boolean":
            s = 1.0 if start in ("true", "1") else 0.0
        else:
            s = float(start) if start is not None else 0.0
        rows.append(
            f"    {{{_c_double(s)}, {group_of.get(vname, -1)}, UINT64_C({feeds.get(vname, 0)})}}, /* {vname} */"
        )
    cats = "".join(f"{_c_string(c)}, " for c in categories)
    return (
        f"/* Generated by auvcosim/native/build.py for {native_id(name)} from {name}'s modelDescription.xml. */\n"
        '#include "fmu_table.h"\n\n'
        f"extern const nb_backend nb_backend_{backend};\n\n"
        f"const char NB_MODEL_IDENTIFIER[] = {_c_string(native_id(name))};\n"
        f"const char NB_GUID[] = {_c_string(guid)};\n"
        f"const char NB_TOKEN[] = {_c_string(token)};\n"
        f"const char NB_IDENTITY[] = {_c_string(identity)};\n"
        f"const unsigned NB_NGROUPS = {len(groups)};\n"
        "const nb_table_entry NB_TABLE[] = {\n" + "\n".join(rows) + "\n};\n"
        f"const char *const NB_LOG_CATEGORIES[] = {{{cats}NULL}};\n"
        f"const nb_backend *const NB_BACKEND = &nb_backend_{backend};\n"
        "const nb_ops *const NB_OPS = &nb_native_ops;\n"
        f"const char NB_RESOURCE_FILE[] = {_c_string(RESOURCE_FILE)};\n"
        f"const char NB_RESOURCE_ID[] = {_c_string(identity)};\n"
        "const int NB_STATE_CHECK = 1;\n"
        f"const unsigned NB3_NVR = {len(fmi3_rows)};\n"
        "const nb_fmi3_var NB3_VARS[] = {" + (", ".join(f"{{{a}, {b}}}" for a, b in fmi3_rows) or "{0, 0}") + "};\n"
    )


# ---------------------------------------------------------------------------- sources and compiling


def source_files(name: str) -> list[tuple[str, bytes]]:
    """``[(file name, bytes)]`` of every C source and header a native FMU is compiled from (no table)."""
    backend, model_sources, _ = NATIVE_FMUS[name]
    wanted = [LAYER / n for n in (*LAYER_SOURCES, f"backend_{backend}.c", "fmu_table.h")]
    missing = [str(p) for p in wanted + [MODELS / n for n in model_sources] if not p.is_file()]
    if missing:
        raise NativeBuildError(
            f"{native_id(name)}: the C sources {', '.join(missing)} are missing (an installation without the "
            "package's C files: reinstall it from a wheel or source tree that has them)"
        )
    files = {}
    for p in sorted(LAYER.glob("*.h")):
        files[p.name] = p.read_bytes()
    for n in (*LAYER_SOURCES, f"backend_{backend}.c"):
        files[n] = (LAYER / n).read_bytes()
    for p in sorted(MODELS.glob("*.h")):
        files[p.name] = p.read_bytes()
    for n in model_sources:
        files[n] = (MODELS / n).read_bytes()
    return sorted(files.items())


def c_sources(name: str) -> list[str]:
    """The .c files of a native FMU, compiled together (the order of the compiler command)."""
    backend, model_sources, _ = NATIVE_FMUS[name]
    return [*LAYER_SOURCES, f"backend_{backend}.c", *model_sources, "fmu_table.c"]


def compile_binary(name: str, files: list[tuple[str, bytes]], platform: str) -> bytes:
    """Compile the sources ``files`` (flat) into the FMU's library for ``platform``; its bytes."""
    cc = compiler_for(platform)
    if cc is None:
        raise NativeBuildError(f"no C compiler for {platform} ({PLATFORMS[platform][0]} not found on PATH)")
    pattern, extra = PLATFORMS[platform][1], PLATFORMS[platform][2]
    with tempfile.TemporaryDirectory(prefix="auvcosim_native_") as tmp:
        src = Path(tmp) / "src"
        src.mkdir()
        for fname, data in files:
            (src / fname).write_bytes(data)
        out = pattern.format(native_id(name))
        cmd = [cc, *IEEE_FLAGS, *X86_64_FLAGS, "-Wall", "-shared", *extra, "-include", "glibc_compat.h", "-I", "."]
        cmd += [*c_sources(name), "-o", out, "-lm"]
        proc = subprocess.run(cmd, cwd=src, capture_output=True, text=True, env={**os.environ, "LC_ALL": "C"})
        if proc.returncode != 0:
            raise NativeBuildError(
                f"{native_id(name)} ({platform}): {Path(cc).name} failed (exit {proc.returncode}): "
                f"{proc.stderr.strip()[:3000]}"
            )
        return (src / out).read_bytes()


# ---------------------------------------------------------------------------- model description


def _guid_of(entries: list[tuple[str, bytes]]) -> str:
    h = hashlib.sha256()
    for fname, data in sorted(entries):
        h.update(fname.encode())
        h.update(hashlib.sha256(data).digest())
    return "{" + str(uuid.UUID(bytes=h.digest()[:16], version=4)) + "}"


def native_description(md: bytes, name: str, fmi: int, guid: str, sources: list[str]) -> bytes:
    """The pythonfmu FMU's model description with the native FMU's identifier, GUID/token and sources."""
    root = ET.fromstring(md)
    nid = native_id(name)
    root.set("modelName", nid)
    root.set("guid" if fmi == 2 else "instantiationToken", guid)
    root.set("license", "MIT")  # the models' and the C layer's licence; nothing of pythonfmu is inside
    tool = root.get("generationTool", "")
    root.set("generationTool", "auvcosim native build (C, no Python) from " + tool)
    cs = root.find("CoSimulation")
    if cs is None:
        raise NativeBuildError(f"{name}: the model description has no CoSimulation element")
    cs.set("modelIdentifier", nid)
    cs.set("needsExecutionTool", "false")
    if fmi == 2:
        for old in cs.findall("SourceFiles"):
            cs.remove(old)
        sf = ET.SubElement(cs, "SourceFiles")
        for s in sources:
            ET.SubElement(sf, "File", {"name": s})
    ET.indent(root, space="  ")
    return ET.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


def native_documentation(html: bytes, name: str) -> bytes:
    """The pythonfmu FMU's documentation/index.html, titled and introduced as the native FMU's."""
    nid = native_id(name)
    note = (
        f"<p>{nid} is the native build of {name}: the same model in C (no Python needed in the host), "
        "the same variables, value references, start values, units and bounds; its results equal the "
        f"pythonfmu FMU's bit for bit. The C sources are in the FMU's <code>sources/</code> folder.</p>"
    ).encode()
    text = html.replace(f"<title>{name}</title>".encode(), f"<title>{nid}</title>".encode())
    head = f"<h1>{name}</h1>".encode()
    if head in text:
        return text.replace(head, f"<h1>{nid}</h1>\n".encode() + note, 1)
    return text.replace(b"<body>", b"<body>\n" + note, 1)


def _write_zip(path: Path, entries: list[tuple[str, bytes]]) -> None:
    tmp = path.with_name(path.name + ".partial")
    with zipfile.ZipFile(tmp, "w") as z:
        for fname, data in sorted(entries):
            info = zipfile.ZipInfo(fname, date_time=ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            info.create_system = 3
            z.writestr(info, data)
    tmp.replace(path)


_FMI3_BUILD_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="{nid}">
    <SourceFileSet language="C99" compiler="gcc" compilerOptions="{flags}">
{files}
    </SourceFileSet>
    <Library name="m"/>
  </BuildConfiguration>
</fmiBuildDescription>
"""


def build_native_fmu(name: str, pythonfmu_fmu: Path, out_dir: Path, fmi: int = 2, platforms=None) -> Path:
    """Build ``out_dir/<name>Native.fmu`` from the pythonfmu FMU ``pythonfmu_fmu`` (FMI ``fmi``)."""
    if name not in NATIVE_FMUS:
        raise NativeBuildError(f"{name}: no native backend (known: {', '.join(NATIVE_FMUS)})")
    platforms = available_platforms() if platforms is None else tuple(platforms)
    with zipfile.ZipFile(pythonfmu_fmu) as z:
        md = z.read("modelDescription.xml")
        docs = [
            (i.filename, native_documentation(z.read(i.filename), name))
            for i in z.infolist()
            if i.filename == "documentation/index.html"
        ]
    root = ET.fromstring(md)
    variables = check_backend(name, root, fmi)
    depends: dict[str, tuple[str, ...]] = {}
    if fmi == 2:
        by_index = {i + 1: v[1] for i, v in enumerate(_description_variables(root, 2))}
        outs = root.find("ModelStructure/Outputs")
        for u in outs if outs is not None else ():
            deps = u.get("dependencies", "").split()
            depends[by_index[int(u.get("index", "0"))]] = tuple(by_index[int(d)] for d in deps)
    else:
        by_vr: dict[int, list[str]] = {}
        for vr, n, *_ in _description_variables(root, 3):
            by_vr.setdefault(vr, []).append(n)
        for u in root.findall("ModelStructure/Output"):
            deps3 = tuple(n for d in u.get("dependencies", "").split() for n in by_vr[int(d)])
            for out_name in by_vr[int(u.get("valueReference", "0"))]:
                depends[out_name] = deps3
    groups = output_groups(name)
    categories = [c.get("name") for c in root.findall("LogCategories/Category")]
    files = source_files(name)
    sources = [f for f in c_sources(name) if f != "fmu_table.c"] + ["fmu_table.c"]
    nid = native_id(name)
    placeholder = "{00000000-0000-0000-0000-000000000000}"
    md0 = native_description(md, name, fmi, placeholder, sources)
    identity_hash = hashlib.sha256(md0 + b"".join(d for _, d in files)).hexdigest()[:12]
    identity = f"{nid}:{identity_hash}"
    entries = [(f"sources/{f}", d) for f, d in files]
    entries.append((f"resources/{RESOURCE_FILE}", (identity + "\n").encode()))
    entries += docs
    if fmi == 3:
        flags = " ".join([*IEEE_FLAGS, *X86_64_FLAGS])
        lines = "\n".join(f'      <SourceFile name="{s}"/>' for s in sources)
        bd = _FMI3_BUILD_DESCRIPTION.format(nid=nid, flags=flags, files=lines)
        entries.append(("sources/buildDescription.xml", bd.encode()))
    guid = _guid_of([*entries, ("modelDescription.xml", md0)])
    table = table_source(
        name,
        NATIVE_FMUS[name][0],
        [(i, n, c, t, st) for i, (_, n, c, t, st) in enumerate(variables)],
        groups,
        depends,
        guid if fmi == 2 else "",
        guid if fmi == 3 else "",
        identity,
        categories,
        fmi3_map(root) if fmi == 3 else (),
    )
    files_t = [*files, ("fmu_table.c", table.encode())]
    entries.append(("sources/fmu_table.c", table.encode()))
    entries.append(("modelDescription.xml", md0.replace(placeholder.encode(), guid.encode())))
    for platform in platforms:
        lib = compile_binary(name, files_t, platform)
        folder = platform if fmi == 2 else FMI3_PLATFORM[platform]
        entries.append((f"binaries/{folder}/{PLATFORMS[platform][1].format(nid)}", lib))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{nid}.fmu"
    _write_zip(path, entries)
    return path


# ---------------------------------------------------------------------------- systems


def native_system(spec):
    """A copy of the SystemSpec ``spec`` whose components are the native FMUs (same everything else)."""
    comps = []
    for c in spec.components:
        stem = Path(c.fmu).stem
        if stem not in NATIVE_FMUS:
            raise NativeBuildError(f"system {spec.name}: component {c.name} ({c.fmu}) has no native FMU")
        comps.append(dataclasses.replace(c, fmu=f"{native_id(stem)}.fmu", fmi=2))
    return dataclasses.replace(spec, components=comps, description=f"{spec.description} (native FMUs)")


def build_native_systems(native_fmus: Path, out_dir: Path, log=print) -> dict[str, Path]:
    """Pack :func:`auvcosim.build.systems` with the native FMUs into ``out_dir/<name>.ssp``."""
    from fmpy.ssp.ssd import read_ssd

    from ..build import systems
    from ..systems.sspwriter import pack_ssp

    out = {}
    for sname, spec in systems().items():
        nspec = native_system(spec)
        path = pack_ssp(nspec, native_fmus, Path(out_dir) / f"{sname}.ssp")
        read_ssd(str(path), validate=True)
        log(f"{sname}: {path} ({len(nspec.parameter_sets)} parameter sets, native FMUs)")
        out[sname] = path
    return out


def build_native(out: Path, log=print, platforms=None, versions=(2, 3)) -> dict[str, Path]:
    """Write ``out/native/{fmus,fmus3,ssp}`` from the pythonfmu FMUs in ``out/fmus`` and ``out/fmus3``.

    ``versions``: the FMI versions to build (those whose pythonfmu FMUs were just built); a version's
    native FMUs are built when its folder holds the pythonfmu FMUs, the systems with the FMI 2.0 ones.
    """
    out = Path(out)
    written = {}
    for fmi, folder in FMI_FOLDERS:
        if fmi not in versions:
            continue
        src = out / folder
        if not src.is_dir():
            continue
        for name in NATIVE_FMUS:
            fmu = src / f"{name}.fmu"
            if not fmu.is_file():
                continue
            path = build_native_fmu(name, fmu, out / "native" / folder, fmi=fmi, platforms=platforms)
            log(f"{native_id(name)} (FMI {fmi}.0): {path}")
            written[f"{folder}/{native_id(name)}"] = path
    if 2 in versions and (out / "native" / "fmus").is_dir():
        for sname, path in build_native_systems(out / "native" / "fmus", out / "native" / "ssp", log=log).items():
            written[f"ssp/{sname}"] = path
    return written
