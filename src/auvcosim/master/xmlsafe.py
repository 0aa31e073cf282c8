"""Parse XML from untrusted archives without entity expansion or network access; check it against a schema.

SSP archives and FMUs come from elsewhere; their XML must not be able to read
local files (external entities), reach the network, or blow up memory (entity
expansion). The SSP and FMI schemas need no DTD at all, so any document type
declaration is refused outright, even before parsing (the text ``<!DOCTYPE``
or ``<!ENTITY`` anywhere in the file, comments included, is enough). Files
larger than :data:`MAX_XML_BYTES` are refused before they are read.

:func:`schema_problems` checks a parsed document against one of the SSP 1.0
XML schemas that fmpy ships, one problem (one line) per schema error.
"""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path

from lxml import etree

__all__ = ["parse_xml", "schema_problems", "MAX_XML_BYTES", "one_line"]

MAX_XML_BYTES = 64 * 1024**2
"""Largest XML file read [bytes] (assumed: SSD, SSV and modelDescription files of real systems are
below 10 MB, ours below 25 kB; lxml also caps single text nodes at 10 MB without huge_tree)."""

SCHEMA_ERRORS_SHOWN = 10  # assumed: more schema errors of one file are summarized in one line

_REFUSED = (
    "has a DOCTYPE declaration; DTDs and entity declarations are refused "
    "(SSP and FMI need none, and they can read local files or expand without bound)"
)


def one_line(text: object) -> str:
    """``text`` with every run of whitespace (newlines included) replaced by one space."""
    return " ".join(str(text).split())


def _parser() -> etree.XMLParser:
    return etree.XMLParser(
        resolve_entities=False,
        no_network=True,
        load_dtd=False,
        dtd_validation=False,
        huge_tree=False,
        remove_comments=True,
        remove_pis=True,
    )


def parse_xml(path: Path, label: str, problems: list[str]) -> etree._Element | None:
    """Parse one XML file safely.

    Parameters
    ----------
    path : Path
        The file to read.
    label : str
        How problems name the file, e.g. ``"file 'SystemStructure.ssd'"``.
    problems : list of str
        Problems are appended here (one at most: syntax error, DOCTYPE or
        entity declaration, unreadable or too large file).

    Returns
    -------
    lxml.etree._Element or None
        The root element, or None if the file was refused.
    """
    try:
        size = os.path.getsize(path)
        if size > MAX_XML_BYTES:
            problems.append(f"{label}: is {size} bytes, more than the {MAX_XML_BYTES} bytes an XML file may have")
            return None
        data = Path(path).read_bytes()
    except OSError as exc:
        problems.append(f"{label}: cannot be read ({exc.strerror or exc})")
        return None
    if not data.strip():
        problems.append(f"{label}: is empty")
        return None
    if b"<!DOCTYPE" in data or b"<!ENTITY" in data:
        problems.append(f"{label}: {_REFUSED}")
        return None
    try:
        root = etree.fromstring(data, _parser())
    except etree.XMLSyntaxError as exc:
        problems.append(f"{label}: is not well-formed XML ({one_line(exc)})")
        return None
    if root is None:
        problems.append(f"{label}: is not well-formed XML (no root element)")
        return None
    docinfo = root.getroottree().docinfo
    if docinfo.doctype or docinfo.internalDTD is not None or docinfo.externalDTD is not None:
        problems.append(f"{label}: {_REFUSED}")
        return None
    for node in root.iter():
        if isinstance(node, etree._Entity):
            problems.append(f"{label}: contains an entity reference '{node.text}', which is refused")
            return None
    return root


@cache
def _schema(name: str) -> etree.XMLSchema:
    """An SSP 1.0 schema from fmpy's package (read once; imports resolved beside it, never from the network)."""
    import fmpy.ssp

    folder = Path(fmpy.ssp.__file__).parent / "schema"
    parser = etree.XMLParser(no_network=True, resolve_entities=False)
    return etree.XMLSchema(etree.parse(str(folder / name), parser))


def schema_problems(root: etree._Element, schema: str, label: str) -> list[str]:
    """Check a parsed document against an SSP 1.0 schema.

    Parameters
    ----------
    root : lxml.etree._Element
    schema : str
        File name in fmpy's SSP schema folder, e.g. ``"SystemStructureDescription.xsd"``
        or ``"SystemStructureParameterValues.xsd"``.
    label : str
        How problems name the file.

    Returns
    -------
    list of str
        One line per schema error (``label, line N: SSP 1.0 schema: message``); after
        :data:`SCHEMA_ERRORS_SHOWN` of them, one line counting the rest.
    """
    validator = _schema(schema)
    if validator.validate(root):
        return []
    errors = list(validator.error_log)
    lines = [f"{label}, line {e.line}: SSP 1.0 schema: {one_line(e.message)}" for e in errors[:SCHEMA_ERRORS_SHOWN]]
    if len(errors) > SCHEMA_ERRORS_SHOWN:
        lines.append(f"{label}: {len(errors) - SCHEMA_ERRORS_SHOWN} more SSP 1.0 schema errors")
    return lines
