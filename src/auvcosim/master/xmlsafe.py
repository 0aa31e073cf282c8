"""Parse XML from untrusted archives without entity expansion or network access.

SSP archives and FMUs come from elsewhere; their XML must not be able to read
local files (external entities), reach the network, or blow up memory (entity
expansion). The SSP and FMI schemas need no DTD at all, so any document type
declaration is refused outright, even before parsing (the text ``<!DOCTYPE``
or ``<!ENTITY`` anywhere in the file, comments included, is enough).
"""

from __future__ import annotations

from pathlib import Path

from lxml import etree

__all__ = ["parse_xml"]

_REFUSED = (
    "has a DOCTYPE declaration; DTDs and entity declarations are refused "
    "(SSP and FMI need none, and they can read local files or expand without bound)"
)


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
        Problems are appended here (syntax errors, DOCTYPE or entity
        declarations, unreadable file).

    Returns
    -------
    lxml.etree._Element or None
        The root element, or None if the file was refused.
    """
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        problems.append(f"{label}: cannot be read ({exc.strerror or exc})")
        return None
    if b"<!DOCTYPE" in data or b"<!ENTITY" in data:
        problems.append(f"{label}: {_REFUSED}")
        return None
    try:
        root = etree.fromstring(data, _parser())
    except etree.XMLSyntaxError as exc:
        problems.append(f"{label}: is not well-formed XML ({exc})")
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
