"""The C FMI layer under the pythonfmu and pythonfmu3 FMUs: its per-FMU table and the compiler driver.

Every FMU of this project has one C FMI layer as its ``binaries/<platform>/<modelIdentifier>`` library:
the FMI 2.0 and FMI 3.0 Co-Simulation API written once in ``auvcosim/native/fmi`` (entry points
``fmi2.c`` and ``fmi3.c``, checks ``checks.c``, state format ``state.c``, instance registry
``registry.c``, resources ``resources.c``, the backend interface ``ops.h``), over one of two
backends. A native FMU (:mod:`auvcosim.native.build`) has the C model; a pythonfmu or pythonfmu3
FMU, built here, has the *python backend* (``backend_python.c``, ``python_api.c``): the layer
calls the FMU's Python slave class in ``resources/`` itself through the CPython stable ABI, so
neither pythonfmu's nor pythonfmu3's C++ wrapper is shipped or loaded. What such an FMU needs of
a host is a CPython 3.10 or later: the host's own, else the library ``AUVCOSIM_LIBPYTHON`` names,
else a ``libpython3.1x.so.1.0`` the dynamic loader finds (``python_api.h``).

This module builds the python backend's library for one FMU:

* :func:`spec_from_model_description` reads what the layer checks from the FMU's final
  modelDescription.xml (GUID or instantiation token, every variable's value reference, type and
  causality, FMI 3.0 arrays, log categories);
* :func:`table_source` writes it as ``fmu_table.c`` (the data ``fmu_table.h`` declares);
* :func:`compile_layer` compiles the layer with it (gcc for linux64, MinGW-w64 for win64) with
  fixed flags, no debug information and stripped symbols: the same sources, table and compiler give
  the same bytes. The linux64 library needs only libc, libdl and libm, with symbol versions no newer
  than GLIBC_2.17 (``glibc_compat.h``, ``python_api.c``), and is marked not unloadable
  (``-z nodelete``): a host that unloads and reloads it while instances exist keeps the one copy.

It also holds the serialized FMU state format the layer checks, as Python: :func:`pack_state`
(writes it) and :func:`state_problem` (the same checks as the C code, same wording).

    offset size  field (integers little-endian)
    0      4     magic b"AUVS"
    4      2     format version, 1
    6      2     L_id: length of the identity string
    8      4     CRC-32 (zlib.crc32) of bytes [16, end)
    12     4     L_p: length of the payload
    16     L_id  identity, ASCII "<modelIdentifier>:<12-hex source hash>"
    16+L_id L_p  payload (UTF-8 JSON)
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import struct
import subprocess
import tempfile
import xml.etree.ElementTree as ET
import zlib
from dataclasses import dataclass
from pathlib import Path

from ..native import IEEE_FLAGS, MODELS, X86_64_FLAGS

LAYER = Path(__file__).resolve().parents[1] / "native" / "fmi"
#: the layer's C files of a Python FMU, in the order of the compiler command (before them the entry
#: points of the FMU's FMI version, fmi2.c or fmi3.c: the library exports exactly that API; after
#: them fmu_table.c)
ENTRY_POINTS = {2: "fmi2.c", 3: "fmi3.c"}
SOURCES = (
    "instance.c",
    "checks.c",
    "state.c",
    "registry.c",
    "resources.c",
    "backend_python.c",
    "python_api.c",
)
#: the headers they include (the layer's, and the model helpers' repr of floats)
HEADERS = tuple(sorted(p.name for p in LAYER.glob("*.h"))) + ("auv_common.h",)

STATE_MAGIC = b"AUVS"
STATE_VERSION = 1
STATE_HEADER = 16  # bytes before the identity

TYPES = {"Real": 1, "Integer": 2, "Boolean": 3, "String": 4}
FMI3_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean"}
KINDS = {"input": 1, "parameter": 2, "output": 3}

#: platform folder -> (compiler, extra flags, library file name pattern, extra libraries)
PLATFORMS = {
    "linux64": (
        "gcc",
        # _GNU_SOURCE: dladdr (python_api.c finds the loaded libpython's file)
        [
            "-D_GNU_SOURCE",
            "-fPIC",
            "-fvisibility=hidden",
            "-Wl,-z,nodelete",
            "-Wl,--build-id=none",
            "-Wl,--hash-style=gnu",
            "-s",
        ],
        "{}.so",
        # libdl.so.2 stays NEEDED: before glibc 2.34 dlopen & co. live there (python_api.c binds their old versions)
        ["-Wl,--no-as-needed", "-l:libdl.so.2", "-lm"],
    ),
    "win64": (
        "x86_64-w64-mingw32-gcc",
        # -Wno-format: gcc checks the layer's printf formats (C99, %zu) against msvcrt's; MinGW's own stdio serves them
        ["-D__USE_MINGW_ANSI_STDIO=1", "-Wno-format", "-static-libgcc", "-Wl,--no-insert-timestamp", "-s"],
        "{}.dll",
        [],
    ),
}
#: FMI 2.0 platform folder -> FMI 3.0 platform tuple
FMI3_PLATFORM = {"linux64": "x86_64-linux", "win64": "x86_64-windows"}
#: how to install each compiler on Debian (named in the error when one is missing)
INSTALL = {"gcc": "apt-get install gcc", "x86_64-w64-mingw32-gcc": "apt-get install gcc-mingw-w64-x86-64"}
WARNINGS = ["-Wall", "-Wextra", "-Werror", "-Wno-unused-parameter", "-Wno-maybe-uninitialized"]


class LayerBuildError(RuntimeError):
    """The layer cannot be generated or compiled for an FMU; the message names the FMU and the reason."""


@dataclass(frozen=True)
class LayerVar:
    """One backend variable: an FMI 2.0 scalar, or one element of an FMI 3.0 array."""

    name: str
    type: str  # "Real", "Integer", "Boolean"
    kind: str  # "input", "parameter", "output"
    start: float


@dataclass(frozen=True)
class LayerSpec:
    """Everything the layer of one Python FMU checks and needs, from its modelDescription.xml and build."""

    fmi: int
    model_identifier: str
    guid: str  # FMI 2.0 guid, or FMI 3.0 instantiationToken
    variables: tuple[LayerVar, ...]
    fmi3_vars: tuple[tuple[int, int], ...]  # FMI 3.0: (first variable, count) per value reference (time: 0, 0)
    log_categories: tuple[str, ...]
    state_identity: str
    state_check: bool
    module: str  # the slave module (resources/slavemodule.txt)
    class_name: str


def _start(typ: str, text: str | None) -> float:
    if text is None:
        return 0.0
    if typ == "Boolean":
        return 1.0 if text in ("true", "1") else 0.0
    return float(text)


def spec_from_model_description(
    md: bytes, state_identity: str, state_check: bool, module: str, class_name: str
) -> LayerSpec:
    """The layer's data for a Python FMU from its final modelDescription.xml (FMI 2.0 or 3.0)."""
    root = ET.fromstring(md)
    version = root.get("fmiVersion", "")
    cs = root.find("CoSimulation")
    if cs is None or version not in ("2.0", "3.0"):
        raise LayerBuildError("modelDescription.xml is not an FMI 2.0 or 3.0 Co-Simulation description")
    ident = cs.get("modelIdentifier", "")
    guid = root.get("guid" if version == "2.0" else "instantiationToken", "")
    if not ident.isidentifier() or not guid or any(ch in guid for ch in '"\\\n'):
        raise LayerBuildError(f"{ident}: modelIdentifier {ident!r} or GUID {guid!r} cannot be compiled into the layer")
    variables: list[LayerVar] = []
    fmi3: list[tuple[int, int]] = []
    node = root.find("ModelVariables")
    mv = list(node) if node is not None else []
    if version == "3.0":  # FMI 3.0: in value-reference order (the independent variable time may come first)
        mv.sort(key=lambda v: int(v.get("valueReference", "-1")))
    for pos, v in enumerate(mv):
        vr = int(v.get("valueReference", "-1"))
        causality = v.get("causality", "local")
        name = v.get("name", "")
        if version == "2.0":
            (tnode,) = list(v)
            typ, start = tnode.tag, tnode.get("start")
            dims: list[int] = []
        else:
            if causality == "independent":
                if vr != pos:
                    raise LayerBuildError(f"{ident}: value references must be 0 .. n-1 in order ({name} has {vr})")
                fmi3.append((0, 0))
                continue
            typ, start = FMI3_TYPES.get(v.tag, v.tag), v.get("start")
            dims = [int(d.get("start", "0")) for d in v.findall("Dimension")]
        if vr != pos:
            raise LayerBuildError(f"{ident}: value references must be 0 .. n-1 in order ({name} has {vr})")
        if typ not in ("Real", "Integer", "Boolean") or causality not in KINDS:
            raise LayerBuildError(f"{ident}: variable {name} ({causality} {typ}) is not one the layer serves")
        if dims:
            starts = (start or "").split()
            fmi3.append((len(variables), dims[0]))
            for i in range(dims[0]):
                text = starts[i] if i < len(starts) else None
                variables.append(LayerVar(f"{name}[{i + 1}]", typ, causality, _start(typ, text)))
        else:
            if version == "3.0":
                fmi3.append((len(variables), 1))
            variables.append(LayerVar(name, typ, causality, _start(typ, start)))
    categories = tuple(c.get("name", "") for c in root.iter("Category"))
    return LayerSpec(
        2 if version == "2.0" else 3,
        ident,
        guid,
        tuple(variables),
        tuple(fmi3),
        categories,
        state_identity,
        state_check,
        module,
        class_name,
    )


