"""The serialized FMU state of the project's FMUs: versioned, checksummed, checked before use.

Standard library only (bundled into every FMU). Layout of the bytes that
``fmi2SerializeFMUstate`` returns (integers little-endian)::

    offset   size  field
    0        4     magic b"AUVS"
    4        2     format version, 1
    6        2     L_id: length of the identity string
    8        4     CRC-32 (zlib.crc32) of bytes [16, end)
    12       4     L_p: length of the payload
    16       L_id  identity, ASCII: "<modelIdentifier>:<12-hex source hash>"
    16+L_id  L_p   payload: UTF-8 JSON of the complete state

The identity names the FMU type and its build: the model identifier is the FMU class name, the
hash the one in the build-unique name of the bundled package (``auvcosim_<hash12>``, see
``src/auvcosim/build.py``). A state is restored only into an FMU of the same identity, and only
after every check has passed: :func:`decode` returns ``(payload, None)`` or ``(None, reason)``
and never raises; the reason names what is wrong.

A *schema* describes the JSON a model accepts (:func:`check`): ``float`` a number (int or float,
not bool), ``int``, ``bool``, ``str``, ``None``; a dict ``{key: schema}`` exactly these keys; a
two-element list ``[schema, n]`` a list of ``n`` items (``n = None``: any length); a tuple of
schemas: any one of them.
"""

import json
import struct
import zlib

MAGIC = b"AUVS"
VERSION = 1
HEADER = struct.Struct("<4sHHII")  # magic, version, L_id, CRC-32, L_p: 16 bytes
NO_HASH = "000000000000"  # identity hash of code that is not a built bundle (imported from src/)


def identity(model_identifier, package):
    """``"<modelIdentifier>:<hash12>"`` for a class of ``package`` (``auvcosim_<hash12>`` in an FMU)."""
    root = package.split(".")[0]
    tail = root[len("auvcosim_") :] if root.startswith("auvcosim_") else ""
    if len(tail) != 12 or any(c not in "0123456789abcdef" for c in tail):
        tail = NO_HASH
    return f"{model_identifier}:{tail}"


def encode(ident, payload):
    """The serialized state: header, ``ident`` and the JSON of ``payload`` (floats round-trip exactly)."""
    ident_bytes = ident.encode("ascii")
    body = json.dumps(payload, separators=(",", ":"), sort_keys=True, allow_nan=True).encode("utf-8")
    rest = ident_bytes + body
    return HEADER.pack(MAGIC, VERSION, len(ident_bytes), zlib.crc32(rest), len(body)) + rest


def decode(data, ident, schema=None):
    """Check and parse serialized state bytes; ``(payload, None)`` or ``(None, reason)``, never raises.

    Checks, in this order: a bytes-like object, at least the 16 header bytes, the magic, the
    version, that the lengths in the header add up to the size, the CRC-32, the identity
    (``ident`` of this FMU), UTF-8 JSON, and the payload against ``schema`` (when given).
    """
    try:
        return _decode(data, ident, schema)
    except Exception as exc:  # a decoder that raises would take the FMU down (pythonfmu 0.7)
        return None, f"cannot decode the state: {type(exc).__name__}: {exc}"


def _decode(data, ident, schema):
    if not isinstance(data, (bytes, bytearray, memoryview)):
        return None, f"not bytes but {type(data).__name__}"
    data = bytes(data)
    size = len(data)
    if size < HEADER.size:
        return None, f"too short: {size} bytes, the header alone has {HEADER.size}"
    magic, version, l_id, crc, l_p = HEADER.unpack_from(data)
    if magic != MAGIC:
        return None, f"bad magic {magic!r} (expected {MAGIC!r}): not a state of this project's FMUs"
    if version != VERSION:
        return None, f"unsupported state format version {version} (this FMU reads version {VERSION})"
    if HEADER.size + l_id + l_p != size:
        return None, (
            f"length mismatch: the header announces {HEADER.size} + {l_id} + {l_p} = "
            f"{HEADER.size + l_id + l_p} bytes, got {size} (truncated or padded)"
        )
    actual = zlib.crc32(data[HEADER.size :])
    if actual != crc:
        return None, f"checksum mismatch: CRC-32 0x{actual:08x}, the header says 0x{crc:08x} (corrupted bytes)"
    try:
        got = data[HEADER.size : HEADER.size + l_id].decode("ascii")
    except UnicodeDecodeError:
        return None, "the identity is not ASCII"
    if got != ident:
        name, _, build = got.partition(":")
        mine, _, my_build = ident.partition(":")
        if name == mine:
            return None, f"state of another build of {name} (source hash {build}; this FMU is {my_build})"
        return None, f"state of another FMU: {got!r} (this FMU is {ident!r})"
    try:
        payload = json.loads(data[HEADER.size + l_id :].decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        return None, f"the payload is not valid UTF-8 JSON: {exc}"
    if schema is not None:
        problem = check(payload, schema)
        if problem is not None:
            return None, f"the payload is not a state of this model: {problem}"
    return payload, None


def check(value, schema, path="state"):
    """``None`` if ``value`` matches ``schema`` (see the module docstring), else the first mismatch."""
    if schema is None:
        return None if value is None else f"{path} must be null, got {_kind(value)}"
    if schema is float:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        return None if ok else f"{path} must be a number, got {_kind(value)}"
    if schema is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
        return None if ok else f"{path} must be an integer, got {_kind(value)}"
    if schema is bool or schema is str:
        ok = isinstance(value, schema)
        return None if ok else f"{path} must be a {'boolean' if schema is bool else 'string'}, got {_kind(value)}"
    if isinstance(schema, tuple):
        problems = [check(value, alt, path) for alt in schema]
        if any(p is None for p in problems):
            return None
        if value is not None:  # "must be null" says nothing useful about a value that is there
            problems = [p for alt, p in zip(schema, problems) if alt is not None] or problems
        return " or ".join(problems)
    if isinstance(schema, dict):
        if not isinstance(value, dict):
            return f"{path} must be an object, got {_kind(value)}"
        missing = sorted(set(schema) - set(value))
        extra = sorted(set(value) - set(schema))
        if missing or extra:
            parts = ([f"missing keys {missing}"] if missing else []) + ([f"unknown keys {extra}"] if extra else [])
            return f"{path}: {', '.join(parts)}"
        for key, sub in schema.items():
            problem = check(value[key], sub, f"{path}.{key}")
            if problem is not None:
                return problem
        return None
    if isinstance(schema, list):
        item, n = schema
        if not isinstance(value, list):
            return f"{path} must be a list, got {_kind(value)}"
        if n is not None and len(value) != n:
            return f"{path} must have {n} entries, got {len(value)}"
        for i, v in enumerate(value):
            problem = check(v, item, f"{path}[{i}]")
            if problem is not None:
                return problem
        return None
    raise TypeError(f"{path}: unknown schema {schema!r}")


def _kind(value):
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return f"the number {value!r}"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, dict):
        return "an object"
    return type(value).__name__
