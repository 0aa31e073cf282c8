"""The C checking layer under every pythonfmu FMU of this project: generator and compiler driver.

The C files beside this one (:data:`SOURCES`, :data:`HEADERS`) are the FMU's
``binaries/<platform>/<modelIdentifier>.{so,dll}``: ``shim.c`` the FMI entry points,
``shim_checks.c`` the checks and messages, ``shim_state.c`` FMU states and the serialized-state
format, ``shim_registry.c`` the instance registry, reuse and pinning, ``shim_forward.c``
pythonfmu's library, ``shim_fast.c`` the fast path. The layer loads pythonfmu's library, shipped
beside it as ``<modelIdentifier>_pythonfmu.{so,dll}``, and forwards every FMI 2.0 call after
checking the GUID, the fmuType, the resources folder, value references and their types, FMU states
and the serialized-state format, and the call sequence (see ``shim.c``'s header comment and
``docs/interop.md``). This module builds it for one FMU:

* :func:`spec_from_model_description` reads what the shim checks from the FMU's final
  modelDescription.xml (the GUID, every variable's value reference, type and the modes in which
  FMI 2.0 lets it be set, the log categories);
* :func:`model_source` writes that as the C file ``model.c`` (the data ``shim.h`` declares);
* :func:`compile_shim` compiles the C files (once per process) and links them with ``model.c`` (gcc
  for linux64, MinGW-w64 for win64) with fixed flags, no debug information and stripped symbols,
  so the same sources and compiler give the same bytes.

It also holds the serialized FMU state format the shim checks, as Python: :func:`pack_state`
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

HERE = Path(__file__).resolve().parent
#: the layer's C files, in link order
SOURCES = tuple(
    HERE / name
    for name in ("shim.c", "shim_checks.c", "shim_state.c", "shim_registry.c", "shim_forward.c", "shim_fast.c")
)
#: shim.h declares the per-FMU data of the generated model.c; shim_internal.h what the files share
HEADERS = (HERE / "shim.h", HERE / "shim_internal.h")

STATE_MAGIC = b"AUVS"
STATE_VERSION = 1
STATE_HEADER = 16  # bytes before the identity

TYPES = {"Real": 1, "Integer": 2, "Boolean": 3, "String": 4, "Enumeration": 2}  # enumerations are Integers
SET_BEFORE_STEP = 1  # settable when instantiated and in initialization mode
SET_IN_STEP = 2  # settable after initialization

#: platform folder -> (compiler, extra flags, shim file name pattern, pythonfmu library name pattern)
PLATFORMS = {
    "linux64": (
        "gcc",
        ["-fPIC", "-fvisibility=hidden", "-Wl,--build-id=none", "-Wl,--hash-style=gnu"],
        "{}.so",
        "{}_pythonfmu.so",
    ),
    "win64": (
        "x86_64-w64-mingw32-gcc",
        ["-static-libgcc", "-Wl,--no-insert-timestamp"],
        "{}.dll",
        "{}_pythonfmu.dll",
    ),
}
#: how to install each compiler on Debian (named in the error when one is missing)
INSTALL = {"gcc": "apt-get install gcc", "x86_64-w64-mingw32-gcc": "apt-get install gcc-mingw-w64-x86-64"}
COMMON_FLAGS = ["-std=c11", "-O2", "-g0", "-Wall", "-Wextra", "-Werror", "-frandom-seed=auvcosim"]


class ShimBuildError(RuntimeError):
    """The shim cannot be generated or compiled; the message names the FMU and the reason."""


@dataclass(frozen=True)
class ShimVar:
    """One value reference as the shim checks it.

    vr: value reference. name: the (first) variable's name. type: "Real", "Integer", "Boolean"
    or "String". set: SET_BEFORE_STEP | SET_IN_STEP flags.
    """

    vr: int
    name: str
    type: str
    set: int


@dataclass(frozen=True)
class ShimSpec:
    """Everything the shim of one FMU checks, from its modelDescription.xml and its build."""

    model_identifier: str
    guid: str
    variables: tuple[ShimVar, ...]
    log_categories: tuple[str, ...]
    state_identity: str
    state_check: bool
    slave_module: str = ""
    bundle_script: str = ""


def _initial_default(causality: str, variability: str) -> str:
    """FMI 2.0 section 2.2.7: the default of ``initial`` for a causality/variability pair."""
    if causality == "parameter":
        return "exact"
    if causality in ("output", "local"):
        return "exact" if variability == "constant" else "calculated"
    if causality == "calculatedParameter":
        return "calculated"
    return ""  # input, independent: no initial


def resources_identity(state_identity: str) -> tuple[str, str]:
    """What fmi2Instantiate requires of the resources folder of the build ``state_identity``.

    ``(slave module, script)``: the module its ``slavemodule.txt`` names and the FMU script that
    must be there, as :func:`auvcosim.build.build_fmu` lays them out for ``"<Name>:<hash12>"``
    (``<name>_<hash12>`` and ``auvcosim_<hash12>/<Name>.py``); ``("", "")`` (nothing checked
    beyond pythonfmu's needs) for an identity of another form.
    """
    m = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_]*):([0-9a-f]{12})", state_identity)
    if m is None:
        return "", ""
    name, digest = m.groups()
    return f"{name.lower()}_{digest}", f"auvcosim_{digest}/{name}.py"


def spec_from_model_description(md: bytes, state_identity: str, state_check: bool) -> ShimSpec:
    """The shim's data for an FMU from its final modelDescription.xml.

    Parameters
    ----------
    md : bytes
        modelDescription.xml as packed into the FMU (with its final GUID).
    state_identity : str
        ``"<modelIdentifier>:<12-hex source hash>"``, the identity in this build's serialized states.
    state_check : bool
        Whether fmi2DeSerializeFMUstate checks the AUVS format (the FMU's encoder writes it).
    """
    root = ET.fromstring(md)
    cs = root.find("CoSimulation")
    if root.get("fmiVersion") != "2.0" or cs is None:
        raise ShimBuildError("modelDescription.xml is not an FMI 2.0 Co-Simulation description")
    ident = cs.get("modelIdentifier", "")
    guid = root.get("guid", "")
    if not ident.isidentifier() or not guid or any(ch in guid for ch in '"\\\n'):
        raise ShimBuildError(f"{ident}: modelIdentifier {ident!r} or guid {guid!r} cannot be compiled into the shim")
    by_vr: dict[int, ShimVar] = {}
    for sv in root.iter("ScalarVariable"):
        name = sv.get("name", "")
        vr = int(sv.get("valueReference", "-1"))
        if not 0 <= vr <= 1_000_000:
            raise ShimBuildError(f"{ident}: variable {name}: value reference {vr} outside 0..1000000")
        typ = next((child.tag for child in sv if child.tag in TYPES), None)
        if typ is None:
            raise ShimBuildError(f"{ident}: variable {name}: no Real, Integer, Boolean, String or Enumeration element")
        family = "Integer" if typ == "Enumeration" else typ
        causality = sv.get("causality", "local")
        variability = sv.get("variability", "continuous")
        initial = sv.get("initial") or _initial_default(causality, variability)
        flags = 0
        if causality == "input" or (variability != "constant" and initial in ("exact", "approx")):
            flags |= SET_BEFORE_STEP
        if causality == "input" or (causality == "parameter" and variability == "tunable"):
            flags |= SET_IN_STEP
        if vr in by_vr:  # an alias: same type (FMI 2.0), settable if any alias is
            first = by_vr[vr]
            if first.type != family:
                raise ShimBuildError(f"{ident}: value reference {vr} is both {first.type} and {family}")
            by_vr[vr] = ShimVar(vr, first.name, family, first.set | flags)
        else:
            by_vr[vr] = ShimVar(vr, name, family, flags)
    categories = tuple(c.get("name", "") for c in root.iter("Category"))
    module, script = resources_identity(state_identity)
    variables = tuple(by_vr[k] for k in sorted(by_vr))
    return ShimSpec(ident, guid, variables, categories, state_identity, state_check, module, script)


def _c_string(text: str) -> str:
    out = []
    for ch in text:
        o = ord(ch)
        if ch in '"\\':
            out.append("\\" + ch)
        elif 0x20 <= o < 0x7F:
            out.append(ch)
        else:
            out.extend(f"\\{b:03o}" for b in ch.encode("utf-8"))
    return '"' + "".join(out) + '"'


def model_source(spec: ShimSpec, platform: str) -> str:
    """The C file ``model.c`` defining one FMU's data for the shim (deterministic text; see shim.h)."""
    nvr = (spec.variables[-1].vr + 1) if spec.variables else 0
    table = {v.vr: v for v in spec.variables}
    inner = PLATFORMS[platform][3].format(spec.model_identifier)
    lines = [
        f"/* Generated by auvcosim.fmi.shim for {spec.model_identifier} from its modelDescription.xml. */",
        '#include <stddef.h>\n#include "shim.h"',
        f"const char SHIM_MODEL_IDENTIFIER[] = {_c_string(spec.model_identifier)};",
        f"const char SHIM_GUID[] = {_c_string(spec.guid)};",
        f"const char SHIM_INNER_LIBRARY[] = {_c_string(inner)};",
        f"const int SHIM_STATE_CHECK = {1 if spec.state_check else 0};",
        f"const char SHIM_STATE_IDENTITY[] = {_c_string(spec.state_identity)};",
        f"const char SHIM_SLAVE_MODULE[] = {_c_string(spec.slave_module)};",
        f"const char SHIM_BUNDLE_SCRIPT[] = {_c_string(spec.bundle_script)};",
        f"const unsigned SHIM_NVR = {nvr}u;",
        f"const shim_var SHIM_VARS[{max(nvr, 1)}] = {{",
    ]
    for vr in range(nvr):
        v = table.get(vr)
        if v is None:
            lines.append(f"    {{NULL, 0, 0}}, /* {vr}: no variable */")
        else:
            lines.append(f"    {{{_c_string(v.name)}, {TYPES[v.type]}, {v.set}}}, /* {vr} {v.type} */")
    if nvr == 0:
        lines.append("    {NULL, 0, 0},")
    lines.append("};")
    lines.append("const char *const SHIM_LOG_CATEGORIES[] = {")
    lines.extend(f"    {_c_string(c)}," for c in spec.log_categories)
    lines.append("    NULL,")
    lines.append("};")
    return "\n".join(lines) + "\n"


def compiler_for(platform: str) -> str:
    """The compiler executable for ``platform``; ShimBuildError naming what was looked for if missing.

    linux64: ``$CC`` if set, else ``gcc``, else ``cc``; win64: MinGW-w64's ``x86_64-w64-mingw32-gcc``.
    """
    if platform not in PLATFORMS:
        raise ShimBuildError(f"platform {platform!r} is not supported (supported: {', '.join(PLATFORMS)})")
    cc = PLATFORMS[platform][0]
    candidates = [cc]
    if platform == "linux64":
        env_cc = os.environ.get("CC", "").strip()
        candidates = [env_cc] if env_cc else [cc, "cc"]
    for cand in candidates:
        path = shutil.which(cand)
        if path is not None:
            return path
    looked = "$CC=" + repr(candidates[0]) if platform == "linux64" and os.environ.get("CC", "").strip() else (
        " or ".join(f"'{c}'" for c in candidates))  # fmt: skip
    raise ShimBuildError(
        f"no C compiler for {platform} ({looked} not found on PATH): the FMI 2.0 FMUs' binaries/{platform} "
        f"library is a C layer compiled at build time (Debian: {INSTALL[cc]})"
    )


_OBJECTS: dict[tuple, dict[str, bytes]] = {}  # (platform, compiler, source digest) -> {object name: bytes}


def _run(cmd: list[str], cwd: Path, what: str) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("LC_", "LANG"))}
    env.update(LC_ALL="C", SOURCE_DATE_EPOCH="0")
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise ShimBuildError(
            f"{Path(cmd[0]).name} failed to {what} (exit {proc.returncode}): "
            f"{(proc.stderr or proc.stdout).strip()[:2000]}"
        )