def _c_string(text: str) -> str:
    out = []
    for ch in text:
        o = ord(ch)
        if ch in '"\\':
            out.append("\\" + ch)
        elif 0x20 <= o < 0x7F and ch != "?":
            out.append(ch)
        else:
            out.extend(f"\\{b:03o}" for b in ch.encode("utf-8"))
    return '"' + "".join(out) + '"'


def _runs(spec: LayerSpec, kind: str) -> tuple[int, int]:
    idx = [i for i, v in enumerate(spec.variables) if v.kind == kind]
    if idx and idx != list(range(idx[0], idx[-1] + 1)):
        raise LayerBuildError(f"{spec.model_identifier}: the {kind}s are not one run of value references")
    return (idx[0], len(idx)) if idx else (0, 0)


def table_source(spec: LayerSpec) -> str:
    """``fmu_table.c`` of one Python FMU (deterministic text; see fmu_table.h)."""
    in_lo, n_in = _runs(spec, "input")
    out_lo, n_out = _runs(spec, "output")
    rows = [f"    {{{_c_string(v.name)}, {TYPES[v.type]}, {KINDS[v.kind]}}}," for v in spec.variables] or [
        "    {0, 0, 0},"
    ]
    starts = [f"    {{{float(v.start).hex()}, -1, 0}}, /* {v.name} */" for v in spec.variables] or ["    {0, -1, 0},"]
    cats = "".join(f"{_c_string(c)}, " for c in spec.log_categories)
    fmi3 = ", ".join(f"{{{a}, {b}}}" for a, b in spec.fmi3_vars) or "{0, 0}"
    return (
        f"/* Generated by auvcosim.fmi.layer for {spec.model_identifier} (FMI {spec.fmi}.0, python backend) from its "
        "modelDescription.xml. */\n"
        '#include <stddef.h>\n\n#include "fmu_table.h"\n\n'
        "static const nb_var vars[] = {\n" + "\n".join(rows) + "\n};\n"
        "static const nb_backend table = {\n"
        f"    {_c_string(spec.class_name)}, vars, {len(spec.variables)}u, {in_lo}u, {n_in}u, {out_lo}u, {n_out}u,"
        " 0, 0,\n"
        "    NULL, NULL, NULL, NULL, NULL,\n};\n"
        f"const char NB_MODEL_IDENTIFIER[] = {_c_string(spec.model_identifier)};\n"
        f"const char NB_GUID[] = {_c_string(spec.guid if spec.fmi == 2 else '')};\n"
        f"const char NB_TOKEN[] = {_c_string(spec.guid if spec.fmi == 3 else '')};\n"
        f"const char NB_IDENTITY[] = {_c_string(spec.state_identity)};\n"
        "const unsigned NB_NGROUPS = 0;\n"
        "const nb_table_entry NB_TABLE[] = {\n" + "\n".join(starts) + "\n};\n"
        f"const char *const NB_LOG_CATEGORIES[] = {{{cats}NULL}};\n"
        "const nb_backend *const NB_BACKEND = &table;\n"
        "const nb_ops *const NB_OPS = &nb_python_ops;\n"
        'const char NB_RESOURCE_FILE[] = "slavemodule.txt";\n'
        f"const char NB_RESOURCE_ID[] = {_c_string(spec.module)};\n"
        f"const int NB_STATE_CHECK = {1 if spec.state_check else 0};\n"
        f"const char NB_PY_MODULE[] = {_c_string(spec.module)};\n"
        f"const char NB_PY_CLASS[] = {_c_string(spec.class_name)};\n"
        f"const unsigned NB3_NVR = {len(spec.fmi3_vars)};\n"
        f"const nb_fmi3_var NB3_VARS[] = {{{fmi3}}};\n"
    )


