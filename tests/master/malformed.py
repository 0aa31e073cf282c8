"""A generator of malformed SSP inputs for the master's pre-flight.

:func:`build_base` writes one valid system (three instances ``a -> b -> c`` of the
fixture FMU ``mfx_sentinel``, which leaves a file in ``$MFX_SENTINEL_DIR`` when it is
instantiated); :data:`CASES` holds one :class:`Case` per defect, each turning the base
into an input with exactly that one defect (an ``.ssp``, a folder or an ``.ssd``,
possibly with extra command-line arguments or environment variables) and the fragment
that the one message refusing it must contain (the element it names).

Categories: archive, xml, structure, types, units, values, experiment, fmu.

Run as a script (``python malformed.py < jobs.json``), it is a driver that types many
``auvcosim`` command lines in one process (:func:`drive`): each through
:func:`auvcosim.cli.main`, with its own working folder, environment variables and
``TMPDIR``, its stdout and stderr captured, an escaping exception recorded as a traceback.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import random
import re
import stat
import struct
import sys
import tempfile
import traceback
import warnings
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

FIXTURES = Path(__file__).resolve().parent / "fixtures"
SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
OSP = "http://opensimulationplatform.com/SSP/OSPAnnotations"
MIB = 1024**2
_DATE = (2020, 1, 1, 0, 0, 0)

# ----------------------------------------------------------------------------- the fixture FMU


def _patch_model_description(data: bytes) -> bytes:
    """Bounds, ModelStructure (Outputs, InitialUnknowns with dependencies) for mfx_sentinel."""
    root = etree.fromstring(data)
    variables = root.find("ModelVariables").findall("ScalarVariable")
    index = {v.get("name"): i + 1 for i, v in enumerate(variables)}
    for v in variables:
        bounds = {"gain": ("0", "10"), "count": ("1", "100")}.get(v.get("name"))
        if bounds:
            typed = v[0]
            typed.set("min", bounds[0])
            typed.set("max", bounds[1])
    old = root.find("ModelStructure")
    if old is not None:
        root.remove(old)
    structure = etree.SubElement(root, "ModelStructure")
    outputs = etree.SubElement(structure, "Outputs")
    for name, deps in (("one", ()), ("y", ("u",)), ("n", ("k",))):
        etree.SubElement(outputs, "Unknown", index=str(index[name]), dependencies=" ".join(str(index[d]) for d in deps))
    initial = etree.SubElement(structure, "InitialUnknowns")
    for name, deps in sorted((("twice", ("gain",)), ("y", ("u",)), ("n", ("k",))), key=lambda x: index[x[0]]):
        etree.SubElement(initial, "Unknown", index=str(index[name]), dependencies=" ".join(str(index[d]) for d in deps))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def build_sentinel_fmu(dest: Path) -> Path:
    """Build ``mfx_sentinel.fmu`` into ``dest`` with pythonfmu and patch its modelDescription.xml."""
    from pythonfmu.builder import FmuBuilder

    fmu = Path(FmuBuilder.build_FMU(FIXTURES / "mfx_sentinel.py", dest=dest, project_files=[]))
    rewrite_fmu(fmu, fmu, {"modelDescription.xml": _patch_model_description})
    return fmu


def fmu_entries(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as zf:
        return {i.filename: zf.read(i.filename) for i in zf.infolist()}


def rewrite_fmu(src: Path, dst: Path, changes: dict[str, Callable[[bytes], bytes | None]], extra=()) -> Path:
    """Copy an FMU, transforming entries (a function returning None drops the entry) and appending ``extra``."""
    entries = fmu_entries(src)
    out = {}
    for name, data in entries.items():
        if name in changes:
            data = changes[name](data)
            if data is None:
                continue
        out[name] = data
    write_zip(dst, list(out.items()) + list(extra))
    return dst


# ----------------------------------------------------------------------------- zip writing


def write_zip(path: Path, entries, method=zipfile.ZIP_DEFLATED) -> Path:
    """Write ``entries`` (name, bytes) or (ZipInfo, bytes) pairs, in order, with a fixed date."""
    with warnings.catch_warnings(), zipfile.ZipFile(path, "w", method) as zf:
        warnings.simplefilter("ignore", UserWarning)  # a duplicate name is one of the cases
        for name, data in entries:
            info = name if isinstance(name, zipfile.ZipInfo) else zipfile.ZipInfo(name, _DATE)
            if not isinstance(name, zipfile.ZipInfo):
                info.compress_type = method
            zf.writestr(info, data)
    return path


def zip_with_zeros(path: Path, entries, name: str, size: int) -> Path:
    """``entries`` plus one entry of ``size`` zero bytes, deflated while streaming (a zip bomb)."""
    write_zip(path, entries)
    info = zipfile.ZipInfo(name, _DATE)
    info.compress_type = zipfile.ZIP_DEFLATED
    with zipfile.ZipFile(path, "a") as zf, zf.open(info, "w") as f:
        chunk = bytes(MIB)
        for _ in range(size // MIB):
            f.write(chunk)
        f.write(bytes(size % MIB))
    return path


# ----------------------------------------------------------------------------- the base system


def ssv(values: dict[str, tuple[str, str]], set_name: str = "base") -> str:
    """An ssv:ParameterSet; ``values`` maps a name to (ssv type, value text)."""
    params = "".join(
        f'\n    <ssv:Parameter name="{n}"><ssv:{t} value="{v}"/></ssv:Parameter>' for n, (t, v) in values.items()
    )
    return (
        f'<?xml version="1.0" encoding="UTF-8"?>\n<ssv:ParameterSet xmlns:ssv="{SSV}" version="1.0" '
        f'name="{set_name}">\n  <ssv:Parameters>{params}\n  </ssv:Parameters>\n</ssv:ParameterSet>\n'
    )


BASE_SSV = {
    "a.ssv": ssv({"bias": ("Real", "1.0"), "count": ("Integer", "2")}),
    "b.ssv": ssv({"gain": ("Real", "2.0"), "count": ("Integer", "3"), "flag": ("Boolean", "true")}),
    "c.ssv": ssv({"gain": ("Real", "3.0"), "label": ("String", "c")}),
}

_ANN = '<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">{}</ssc:Annotation></ssd:Annotations>'

BASE_SSD = f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="{SSD}" xmlns:ssc="{SSC}" xmlns:ssv="{SSV}" xmlns:osp="{OSP}" \
version="1.0" name="base">
  <ssd:System name="base">
    <ssd:Elements>
      <ssd:Component name="a" type="application/x-fmu-sharedlibrary" source="resources/sentinel.fmu">
        <ssd:Connectors>
          <ssd:Connector name="y" kind="output"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="n" kind="output"><ssc:Integer/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding source="resources/a.ssv"/></ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="b" type="application/x-fmu-sharedlibrary" source="resources/sentinel.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="k" kind="input"><ssc:Integer/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real unit="m"/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding source="resources/b.ssv"/></ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="c" type="application/x-fmu-sharedlibrary" source="resources/sentinel.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="km"/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding source="resources/c.ssv"/></ssd:ParameterBindings>
        {_ANN.format('<osp:StepSizeHint value="0.2"/>')}
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="a" startConnector="y" endElement="b" endConnector="u"/>
      <ssd:Connection startElement="a" startConnector="n" endElement="b" endConnector="k"/>
      <ssd:Connection startElement="b" startConnector="y" endElement="c" endConnector="u">\
<ssc:LinearTransformation factor="1.0" offset="0.0"/></ssd:Connection>
    </ssd:Connections>
  </ssd:System>
  <ssd:Units>
    <ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>
    <ssc:Unit name="km"><ssc:BaseUnit m="1" factor="1000"/></ssc:Unit>
  </ssd:Units>
  <ssd:DefaultExperiment startTime="0" stopTime="1">
    {_ANN.format('<osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="0.1"/></osp:Algorithm>')}
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
"""