def _write_sources(work: Path) -> None:
    for path in (*SOURCES, *HEADERS):
        (work / path.name).write_bytes(path.read_bytes())


def compile_shim(spec: ShimSpec, platform: str) -> bytes:
    """Compile the shim of one FMU for ``platform``; returns the library's bytes.

    The layer's C files are compiled once per process and platform; each FMU adds its generated
    ``model.c`` and a link. Everything runs in fresh temporary folders with relative file names, fixed flags,
    ``-g0`` and ``-s``: the same source, spec and compiler give byte-identical output.
    """
    cc = compiler_for(platform)
    _, flags, pattern, _ = PLATFORMS[platform]
    out_name = pattern.format(spec.model_identifier)
    # libdl.so.2 stays NEEDED: before glibc 2.34 dlopen & co. live there (shim.c binds their old versions)
    libs = ["-Wl,--no-as-needed", "-l:libdl.so.2"] if platform == "linux64" else []
    key = (platform, cc, source_digest())
    with tempfile.TemporaryDirectory(prefix="auvcosim_shim_") as tmp:
        work = Path(tmp)
        _write_sources(work)
        objects = [path.with_suffix(".o").name for path in SOURCES]
        if key not in _OBJECTS:
            for path, obj in zip(SOURCES, objects):
                cmd = [cc, *COMMON_FLAGS, *flags, "-c", "-o", obj, path.name]
                _run(cmd, work, f"compile {path.name} for {platform}")
            _OBJECTS[key] = {obj: (work / obj).read_bytes() for obj in objects}
        else:
            for obj, data in _OBJECTS[key].items():
                (work / obj).write_bytes(data)
        (work / "model.c").write_text(model_source(spec, platform), encoding="ascii")
        try:
            _run(
                [cc, *COMMON_FLAGS, *flags, "-shared", "-s", "-o", out_name, *objects, "model.c", *libs],
                work,
                f"build the {platform} shim",
            )
        except ShimBuildError as exc:
            raise ShimBuildError(f"{spec.model_identifier}: {exc}") from None
        return (work / out_name).read_bytes()


def source_digest() -> bytes:
    """SHA-256 of the shim's C sources (part of each FMU's GUID: its behaviour, not its compiler output)."""
    h = hashlib.sha256()
    for path in (*SOURCES, *HEADERS):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.digest()


# ---------------------------------------------------------------- serialized state format


def pack_state(identity: str, payload: bytes, version: int = STATE_VERSION) -> bytes:
    """Serialized FMU state bytes in the AUVS format (see module docstring)."""
    ident = identity.encode("ascii")
    body = ident + payload
    return struct.pack("<4sHHII", STATE_MAGIC, version, len(ident), zlib.crc32(body), len(payload)) + body


def state_problem(data: bytes, identity: str) -> str | None:
    """What is wrong with serialized state bytes for the FMU build ``identity`` (None: valid).

    The same checks, in the same order, as the shim's fmi2DeSerializeFMUstate: length, magic,
    version, lengths, CRC-32, identity.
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