def compiler_for(platform: str) -> str:
    """The compiler executable for ``platform``; LayerBuildError naming what was looked for if missing.

    linux64: ``$CC`` if set, else ``gcc``, else ``cc``; win64: MinGW-w64's ``x86_64-w64-mingw32-gcc``.
    """
    if platform not in PLATFORMS:
        raise LayerBuildError(f"platform {platform!r} is not supported (supported: {', '.join(PLATFORMS)})")
    cc = PLATFORMS[platform][0]
    candidates = [cc]
    env_cc = os.environ.get("CC", "").strip()
    if platform == "linux64":
        candidates = [env_cc] if env_cc else [cc, "cc"]
    for cand in candidates:
        path = shutil.which(cand)
        if path is not None:
            return path
    looked = (
        "$CC=" + repr(candidates[0]) if platform == "linux64" and env_cc else " or ".join(f"'{c}'" for c in candidates)
    )
    raise LayerBuildError(
        f"no C compiler for {platform} ({looked} not found on PATH): the FMUs' binaries/{platform} "
        f"library is the C FMI layer, compiled at build time (Debian: {INSTALL[cc]})"
    )


def source_files() -> list[tuple[str, bytes]]:
    """``[(file name, bytes)]`` of the layer's sources a Python FMU is compiled from (no table)."""
    files = [(n, (LAYER / n).read_bytes()) for n in (*ENTRY_POINTS.values(), *SOURCES)]
    for n in HEADERS:
        files.append((n, ((MODELS if n == "auv_common.h" else LAYER) / n).read_bytes()))
    return sorted(files)