SSD_NAME = "SystemStructure.ssd"


@dataclass
class Base:
    """The valid base system, built once per session.

    Attributes
    ----------
    fmu : Path
        The patched ``mfx_sentinel.fmu``.
    folder : Path
        The base as an SSD folder (``SystemStructure.ssd``, ``resources/``).
    ssp : Path
        The base packed as ``base.ssp``.
    """

    fmu: Path
    folder: Path
    ssp: Path

    def entries(self, ssd: str = BASE_SSD, ssvs: dict[str, str] | None = None, fmus=None) -> list:
        """Entries of an SSP of the base with the SSD text, .ssv texts and FMU files given."""
        ssvs = BASE_SSV if ssvs is None else ssvs
        fmus = {"sentinel.fmu": self.fmu.read_bytes()} if fmus is None else fmus
        items = [(SSD_NAME, ssd.encode())]
        items += [(f"resources/{n}", (t.encode() if isinstance(t, str) else t)) for n, t in ssvs.items()]
        items += [(f"resources/{n}", d) for n, d in fmus.items()]
        return items


def build_base(root: Path) -> Base:
    """The fixture FMU, the base folder and ``base.ssp`` under ``root``."""
    root.mkdir(parents=True, exist_ok=True)
    fmu = build_sentinel_fmu(root)
    folder = root / "base"
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    (folder / SSD_NAME).write_text(BASE_SSD)
    for name, text in BASE_SSV.items():
        (folder / "resources" / name).write_text(text)
    (folder / "resources" / "sentinel.fmu").write_bytes(fmu.read_bytes())
    base = Base(fmu=fmu, folder=folder, ssp=root / "base.ssp")
    write_zip(base.ssp, base.entries())
    return base


# ----------------------------------------------------------------------------- cases


@dataclass(frozen=True)
class Case:
    """One malformed input.

    Attributes
    ----------
    name, category : str
    expect : str
        A fragment of the one message that refuses it (naming the element).
    make : callable
        ``make(base, folder) -> path``: writes the input under ``folder``, returns what to run.
    args : tuple of str
        Extra ``auvcosim run`` arguments.
    env : dict or callable
        Extra environment variables (limits), or ``env(base, path) -> dict`` for limits that
        depend on the sizes of the input.
    """

    name: str
    category: str
    expect: str
    make: Callable[[Base, Path], Path]
    args: tuple[str, ...] = ()
    env: dict[str, str] | Callable[[Base, Path], dict[str, str]] = field(default_factory=dict)

    def environment(self, base: Base, path: Path) -> dict[str, str]:
        return self.env(base, path) if callable(self.env) else dict(self.env)


CASES: list[Case] = []


def case(category: str, expect: str, *, args=(), env=None, name=None):
    def register(fn):
        CASES.append(
            Case(name or fn.__name__, category, expect, fn, tuple(args), env if callable(env) else dict(env or {}))
        )
        return fn

    return register


def _sub(text: str, old: str, new: str, count: int = 1) -> str:
    """Replace ``old`` (which must occur ``count`` times) by ``new``."""
    assert text.count(old) == count, f"{old!r} occurs {text.count(old)} times"
    return text.replace(old, new)


def ssd_case(category: str, expect: str, edit: Callable[[str], str], *, name: str, args=(), env=None, as_=".ssp"):
    """A case that edits the base SSD text (packed as .ssp, or written as a folder or a bare .ssd)."""

    def make(base: Base, folder: Path) -> Path:
        text = edit(BASE_SSD)
        if as_ == ".ssp":
            return write_zip(folder / f"{name}.ssp", base.entries(ssd=text))
        target = folder / name
        (target / "resources").mkdir(parents=True)
        (target / SSD_NAME).write_text(text)
        for n, t in BASE_SSV.items():
            (target / "resources" / n).write_text(t)
        (target / "resources" / "sentinel.fmu").write_bytes(base.fmu.read_bytes())
        return target if as_ == "folder" else target / SSD_NAME

    CASES.append(Case(name, category, expect, make, tuple(args), dict(env or {})))


def ssv_case(category: str, expect: str, file: str, text: str, *, name: str):
    def make(base: Base, folder: Path) -> Path:
        return write_zip(folder / f"{name}.ssp", base.entries(ssvs={**BASE_SSV, file: text}))

    CASES.append(Case(name, category, expect, make))


def param_case(category: str, expect: str, comp: str, values: dict, *, name: str):
    """A case whose parameter file for ``comp`` adds or replaces ``values`` (name -> (type, text))."""
    original = {
        "a": {"bias": ("Real", "1.0"), "count": ("Integer", "2")},
        "b": {"gain": ("Real", "2.0"), "count": ("Integer", "3"), "flag": ("Boolean", "true")},
        "c": {"gain": ("Real", "3.0"), "label": ("String", "c")},
    }[comp]
    ssv_case(category, expect, f"{comp}.ssv", ssv({**original, **values}), name=name)


def fmu_case(category: str, expect: str, transform: Callable[[Base, Path], bytes], *, name: str, only_c=True):
    """A case whose FMU is replaced: for component c only (resources/bad.fmu), or for all three."""

    def make(base: Base, folder: Path) -> Path:
        data = transform(base, folder)
        if only_c:
            ssd = _sub(
                BASE_SSD,
                '<ssd:Component name="c" type="application/x-fmu-sharedlibrary" source="resources/sentinel.fmu">',
                '<ssd:Component name="c" type="application/x-fmu-sharedlibrary" source="resources/bad.fmu">',
            )
            fmus = {"sentinel.fmu": base.fmu.read_bytes(), "bad.fmu": data}
            return write_zip(folder / f"{name}.ssp", base.entries(ssd=ssd, fmus=fmus))
        return write_zip(folder / f"{name}.ssp", base.entries(fmus={"sentinel.fmu": data}))

    CASES.append(Case(name, category, expect, make))


def md_case(category: str, expect: str, edit: Callable[[str], str], *, name: str):
    """An FMU (for component c) whose modelDescription.xml text is edited."""

    def transform(base: Base, folder: Path) -> bytes:
        out = folder / "bad.fmu"
        rewrite_fmu(base.fmu, out, {"modelDescription.xml": lambda d: edit(d.decode()).encode()})
        return out.read_bytes()

    fmu_case(category, expect, transform, name=name)


def _entries_case(category: str, expect: str, extra: Callable[[Base, Path], list], *, name: str, env=None):
    def make(base: Base, folder: Path) -> Path:
        return write_zip(folder / f"{name}.ssp", base.entries() + extra(base, folder))

    CASES.append(Case(name, category, expect, make, (), dict(env or {})))


# --- archive -------------------------------------------------------------------------------


@case("archive", "is neither an .ssp archive (zip), an .ssd file nor a folder")
def not_a_zip(base, folder):
    (folder / "x.ssp").write_bytes(b"hello, this is not an archive\n")
    return folder / "x.ssp"


@case("archive", "is empty, not an .ssp archive")
def empty_file(base, folder):
    (folder / "empty.ssp").write_bytes(b"")
    return folder / "empty.ssp"


@case("archive", "is an XML file, not an .ssp archive (zip)")
def xml_named_ssp(base, folder):
    (folder / "system.ssp").write_text(BASE_SSD)
    return folder / "system.ssp"