def source_digest() -> bytes:
    """SHA-256 of the layer's C sources (part of each FMU's GUID: its behaviour, not its compiler output)."""
    h = hashlib.sha256()
    for name, data in source_files():
        h.update(name.encode() + b"\0" + data + b"\0")
    return h.digest()


def _run(cmd: list[str], cwd: Path, what: str) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("LC_", "LANG"))}
    env.update(LC_ALL="C", SOURCE_DATE_EPOCH="0")
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise LayerBuildError(
            f"{Path(cmd[0]).name} failed to {what} (exit {proc.returncode}): "
            f"{(proc.stderr or proc.stdout).strip()[:2000]}"
        )


def library_name(model_identifier: str, platform: str) -> str:
    return PLATFORMS[platform][2].format(model_identifier)


def binary_path(spec: LayerSpec, platform: str) -> str:
    """Where the library goes in the FMU: ``binaries/<platform>/<id>.{so,dll}`` (FMI 3.0 platform tuples)."""
    folder = platform if spec.fmi == 2 else FMI3_PLATFORM[platform]
    return f"binaries/{folder}/{library_name(spec.model_identifier, platform)}"


def compile_layer(spec: LayerSpec, platform: str) -> bytes:
    """Compile the layer of one Python FMU for ``platform``; returns the library's bytes.

    Everything runs in a fresh temporary folder with relative file names, fixed flags, ``-g0``
    and ``-s``: the same sources, table and compiler give byte-identical output.
    """
    cc = compiler_for(platform)
    _, flags, pattern, libs = PLATFORMS[platform]
    out_name = pattern.format(spec.model_identifier)
    with tempfile.TemporaryDirectory(prefix="auvcosim_layer_") as tmp:
        work = Path(tmp)
        for name, data in source_files():
            (work / name).write_bytes(data)
        (work / "fmu_table.c").write_text(table_source(spec), encoding="ascii")
        cmd = [cc, *IEEE_FLAGS, *X86_64_FLAGS, *WARNINGS, "-shared", *flags, "-include", "glibc_compat.h", "-I", "."]
        cmd += [ENTRY_POINTS[spec.fmi], *SOURCES, "fmu_table.c", "-o", out_name, *libs]
        try:
            _run(cmd, work, f"build the {platform} library")
        except LayerBuildError as exc:
            raise LayerBuildError(f"{spec.model_identifier}: {exc}") from None
        return (work / out_name).read_bytes()