@case("archive", "is not a readable zip archive (truncated or damaged?)")
def truncated_zip(base, folder):
    data = base.ssp.read_bytes()
    (folder / "cut.ssp").write_bytes(data[: len(data) // 2])
    return folder / "cut.ssp"


@case("archive", "cannot be extracted, the archive is damaged")
def damaged_data(base, folder):
    path = write_zip(folder / "damaged.ssp", base.entries())
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo("resources/b.ssv")
    start = info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)
    for i in range(start + 5, start + min(info.compress_size, 60)):
        data[i] ^= 0x5A
    path.write_bytes(bytes(data))
    return path


_entries_case(
    "archive",
    "entry '../../../escaped.txt' contains '..' and would land outside the extraction folder",
    lambda base, folder: [("../../../escaped.txt", b"owned")],
    name="zip_slip_dotdot",
)


@case("archive", "is an absolute path and would land outside the extraction folder")
def zip_slip_absolute(base, folder):
    return write_zip(folder / "abs.ssp", base.entries() + [(str(folder.parent / "escaped-abs.txt"), b"owned")])


_entries_case(
    "archive",
    "contains a backslash and would land outside the extraction folder",
    lambda base, folder: [("..\\..\\escaped-bs.txt", b"owned")],
    name="zip_slip_backslash",
)


def _symlink(base, folder):
    info = zipfile.ZipInfo("resources/link", _DATE)
    info.external_attr = (stat.S_IFLNK | 0o777) << 16
    return [(info, b"/etc/passwd")]


_entries_case("archive", "entry 'resources/link' is a symbolic link", _symlink, name="zip_symlink")
_entries_case(
    "archive",
    f"entry '{SSD_NAME}' appears 2 times",
    lambda base, folder: [(SSD_NAME, BASE_SSD.encode())],
    name="duplicate_entry",
)


@case("archive", "entry 'resources' is a file, and 4 other entries lie inside it")
def file_folder_clash(base, folder):
    return write_zip(folder / "clash.ssp", base.entries() + [("resources", b"a file")])


def _patch_entry(path: Path, name: str, local_offset: int, central_offset: int, value: int) -> Path:
    """Overwrite a 16-bit field of ``name``'s local file header and central directory record."""
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as zf:
        info = zf.getinfo(name)
    struct.pack_into("<H", data, info.header_offset + local_offset, value)
    pos = data.find(b"PK\x01\x02")
    while pos >= 0:  # central directory records: name length at +28, name at +46
        (length,) = struct.unpack_from("<H", data, pos + 28)
        if data[pos + 46 : pos + 46 + length] == name.encode():
            struct.pack_into("<H", data, pos + central_offset, value)
        pos = data.find(b"PK\x01\x02", pos + 4)
    path.write_bytes(bytes(data))
    return path


@case("archive", "entry 'resources/secret.bin' is encrypted")
def encrypted_entry(base, folder):
    path = write_zip(folder / "secret.ssp", base.entries() + [("resources/secret.bin", b"0123456789")])
    return _patch_entry(path, "resources/secret.bin", 6, 8, 0x1)  # general purpose flag, bit 0: encrypted


@case("archive", "entry 'resources/odd.bin' uses compression method 99")
def unknown_compression(base, folder):
    path = write_zip(folder / "method.ssp", base.entries() + [("resources/odd.bin", b"x" * 100)], zipfile.ZIP_STORED)
    return _patch_entry(path, "resources/odd.bin", 8, 10, 99)  # compression method


@case("archive", "bomb.ssp': would expand to 2697")
def bomb_by_size(base, folder):
    return zip_with_zeros(folder / "bomb.ssp", base.entries(), "resources/zeros.bin", 257 * MIB)


@case("archive", "entry 'resources/zeros.bin' expands from")
def bomb_by_ratio(base, folder):
    return zip_with_zeros(folder / "ratio.ssp", base.entries(), "resources/zeros.bin", 16 * MIB)


@case("archive", "more than the limit of 4.0 MiB for one system", env={"AUVCOSIM_MAX_EXTRACT_BYTES": str(4 * MIB)})
def bomb_by_size_env_limit(base, folder):
    noise = random.Random(0).randbytes(5 * MIB)  # incompressible: only the size limit applies
    return write_zip(folder / "noise.ssp", base.entries() + [("resources/noise.bin", noise)])


@case("archive", "entries, more than the limit of 3 per archive", env={"AUVCOSIM_MAX_ARCHIVE_ENTRIES": "3"})
def too_many_entries_env_limit(base, folder):
    return write_zip(folder / "many.ssp", base.entries())


def _bombed_fmu(size):
    def transform(base, folder):
        return zip_with_zeros(
            folder / "bomb.fmu", list(fmu_entries(base.fmu).items()), "resources/zeros.bin", size
        ).read_bytes()

    return transform


fmu_case(
    "archive",
    "component 'a': FMU 'resources/sentinel.fmu': entry 'resources/zeros.bin' expands from",
    _bombed_fmu(16 * MIB),
    name="nested_fmu_bomb_by_ratio",
    only_c=False,
)


def budget_env(base: Base, path: Path) -> dict[str, str]:
    """A limit that the .ssp at ``path`` and one FMU fit in, but not a second FMU."""
    with zipfile.ZipFile(path) as zf:
        ssp_total = sum(i.file_size for i in zf.infolist())
    with zipfile.ZipFile(base.fmu) as zf:
        fmu_total = sum(i.file_size for i in zf.infolist())
    return {"AUVCOSIM_MAX_EXTRACT_BYTES": str(ssp_total + fmu_total + fmu_total // 2)}


@case("archive", "component 'c': FMU 'resources/other.fmu': would expand to", env=budget_env)
def nested_budget_shared_by_fmus(base, folder):
    ssd = _sub(
        BASE_SSD,
        '<ssd:Component name="c" type="application/x-fmu-sharedlibrary" source="resources/sentinel.fmu">',
        '<ssd:Component name="c" type="application/x-fmu-sharedlibrary" source="resources/other.fmu">',
    )
    other = rewrite_fmu(base.fmu, folder / "other.fmu", {}, extra=[("resources/padding.txt", b"p")]).read_bytes()
    fmus = {"sentinel.fmu": base.fmu.read_bytes(), "other.fmu": other}
    return write_zip(folder / "two.ssp", base.entries(ssd=ssd, fmus=fmus))


@case("archive", f"archive has no {SSD_NAME} at its root")
def missing_ssd(base, folder):
    return write_zip(folder / "nossd.ssp", base.entries()[1:])


@case("archive", f"found 'sub/{SSD_NAME}'; it must be at the root")
def ssd_elsewhere(base, folder):
    return write_zip(folder / "sub.ssp", [(f"sub/{n}", d) for n, d in base.entries()])


@case("archive", "is an FMU, not an SSP archive")
def fmu_renamed_ssp(base, folder):
    (folder / "fmu.ssp").write_bytes(base.fmu.read_bytes())
    return folder / "fmu.ssp"


@case("archive", f"has no {SSD_NAME}")
def folder_without_ssd(base, folder):
    (folder / "empty-folder" / "resources").mkdir(parents=True)
    return folder / "empty-folder"


# --- xml -----------------------------------------------------------------------------------

ssd_case(
    "xml", "is not well-formed XML", lambda t: _sub(t, "</ssd:Elements>", "</ssd:Element>"), name="ssd_not_well_formed"
)
ssd_case(
    "xml",
    "has a DOCTYPE declaration",
    lambda t: _sub(
        t,
        '<?xml version="1.0" encoding="UTF-8"?>\n',
        '<?xml version="1.0"?>\n<!DOCTYPE x [<!ENTITY s SYSTEM "file:///etc/passwd">]>\n',
    ).replace('name="base">\n  <ssd:System', 'name="&s;">\n  <ssd:System', 1),
    name="ssd_external_entity",
)
ssv_case(
    "xml",
    "file 'resources/b.ssv': has a DOCTYPE declaration",
    "b.ssv",
    '<?xml version="1.0"?>\n<!DOCTYPE p [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">]>\n'
    + BASE_SSV["b.ssv"].split("\n", 1)[1].replace('name="base"', 'name="&b;"'),
    name="ssv_billion_laughs",
)
ssd_case(
    "xml",
    "expected SSP 1.0's http://ssp-standard.org/SSP1/SystemStructureDescription",
    lambda t: t.replace(f'xmlns:ssd="{SSD}"', 'xmlns:ssd="http://example.org/not-ssp"'),
    name="ssd_wrong_namespace",
)
ssd_case(
    "xml",
    "is SSP 2.x (version='2.0'); this master reads SSP 1.0 only",
    lambda t: _sub(t, 'version="1.0" name="base"', 'version="2.0" name="base"'),
    name="ssp_2_0_version",
)
ssd_case(
    "xml",
    "namespace 'http://ssp-standard.org/SSP2/SystemStructureDescription' is not SSP 1.0's",
    lambda t: t.replace(f'xmlns:ssd="{SSD}"', 'xmlns:ssd="http://ssp-standard.org/SSP2/SystemStructureDescription"'),
    name="ssp_2_namespace",
)
ssd_case(
    "xml",
    "expected ssd:SystemStructureDescription of SSP 1.0",
    lambda t: BASE_SSV["a.ssv"],
    name="ssd_is_a_parameter_set",
)
ssd_case("xml", f"file '{SSD_NAME}': is empty", lambda t: "", name="ssd_empty")
ssd_case("xml", "is not well-formed XML", lambda t: "\x00\x01\x02 binary \xff garbage", name="ssd_binary_garbage")
ssd_case(
    "xml",
    "has no ssd:System",
    lambda t: re.sub(r"<ssd:System name=\"base\">.*</ssd:System>\n", "", t, flags=re.S),
    name="ssd_without_system",
)
ssd_case(
    "xml",
    "is not well-formed XML",
    lambda t: _sub(
        t,
        "<ssd:DefaultExperiment",
        "<ssd:Annotations>" + "<x>" * 5000 + "</x>" * 5000 + "</ssd:Annotations><ssd:DefaultExperiment",
    ),
    name="ssd_nesting_too_deep",
)
ssv_case(
    "xml",
    "file 'resources/c.ssv': is not well-formed XML",
    "c.ssv",
    BASE_SSV["c.ssv"][:-30],
    name="ssv_not_well_formed",
)
ssv_case("xml", "expected ssv:ParameterSet", "c.ssv", BASE_SSD, name="ssv_wrong_root")

# --- structure -----------------------------------------------------------------------------

_CONN_BC = (
    '<ssd:Connection startElement="b" startConnector="y" endElement="c" endConnector="u">'
    '<ssc:LinearTransformation factor="1.0" offset="0.0"/></ssd:Connection>'
)
_CONNS_END = "    </ssd:Connections>"
_CONN_AB_K = '<ssd:Connection startElement="a" startConnector="n" endElement="b" endConnector="k"/>'
_A_N = '<ssd:Connector name="n" kind="output"><ssc:Integer/></ssd:Connector>'
_A_U = '<ssd:Connector name="u" kind="input"><ssc:Real unit="m"/></ssd:Connector>'


def _add_connection(xml: str) -> Callable[[str], str]:
    return lambda t: _sub(t, _CONNS_END, f"      {xml}\n{_CONNS_END}")


ssd_case(
    "structure",
    "connection 'a.y -> ghost.u': unknown component 'ghost'",
    _add_connection('<ssd:Connection startElement="a" startConnector="y" endElement="ghost" endConnector="u"/>'),
    name="unknown_component",
)
ssd_case(
    "structure",
    "connection 'a.y -> c.nope': component 'c' has no connector 'nope' in the SSD",
    _add_connection('<ssd:Connection startElement="a" startConnector="y" endElement="c" endConnector="nope"/>'),
    name="unknown_connector",
)
ssd_case(
    "structure",
    "component 'b': name used twice in ssd:Elements",
    lambda t: _sub(
        t,
        '<ssd:Component name="c"',
        '<ssd:Component name="b" source="resources/sentinel.fmu"/>\n      <ssd:Component name="c"',
    ),
    name="duplicate_component",
)
ssd_case(
    "structure",
    "connector 'b.u': declared twice",
    lambda t: _sub(
        t,
        '<ssd:Connector name="k" kind="input">',
        '<ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector><ssd:Connector name="k" kind="input">',
    ),
    name="duplicate_connector",
)
ssd_case(
    "structure",
    "connection #4: has no startConnector or endConnector",
    _add_connection('<ssd:Connection startElement="a" startConnector="y" endElement="c"/>'),
    name="dangling_connection",
)
ssd_case(
    "structure",
    "connections to the system's own connectors (no startElement/endElement) are not supported",
    _add_connection('<ssd:Connection startConnector="ext" endElement="c" endConnector="u"/>'),
    name="system_connector",
)
ssd_case(
    "structure",
    "connector 'b.u': kind 'output' in the SSD but causality 'input' in the FMU",
    lambda t: _sub(
        t,
        '<ssd:Connector name="u" kind="input"><ssc:Real unit="m"/>',
        '<ssd:Connector name="u" kind="output"><ssc:Real unit="m"/>',
    ),
    name="connector_kind_mismatch",
)
ssd_case(
    "structure",
    "connection 'b.u -> c.u': starts at 'b.u', which is an input",
    lambda t: _sub(
        t, _CONN_BC, '<ssd:Connection startElement="b" startConnector="u" endElement="c" endConnector="u"/>'
    ),
    name="connection_from_input",
)
ssd_case(
    "structure",
    "connection 'b.y -> a.y': ends at 'a.y', which is an output; a connection must end at an input",
    lambda t: _sub(
        t, _CONN_BC, '<ssd:Connection startElement="b" startConnector="y" endElement="a" endConnector="y"/>'
    ),
    name="connection_to_output",
)
ssd_case(
    "structure",
    "connector 'c.u': input connected twice",
    _add_connection('<ssd:Connection startElement="a" startConnector="y" endElement="c" endConnector="u"/>'),
    name="input_connected_twice",
)
ssd_case(
    "structure",
    "element 'sub' (ssd:System): nested systems are not supported",
    lambda t: _add_connection(
        '<ssd:Connection startElement="sub" startConnector="y" endElement="c" endConnector="u"/>'
    )(_sub(t, _CONN_BC, "")).replace(
        "<ssd:Elements>", '<ssd:Elements>\n      <ssd:System name="sub"><ssd:Elements/></ssd:System>', 1
    ),
    name="nested_system",
)
ssd_case(
    "structure",
    "component 'c': type 'application/x-ssp-package' is not supported",
    lambda t: _sub(
        t,
        '<ssd:Component name="c" type="application/x-fmu-sharedlibrary"',
        '<ssd:Component name="c" type="application/x-ssp-package"',
    ),
    name="component_not_an_fmu",
)
ssd_case(
    "structure",
    "component 'c': has no source",
    lambda t: _sub(
        t,
        '<ssd:Component name="c" type="application/x-fmu-sharedlibrary" source="resources/sentinel.fmu">',
        '<ssd:Component name="c">',
    ),
    name="component_without_source",
)
ssd_case(
    "structure",
    "component 'c': source 'http://example.org/x.fmu' is a URI",
    lambda t: _sub(
        t,
        'name="c" type="application/x-fmu-sharedlibrary" source="resources/sentinel.fmu"',
        'name="c" source="http://example.org/x.fmu"',
    ),
    name="component_source_uri",
)
ssd_case(
    "structure",
    "component 'c': source '/etc/passwd' must be a relative path",
    lambda t: _sub(
        t,
        'name="c" type="application/x-fmu-sharedlibrary" source="resources/sentinel.fmu"',
        'name="c" source="/etc/passwd"',
    ),
    name="component_source_absolute",
)
ssd_case(
    "structure",
    "component 'c': source '../../sentinel.fmu' points outside the archive",
    lambda t: _sub(
        t,
        'name="c" type="application/x-fmu-sharedlibrary" source="resources/sentinel.fmu"',
        'name="c" source="../../sentinel.fmu"',
    ),
    name="component_source_escapes",
)
ssd_case(
    "structure",
    "connector 'c.y': kind 'inout' is not one of input, output, parameter, calculatedParameter",
    lambda t: _sub(
        t, '<ssd:Connector name="y" kind="output"><ssc:Real/>', '<ssd:Connector name="y" kind="inout"><ssc:Real/>'
    ),
    name="unknown_connector_kind",
)
ssd_case(
    "structure",
    "connector 'c.y': Binary connectors are not supported",
    lambda t: _sub(
        t, '<ssd:Connector name="y" kind="output"><ssc:Real/>', '<ssd:Connector name="y" kind="output"><ssc:Binary/>'
    ),
    name="binary_connector",
)
ssd_case(
    "structure",
    "ssd:ParameterMapping is not supported",
    lambda t: _sub(
        t,
        '<ssd:ParameterBinding source="resources/c.ssv"/>',
        '<ssd:ParameterBinding source="resources/c.ssv"><ssd:ParameterMapping/></ssd:ParameterBinding>',
    ),
    name="parameter_mapping",
)
ssd_case(
    "structure",
    "file 'resources/missing.ssv' not found",
    lambda t: _sub(t, 'source="resources/c.ssv"', 'source="resources/missing.ssv"'),
    name="parameter_file_missing",
)
ssd_case(
    "structure",
    "sourceBase='component' is not supported",
    lambda t: _sub(
        t,
        '<ssd:ParameterBinding source="resources/c.ssv"/>',
        '<ssd:ParameterBinding source="resources/c.ssv" sourceBase="component"/>',
    ),
    name="parameter_source_base",
)
ssd_case(
    "structure",
    "system-level parameter 'ghost.gain': must be named component.variable with an existing component",
    lambda t: _sub(
        t,
        '<ssd:System name="base">\n',
        '<ssd:System name="base">\n'
        '    <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" '
        'name="base"><ssv:Parameters><ssv:Parameter name="ghost.gain"><ssv:Real value="1"/></ssv:Parameter>'
        "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>\n",
    ),
    name="system_binding_unknown_component",
)
ssd_case(
    "structure",
    "system: has no components",
    lambda t: re.sub(r"<ssd:Elements>.*</ssd:Connections>", "<ssd:Elements/>", t, flags=re.S),
    name="no_components",
)
ssd_case(
    "structure",
    "algebraic loop: components 'a', 'b' form a cycle of direct feedthrough",
    lambda t: _add_connection('<ssd:Connection startElement="b" startConnector="y" endElement="a" endConnector="u"/>')(
        _sub(
            t,
            _A_N,
            _A_N + _A_U,
        )
    ),
    name="algebraic_loop",
    args=("--strict",),  # by default Gauss-Seidel delays a connection to break the cycle
)
ssd_case(
    "structure",
    "component #4 in ssd:Elements: has no name",
    lambda t: _sub(
        t, "    </ssd:Elements>", '      <ssd:Component source="resources/sentinel.fmu"/>\n    </ssd:Elements>'
    ),
    name="component_without_name",
)

# --- types ---------------------------------------------------------------------------------

ssd_case(
    "types",
    "connection 'a.y -> b.k': type mismatch, Real -> Integer",
    lambda t: _sub(
        t, 'startConnector="n" endElement="b" endConnector="k"', 'startConnector="y" endElement="b" endConnector="k"'
    ),
    name="real_to_integer",
)
ssd_case(
    "types",
    "connection 'a.n -> c.u': type mismatch, Integer -> Real",
    lambda t: _sub(
        t, _CONN_BC, '<ssd:Connection startElement="a" startConnector="n" endElement="c" endConnector="u"/>'
    ),
    name="integer_to_real",
)
ssd_case(
    "types",
    "connector 'b.u': type Integer in the SSD but Real in the FMU",
    lambda t: _sub(
        t,
        '<ssd:Connector name="u" kind="input"><ssc:Real unit="m"/></ssd:Connector>\n          <ssd:Connector name="k"',
        '<ssd:Connector name="u" kind="input"><ssc:Integer/></ssd:Connector>\n          <ssd:Connector name="k"',
    ),
    name="connector_type_mismatch",
)
ssd_case(
    "types",
    "connection 'a.n -> b.k': a LinearTransformation is only allowed on Real connections, not Integer",
    lambda t: _sub(
        t,
        _CONN_AB_K,
        _CONN_AB_K[:-2] + '><ssc:LinearTransformation factor="2" offset="0"/></ssd:Connection>',
    ),
    name="linear_transformation_on_integer",
)
ssd_case(
    "types",
    "connection 'a.n -> b.k': ssc:IntegerMappingTransformation is not supported",
    lambda t: _sub(
        t,
        _CONN_AB_K,
        _CONN_AB_K[:-2] + "><ssc:IntegerMappingTransformation/></ssd:Connection>",
    ),
    name="mapping_transformation",
)

# --- units ---------------------------------------------------------------------------------

ssd_case(
    "units",
    "connection 'b.y -> c.u': units 'm' and 's' have different SI base units",
    lambda t: _sub(t, '<ssc:Real unit="km"/>', '<ssc:Real unit="s"/>').replace(
        '<ssc:Unit name="km">', '<ssc:Unit name="s"><ssc:BaseUnit s="1"/></ssc:Unit>\n    <ssc:Unit name="km">'
    ),
    name="incompatible_units",
)
ssd_case(
    "units",
    "connector 'c.u': unit 'furlong' is not defined in ssd:Units",
    lambda t: _sub(t, '<ssc:Real unit="km"/>', '<ssc:Real unit="furlong"/>'),
    name="unknown_unit",
)
ssd_case(
    "units",
    "connector 'a.n': a unit is only allowed on Real connectors, not on Integer",
    lambda t: _sub(
        t,
        '<ssd:Connector name="n" kind="output"><ssc:Integer/>',
        '<ssd:Connector name="n" kind="output"><ssc:Integer unit="m"/>',
    ),
    name="unit_on_integer",
)
ssd_case(
    "units",
    "unit 'km': exponent m='1.5' is not an integer",
    lambda t: _sub(t, '<ssc:BaseUnit m="1" factor="1000"/>', '<ssc:BaseUnit m="1.5" factor="1000"/>'),
    name="unit_exponent_not_integer",
)
ssd_case(
    "units",
    "unit 'km': factor must not be zero",
    lambda t: _sub(t, '<ssc:BaseUnit m="1" factor="1000"/>', '<ssc:BaseUnit m="1" factor="0"/>'),
    name="unit_factor_zero",
)
ssd_case(
    "units",
    "unit 'km': attribute factor='NaN' is not a finite number",
    lambda t: _sub(t, '<ssc:BaseUnit m="1" factor="1000"/>', '<ssc:BaseUnit m="1" factor="NaN"/>'),
    name="unit_factor_nan",
)
ssd_case(
    "units",
    "unit 'm': defined twice in ssd:Units",
    lambda t: _sub(
        t,
        '<ssc:Unit name="km">',
        '<ssc:Unit name="m"><ssc:BaseUnit m="1" factor="0.3048"/></ssc:Unit>\n    <ssc:Unit name="km">',
    ),
    name="unit_defined_twice",
)

# --- values --------------------------------------------------------------------------------

param_case(
    "values",
    "file 'resources/b.ssv', parameter 'gain': attribute value='NaN' is not a finite number",
    "b",
    {"gain": ("Real", "NaN")},
    name="parameter_nan",
)
param_case(
    "values",
    "file 'resources/b.ssv', parameter 'gain': attribute value='INF' is not a finite number",
    "b",
    {"gain": ("Real", "INF")},
    name="parameter_inf",
)
param_case(
    "values",
    "attribute value='-inf' is not a finite number",
    "a",
    {"bias": ("Real", "-inf")},
    name="parameter_minus_inf",
)
ssd_case(
    "values",
    "connection 'b.y -> c.u': ssc:LinearTransformation: attribute factor='nan' is not a finite number",
    lambda t: _sub(
        t,
        '<ssc:LinearTransformation factor="1.0" offset="0.0"/>',
        '<ssc:LinearTransformation factor="nan" offset="0.0"/>',
    ),
    name="transformation_factor_nan",
)
ssd_case(
    "values",
    "connection 'b.y -> c.u': ssc:LinearTransformation: attribute offset='1e400' is not a finite number",
    lambda t: _sub(
        t,
        '<ssc:LinearTransformation factor="1.0" offset="0.0"/>',
        '<ssc:LinearTransformation factor="1.0" offset="1e400"/>',
    ),
    name="transformation_offset_inf",
)
ssv_case(
    "values",
    "file 'resources/b.ssv', parameter 'gain': given twice in this parameter set",
    "b.ssv",
    _sub(
        BASE_SSV["b.ssv"],
        "  </ssv:Parameters>",
        '    <ssv:Parameter name="gain"><ssv:Real value="5.0"/></ssv:Parameter>\n  </ssv:Parameters>',
    ),
    name="duplicate_parameter",
)
param_case(
    "values",
    "component 'b', parameter 'gain': value 11.0 is outside the variable's range [0, 10]",
    "b",
    {"gain": ("Real", "11.0")},
    name="parameter_above_max",
)
param_case(
    "values",
    "component 'b', parameter 'count': value 0 is outside the variable's range [1, 100]",
    "b",
    {"count": ("Integer", "0")},
    name="parameter_below_min",
)
param_case(  # an input may be given a value (set in initialization mode), but of its own type
    "values",
    "component 'b', parameter 'u': value of type Boolean for a variable of type Real",
    "b",
    {"u": ("Boolean", "true")},
    name="input_value_of_wrong_type",
)
param_case(
    "values",
    "component 'b', parameter 'y': cannot be given a value: it is an output",
    "b",
    {"y": ("Real", "1.0")},
    name="parameter_is_output",
)
param_case(
    "values",
    "component 'b', parameter 'twice': cannot be given a value: it is a calculated parameter",
    "b",
    {"twice": ("Real", "1.0")},
    name="parameter_is_calculated",
)
param_case(
    "values",
    "component 'b', parameter 'one': cannot be given a value: it is a constant",
    "b",
    {"one": ("Real", "1.0")},
    name="parameter_is_constant",
)
param_case(
    "values",
    "component 'b', parameter 'nope': the FMU 'sentinel.fmu' has no such variable",
    "b",
    {"nope": ("Real", "1.0")},
    name="parameter_unknown",
)
param_case(
    "values",
    "component 'b', parameter 'gain': value of type String for a variable of type Real",
    "b",
    {"gain": ("String", "fast")},
    name="parameter_type_mismatch",
)
param_case(
    "values",
    "parameter 'count': value '1.5' is not an integer",
    "b",
    {"count": ("Integer", "1.5")},
    name="parameter_not_integer",
)
param_case(
    "values",
    "parameter 'flag': value 'yes' is not a boolean",
    "b",
    {"flag": ("Boolean", "yes")},
    name="parameter_not_boolean",
)
param_case(
    "values",
    "parameter 'count': value 1099511627776 is outside the range of an FMI 2.0 Integer",
    "b",
    {"count": ("Integer", str(2**40))},
    name="parameter_integer_overflow",
)
param_case(
    "values",
    "parameter 'count': ssv:Enumeration parameters are not supported",
    "b",
    {"count": ("Enumeration", "one")},
    name="parameter_enumeration",
)
ssv_case(
    "values",
    "file 'resources/c.ssv': ssv:ParameterSet has no name",
    "c.ssv",
    BASE_SSV["c.ssv"].replace(' name="base"', ""),
    name="parameter_set_without_name",
)


@case("values", "parameter set 'nope': not found; available: 'base'", args=("--parameter-set", "nope"))
def parameter_set_not_found(base, folder):
    return base.ssp


# --- variants listed in the auvcosim.variants annotation (complete parameter sets, applied by name)

_B_BINDING = '<ssd:ParameterBindings><ssd:ParameterBinding source="resources/b.ssv"/></ssd:ParameterBindings>'
VARIANTS_NS = "urn:auvcosim:ssp:variants"


def _variants_annotation(*sources: str, listing: bool = True) -> str:
    items = "".join(f'<auv:Variant source="{s}"/>' for s in sources)
    body = f'<auv:Variants xmlns:auv="{VARIANTS_NS}">{items}</auv:Variants>' if listing else ""
    return f'<ssd:Annotations><ssc:Annotation type="auvcosim.variants">{body}</ssc:Annotation></ssd:Annotations>'


def variant_case(category: str, expect: str, annotation: str, files: dict[str, str], *, name: str, args=()):
    """A case whose component b lists variants (``annotation``) with the files ``files`` (under resources/)."""

    def make(base: Base, folder: Path) -> Path:
        ssd = _sub(BASE_SSD, _B_BINDING, _B_BINDING + annotation)
        return write_zip(folder / f"{name}.ssp", base.entries(ssd=ssd, ssvs={**BASE_SSV, **files}))

    CASES.append(Case(name, category, expect, make, tuple(args)))


_FAST = {"gain": ("Real", "4.0"), "count": ("Integer", "3"), "flag": ("Boolean", "true")}
variant_case(
    "values",
    "component 'b', variant #1 ('resources/variants/fast/b.ssv'): file 'resources/variants/fast/b.ssv' not found",
    _variants_annotation("resources/variants/fast/b.ssv"),
    {},
    name="variant_file_missing",
)
variant_case(
    "values",
    "parameter set 'base': component 'b' lists it in annotation 'auvcosim.variants' ('resources/variants/base/b.ssv') "
    "but it is also a bound parameter set",
    _variants_annotation("resources/variants/base/b.ssv"),
    {"variants/base/b.ssv": ssv(_FAST, "base")},
    name="variant_named_like_the_bound_set",
)
variant_case(
    "values",
    f"component 'b': annotation 'auvcosim.variants' has no auv:Variants ({VARIANTS_NS})",
    _variants_annotation(listing=False),
    {},
    name="variant_annotation_without_listing",
)
variant_case(
    "values",
    "parameter set 'fast', component 'b', parameter 'gain': value 40.0 is outside the variable's range [0, 10]",
    _variants_annotation("resources/variants/fast/b.ssv"),
    {"variants/fast/b.ssv": ssv({**_FAST, "gain": ("Real", "40.0")}, "fast")},
    name="variant_value_out_of_range",
)
variant_case(
    "values",
    "parameter set 'fast', component 'b', parameter 'nope': the FMU 'sentinel.fmu' has no such variable",
    _variants_annotation("resources/variants/fast/b.ssv"),
    {"variants/fast/b.ssv": ssv({**_FAST, "nope": ("Real", "1.0")}, "fast")},
    name="variant_unknown_parameter",
    args=("--parameter-set", "fast"),
)
variant_case(
    "values",
    "parameter set 'slow': not found; available: 'base', 'fast'",
    _variants_annotation("resources/variants/fast/b.ssv"),
    {"variants/fast/b.ssv": ssv(_FAST, "fast")},
    name="variant_not_found_lists_the_listed_ones",
    args=("--parameter-set", "slow"),
)


# --- experiment ----------------------------------------------------------------------------


def _experiment(old: str, new: str) -> Callable[[str], str]:
    return lambda t: _sub(t, old, new)


_DE = '<ssd:DefaultExperiment startTime="0" stopTime="1">'
_STEP = 'baseStepSize="0.1"'
ssd_case(
    "experiment",
    "experiment: stop time 1 s is before the start time 2 s",
    _experiment(_DE, '<ssd:DefaultExperiment startTime="2" stopTime="1">'),
    name="start_after_stop",
)
ssd_case(
    "experiment",
    "experiment: stop time 1 s is before the start time 2 s",
    _experiment(_DE, '<ssd:DefaultExperiment startTime="2" stopTime="3">'),
    args=("--stop-time", "1"),
    name="stop_time_option_before_the_start",
)
ssd_case(
    "experiment",
    "experiment: stop time 1 s is before the start time 2 s",
    _experiment(_DE, '<ssd:DefaultExperiment startTime="2" stopTime="1">'),
    name="start_after_stop_in_folder",
    as_="folder",
)
ssd_case(
    "experiment",
    "experiment: stop time 1 s is before the start time 2 s",
    _experiment(_DE, '<ssd:DefaultExperiment startTime="2" stopTime="1">'),
    args=("--step", "0.05", "--algorithm", "jacobi"),
    name="start_after_stop_with_run_options",
)
ssd_case(
    "experiment",
    "osp:FixedStepAlgorithm: attribute baseStepSize='inf' is not a finite number",
    _experiment(_STEP, 'baseStepSize="inf"'),
    name="step_inf",
)
ssd_case(
    "experiment",
    "osp:FixedStepAlgorithm: baseStepSize=0 s must be positive",
    _experiment(_STEP, 'baseStepSize="0"'),
    name="step_zero",
)
ssd_case(
    "experiment",
    "osp:FixedStepAlgorithm: baseStepSize=-0.1 s must be positive",
    _experiment(_STEP, 'baseStepSize="-0.1"'),
    name="step_negative",
)
ssd_case(
    "experiment",
    "attribute baseStepSize='NaN' is not a finite number",
    _experiment(_STEP, 'baseStepSize="NaN"'),
    name="step_nan",
)
ssd_case(
    "experiment",
    "attribute baseStepSize='fast' is not a number",
    _experiment(_STEP, 'baseStepSize="fast"'),
    name="step_not_a_number",
)
ssd_case(
    "experiment",
    "experiment: the interval 0 .. 1.05 s is not an integer multiple of the step 0.1 s",
    _experiment(_DE, '<ssd:DefaultExperiment startTime="0" stopTime="1.05">'),
    name="step_not_dividing_horizon",
)
ssd_case(
    "experiment",
    "is 1e+301 macro steps, more than the limit of 100000000",
    _experiment(_DE, '<ssd:DefaultExperiment startTime="0" stopTime="1e300">'),
    name="step_count_over_limit_in_ssd",
)
ssd_case(
    "experiment",
    "is 5e+299 macro steps, more than the limit of 100000000",
    lambda t: t,
    args=("--step", "1e-300", "--stop-time", "0.5"),
    name="step_count_over_limit_cli_step",
)
ssd_case(
    "experiment",
    "0 .. 1e+300 s with a step of 0.1 s is 1e+301 macro steps",
    lambda t: t,
    args=("--stop-time", "1e300"),
    name="step_count_over_limit_cli_stop",
)
ssd_case(
    "experiment",
    "is 10 macro steps, more than the limit of 5 (use a larger step or a shorter run, or raise the limit with the "
    "environment variable AUVCOSIM_MAX_STEPS)",
    lambda t: t,
    env={"AUVCOSIM_MAX_STEPS": "5"},
    name="step_count_over_env_limit",
)
ssd_case(
    "experiment",
    "component 'c': step size hint 0.25 s is not an integer multiple of the base step 0.1 s",
    _experiment('value="0.2"', 'value="0.25"'),
    name="step_hint_not_multiple",
)
ssd_case(
    "experiment",
    "component 'c': osp:StepSizeHint value=-0.2 s must be positive",
    _experiment('value="0.2"', 'value="-0.2"'),
    name="step_hint_negative",
)
ssd_case(
    "experiment",
    "experiment: no stop time",
    _experiment(_DE, '<ssd:DefaultExperiment startTime="0">'),
    name="no_stop_time",
)
ssd_case(
    "experiment",
    "experiment: no base step",
    lambda t: re.sub(
        r"<ssd:DefaultExperiment (.*?)>.*?</ssd:DefaultExperiment>", r"<ssd:DefaultExperiment \1/>", t, flags=re.S
    ),
    name="no_base_step",
)
ssd_case(
    "experiment",
    "ssd:DefaultExperiment: attribute stopTime='INF' is not a finite number",
    _experiment(_DE, '<ssd:DefaultExperiment startTime="0" stopTime="INF">'),
    name="stop_time_inf",
)
ssd_case(
    "experiment",
    "ssd:DefaultExperiment: attribute startTime='nan' is not a finite number",
    _experiment(_DE, '<ssd:DefaultExperiment startTime="nan" stopTime="1">'),
    name="start_time_nan",
)
ssd_case(
    "experiment",
    "is below the resolution of time near 1e+17 s (16 s)",
    lambda t: _sub(t, _DE, '<ssd:DefaultExperiment startTime="1e17" stopTime="100000000000001600">').replace(
        'value="0.2"', 'value="2"'
    ),
    args=("--step", "1"),
    name="step_below_time_resolution",
)
ssd_case(
    "experiment",
    "experiment: output interval 0.25 s is not a multiple of the step 0.1 s",
    lambda t: t,
    args=("--output-interval", "0.25"),
    name="output_interval_not_multiple",
)

# --- FMU files -----------------------------------------------------------------------------

ssd_case(
    "fmu",
    "component 'c': file 'resources/missing.fmu' not found",
    lambda t: _sub(
        t,
        'name="c" type="application/x-fmu-sharedlibrary" source="resources/sentinel.fmu"',
        'name="c" source="resources/missing.fmu"',
    ),
    name="fmu_missing",
)
fmu_case(
    "fmu",
    "component 'c': FMU 'resources/bad.fmu' is not a zip archive",
    lambda b, f: b"not an FMU at all",
    name="fmu_not_a_zip",
)
fmu_case("fmu", "component 'c': FMU 'resources/bad.fmu' is empty", lambda b, f: b"", name="fmu_empty")
md_case(
    "fmu",
    "component 'c': FMU 'resources/bad.fmu': modelDescription.xml (FMI 1.0) has no modelIdentifier attribute",
    lambda t: _sub(t, 'fmiVersion="2.0"', 'fmiVersion="1.0"'),
    name="fmu_fmi_1_0",
)
md_case(
    "fmu",
    "component 'c': FMU 'resources/bad.fmu': modelDescription.xml (FMI 3.0) has no instantiationToken attribute",
    lambda t: re.sub(
        r"<ModelVariables>.*</ModelVariables>",
        '<ModelVariables><Float64 name="y" valueReference="1" causality="output"/></ModelVariables>',
        _sub(t, 'fmiVersion="2.0"', 'fmiVersion="3.0"'),
        flags=re.S,
    ),
    name="fmu_fmi_3_0",
)
md_case(
    "fmu",
    "component 'c': FMU 'resources/bad.fmu' is a Model Exchange FMU only; this master runs Co-Simulation FMUs",
    lambda t: t.replace("<CoSimulation ", "<ModelExchange "),
    name="fmu_model_exchange_only",
)
md_case(
    "fmu",
    "modelIdentifier '../../../tmp/evil' is not a valid C identifier",
    lambda t: _sub(t, 'modelIdentifier="MfxSentinel"', 'modelIdentifier="../../../tmp/evil"'),
    name="fmu_model_identifier_escapes",
)
md_case(
    "fmu", "modelDescription.xml: is not well-formed XML", lambda t: t[: len(t) // 2], name="fmu_md_not_well_formed"
)
md_case(
    "fmu",
    "modelDescription.xml: has a DOCTYPE declaration",
    lambda t: t.replace("?>", '?>\n<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>', 1),
    name="fmu_md_doctype",
)
md_case(
    "fmu",
    "modelDescription.xml has root element 'fmuDescription', not fmiModelDescription",
    lambda t: t.replace("fmiModelDescription", "fmuDescription"),
    name="fmu_md_wrong_root",
)
md_case(
    "fmu",
    "variable name 'gain' is declared twice",
    lambda t: _sub(t, 'name="bias"', 'name="gain"'),
    name="fmu_duplicate_variable",
)
md_case(
    "fmu",
    "component 'c': FMU 'resources/bad.fmu': modelDescription.xml has no guid",
    lambda t: re.sub(r' guid="[^"]*"', "", t),
    name="fmu_without_guid",
)


@case("fmu", "component 'b': FMU 'sentinel.fmu' can be instantiated only once per process but is used by a, b, c")
def fmu_only_once_per_process(base, folder):
    once = rewrite_fmu(
        base.fmu,
        folder / "once.fmu",
        {
            "modelDescription.xml": lambda d: _sub(
                d.decode(), 'canBeInstantiatedOnlyOncePerProcess="false"', 'canBeInstantiatedOnlyOncePerProcess="true"'
            ).encode()
        },
    )
    return write_zip(folder / "once.ssp", base.entries(fmus={"sentinel.fmu": once.read_bytes()}))


fmu_case(
    "fmu",
    "component 'c': FMU 'resources/bad.fmu' has no binary for platform linux64",
    lambda b, f: rewrite_fmu(b.fmu, f / "bad.fmu", {"binaries/linux64/MfxSentinel.so": lambda d: None}).read_bytes(),
    name="fmu_no_binary_for_platform",
)
fmu_case(
    "fmu",
    "binary 'binaries/linux64/MfxSentinel.so' is not a 64-bit ELF shared library",
    lambda b, f: rewrite_fmu(
        b.fmu, f / "bad.fmu", {"binaries/linux64/MfxSentinel.so": lambda d: b"MZ this is a DLL"}
    ).read_bytes(),
    name="fmu_binary_not_elf",
)
fmu_case(
    "fmu",
    "component 'c': FMU 'resources/bad.fmu' has no modelDescription.xml at its root; it is not an FMU",
    lambda b, f: rewrite_fmu(b.fmu, f / "bad.fmu", {"modelDescription.xml": lambda d: None}).read_bytes(),
    name="fmu_without_model_description",
)
fmu_case(
    "fmu",
    "component 'c': FMU 'resources/bad.fmu' is an SSP archive (it has SystemStructure.ssd), not an FMU",
    lambda b, f: b.ssp.read_bytes(),
    name="fmu_is_an_ssp",
)
fmu_case(
    "fmu",
    "FMU 'resources/bad.fmu': entry '../../evil.so' contains '..'",
    lambda b, f: rewrite_fmu(b.fmu, f / "bad.fmu", {}, extra=[("../../evil.so", b"x")]).read_bytes(),
    name="fmu_zip_slip",
)


@case("fmu", "component 'c': source 'resources/dir.fmu' is a folder, not a file")
def fmu_is_a_folder(base, folder):
    target = folder / "dirfmu"
    (target / "resources" / "dir.fmu").mkdir(parents=True)
    ssd = _sub(
        BASE_SSD,
        'name="c" type="application/x-fmu-sharedlibrary" source="resources/sentinel.fmu"',
        'name="c" source="resources/dir.fmu"',
    )
    (target / SSD_NAME).write_text(ssd)
    for n, t in BASE_SSV.items():
        (target / "resources" / n).write_text(t)
    (target / "resources" / "sentinel.fmu").write_bytes(base.fmu.read_bytes())
    return target


# a few cases given as an SSD folder or a bare .ssd instead of an .ssp (the same checks apply)
ssd_case(
    "structure",
    "connection 'a.y -> ghost.u': unknown component 'ghost'",
    _add_connection('<ssd:Connection startElement="a" startConnector="y" endElement="ghost" endConnector="u"/>'),
    name="unknown_component_in_folder",
    as_="folder",
)
ssd_case(
    "experiment",
    "experiment: stop time 1 s is before the start time 2 s",
    _experiment(_DE, '<ssd:DefaultExperiment startTime="2" stopTime="1">'),
    name="start_after_stop_in_bare_ssd",
    as_=".ssd",
)
ssd_case(
    "structure",
    "algebraic loop",
    lambda t: _add_connection('<ssd:Connection startElement="b" startConnector="y" endElement="a" endConnector="u"/>')(
        _sub(
            t,
            _A_N,
            _A_N + _A_U,
        )
    ),
    name="algebraic_loop_in_bare_ssd",
    as_=".ssd",
    args=("--strict",),
)
ssd_case(
    "experiment",
    "osp:FixedStepAlgorithm: attribute baseStepSize='inf' is not a finite number",
    _experiment(_STEP, 'baseStepSize="inf"'),
    name="step_inf_in_bare_ssd",
    as_=".ssd",
)

CATEGORIES = ("archive", "xml", "structure", "types", "units", "values", "experiment", "fmu")
assert len({c.name for c in CASES}) == len(CASES), "case names must be unique"
assert all(c.category in CATEGORIES for c in CASES)


# ----------------------------------------------------------------------------- the driver


def drive(jobs: list[dict]) -> list[dict]:
    """Type each job's command line through :func:`auvcosim.cli.main` in this process.

    Parameters
    ----------
    jobs : list of dict
        ``{"argv": [...], "cwd": str, "env": {name: value or None (unset)}}``; ``TMPDIR`` in
        ``env`` is honoured (``tempfile``'s cached folder is reset for each job).

    Returns
    -------
    list of dict
        ``{"status": int or None, "stdout": str, "stderr": str, "traceback": str or None}``.
    """
    from auvcosim.cli import main

    results = []
    for job in jobs:
        saved = {k: os.environ.get(k) for k in job["env"]}
        for k, v in job["env"].items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        here = os.getcwd()
        os.chdir(job["cwd"])
        tempfile.tempdir = None
        out, err, tb, status = io.StringIO(), io.StringIO(), None, None
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                status = main(job["argv"])
        except SystemExit as exc:  # argparse
            status = exc.code if isinstance(exc.code, int) else 2
        except BaseException:  # noqa: BLE001 - what the user would see as a traceback
            tb = traceback.format_exc()
        finally:
            os.chdir(here)
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
            tempfile.tempdir = None
        results.append({"status": status, "stdout": out.getvalue(), "stderr": err.getvalue(), "traceback": tb})
    return results


if __name__ == "__main__":
    found = drive(json.load(sys.stdin))
    sys.stdout.write(json.dumps(found))
    sys.stdout.flush()
    os._exit(0)  # pythonfmu's exit handler may abort a process that loaded its FMUs (see auvcosim.cli.entry)