# ---------------------------------------------------------------- serialized state format


def pack_state(identity: str, payload: bytes, version: int = STATE_VERSION) -> bytes:
    """Serialized FMU state bytes in the AUVS format (see module docstring)."""
    ident = identity.encode("ascii")
    body = ident + payload
    return struct.pack("<4sHHII", STATE_MAGIC, version, len(ident), zlib.crc32(body), len(payload)) + body


def state_problem(data: bytes, identity: str) -> str | None:
    """What is wrong with serialized state bytes for the FMU build ``identity`` (None: valid).

    The same checks, in the same order, as the layer's deserialization: length, magic, version,
    lengths, CRC-32, identity.
    """
    if len(data) < STATE_HEADER:
        return f"too short: {len(data)} bytes, the header alone has {STATE_HEADER}"
    magic, version, lid, crc, lp = struct.unpack_from("<4sHHII", data)
    if magic != STATE_MAGIC:
        return f"bad magic {magic!r} (expected {STATE_MAGIC!r})"
    if version != STATE_VERSION:
        return f"format version {version}, version {STATE_VERSION} expected"
    if STATE_HEADER + lid + lp != len(data):
        return f"length mismatch: the header announces {STATE_HEADER + lid + lp} bytes, {len(data)} given"
    if zlib.crc32(data[STATE_HEADER:]) != crc:
        return "checksum mismatch"
    if data[STATE_HEADER : STATE_HEADER + lid] != identity.encode("ascii"):
        return f"the state belongs to {data[STATE_HEADER : STATE_HEADER + lid]!r}, not {identity!r}"
    return None


_MODULE_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def check_module_name(module: str, model_identifier: str) -> None:
    """The slave module must be a plain module name (it is compiled into the library and imported)."""
    if not _MODULE_NAME.fullmatch(module):
        raise LayerBuildError(f"{model_identifier}: slave module {module!r} is not a Python module name")
