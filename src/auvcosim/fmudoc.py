"""documentation/index.html of an FMU (FMI 2.0 and 3.0), written at build time.

The page has the FMU's title and description, the equations and notes of its readme (by the
paper's equation numbers) rendered as HTML (headings, paragraphs, lists, tables, preformatted
equation blocks), the variables table and the units, both read from the final modelDescription.xml
(so the page shows exactly what the FMU declares). Everything is escaped; no repository path is
shown (a path in the readme becomes the module or FMU it names) and the readme's generated
variable table is left out (the page has its own, from the model description).
"""

import html
import re
import xml.etree.ElementTree as ET

COLUMNS = ("name", "causality", "variability", "type", "unit", "start", "min", "max", "description")
_STYLE = (
    "body{font-family:sans-serif;max-width:62em;margin:1em auto;padding:0 1em}"
    "td,th{border:1px solid #ccc;padding:2px 6px;vertical-align:top}table{border-collapse:collapse}"
    "pre{background:#f6f6f6;padding:8px;overflow-x:auto}"
)
_GENERATED = re.compile(r"<!--\s*(?:fmi3-)?variables:begin.*?<!--\s*(?:fmi3-)?variables:end\s*-->", re.S)
_COMMENT = re.compile(r"<!--.*?-->", re.S)


def _no_paths(text):
    """``text`` with repository paths replaced by what they name."""
    text = re.sub(r"\bbuild/fmus3/?", "the FMI 3.0 folder of the build output", text)
    text = re.sub(r"\bbuild/fmus/?", "the FMI 2.0 folder of the build output", text)
    text = re.sub(
        r"src/auvcosim/([\w/]+?)(?:/__init__)?\.py", lambda m: "auvcosim." + m.group(1).replace("/", "."), text
    )
    text = re.sub(r"src/auvcosim/([\w/]+)/?", lambda m: "auvcosim." + m.group(1).strip("/").replace("/", "."), text)
    text = re.sub(
        r"fmus(3?)/\w+/(\w+)\.py", lambda m: f"the FMI {'3.0' if m.group(1) else '2.0'} FMU {m.group(2)}", text
    )
    text = re.sub(r"fmus3?/\*?\w*/?readme\.md", "the FMU documentation", text)
    text = re.sub(r"docs/([\w-]+)\.md", r"the auvcosim documentation (\1)", text)
    text = re.sub(r"tests/[\w/.-]+", "the auvcosim test suite", text)
    text = re.sub(r"\b(?:fmus3?|ssp3?|benchmarks|campaigns)/[\w/.*-]*", "the auvcosim sources", text)
    return text


def _inline(text):
    """Escaped ``text`` with `code`, **bold** and [links](url) as HTML."""
    out = []
    for i, part in enumerate(re.split(r"`([^`]*)`", text)):
        if i % 2:
            out.append("<code>" + html.escape(part) + "</code>")
            continue
        part = html.escape(part)
        part = re.sub(r"\*\*(.+?)\*\*", r"<strong>\1</strong>", part)
        part = re.sub(r"\[([^\]]+)\]\((https?://[^)\s]+)\)", lambda m: f'<a href="{m.group(2)}">{m.group(1)}</a>', part)
        part = re.sub(r"\[([^\]]+)\]\(([^)]*)\)", r"\1", part)  # a link into the repository: its text only
        out.append(part)
    return "".join(out)


def _cells(line):
    return [c.strip() for c in line.strip().strip("|").split("|")]


def readme_html(text, skip_title=True):
    """The readme's markdown as HTML (the subset the FMU readmes use)."""
    text = _no_paths(_COMMENT.sub("", _GENERATED.sub("", text)))
    lines = text.splitlines()
    out = []
    i = 0
    para = []

    def flush():
        if para:
            out.append("<p>" + _inline(" ".join(para)) + "</p>")
            para.clear()

    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        if not stripped:
            flush()
            i += 1
        elif stripped.startswith("```"):
            flush()
            block = []
            i += 1
            while i < len(lines) and not lines[i].strip().startswith("```"):
                block.append(lines[i])
                i += 1
            out.append("<pre>" + html.escape("\n".join(block)) + "</pre>")
            i += 1
        elif line.startswith("    ") and not para:
            block = []
            while i < len(lines) and (lines[i].startswith("    ") or not lines[i].strip()):
                block.append(lines[i][4:])
                i += 1
            while block and not block[-1].strip():
                block.pop()
            out.append("<pre>" + html.escape("\n".join(block)) + "</pre>")
        elif stripped.startswith("#"):
            flush()
            level = len(stripped) - len(stripped.lstrip("#"))
            title = stripped[level:].strip()
            if not (skip_title and level == 1 and not out):
                out.append(f"<h{min(level + 1, 6)}>{_inline(title)}</h{min(level + 1, 6)}>")
            i += 1
        elif stripped.startswith("|"):
            flush()
            rows = []
            while i < len(lines) and lines[i].strip().startswith("|"):
                rows.append(_cells(lines[i]))
                i += 1
            body = [r for r in rows[1:] if not all(re.fullmatch(r":?-+:?", c) for c in r)]
            cells = ["<tr>" + "".join(f"<th>{_inline(c)}</th>" for c in rows[0]) + "</tr>"]
            cells += ["<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r) + "</tr>" for r in body]
            out.append("<table>\n" + "\n".join(cells) + "\n</table>")
        elif re.match(r"[-*] ", stripped) or re.match(r"\d+\. ", stripped):
            flush()
            ordered = bool(re.match(r"\d+\. ", stripped))
            items = []
            while i < len(lines) and lines[i].strip():
                s = lines[i].strip()
                m = re.match(r"(?:[-*]|\d+\.) (.*)", s)
                if m and not lines[i].startswith("      "):
                    items.append([m.group(1)])
                elif items:
                    items[-1].append(s)
                i += 1
            tag = "ol" if ordered else "ul"
            out.append(f"<{tag}>" + "".join("<li>" + _inline(" ".join(it)) + "</li>" for it in items) + f"</{tag}>")
        else:
            para.append(stripped)
            i += 1
    flush()
    return "\n".join(out)


def variables(md_bytes):
    """Rows (one tuple per variable, in :data:`COLUMNS` order, '' where absent) of a model description."""
    root = ET.fromstring(md_bytes)
    rows = []
    fmi2 = root.get("fmiVersion") == "2.0"
    for el in root.find("ModelVariables"):
        if fmi2:
            typed = el[0]
            typ, attrs = typed.tag, typed.attrib
        else:
            typ, attrs = el.tag, el.attrib
            dims = [d.get("start") for d in el.findall("Dimension")]
            if dims:
                typ += "[" + ",".join(dims) + "]"
        rows.append(
            (
                el.get("name"),
                el.get("causality", "local"),
                el.get("variability", "continuous" if typ.startswith(("Real", "Float")) else "discrete"),
                typ,
                attrs.get("unit", ""),
                attrs.get("start", ""),
                attrs.get("min", ""),
                attrs.get("max", ""),
                el.get("description", ""),
            )
        )
    return rows


def units(md_bytes):
    """(name, SI base units, display units) of every unit the model description defines."""
    root = ET.fromstring(md_bytes)
    out = []
    for u in root.findall("UnitDefinitions/Unit"):
        base = u.find("BaseUnit")
        exps = " ".join(f"{k}^{v}" if v != "1" else k for k, v in (base.attrib if base is not None else {}).items())
        shown = ", ".join(
            f"{d.get('name')} = {d.get('factor', '1')} x {u.get('name')}"
            + (f" + {d.get('offset')}" if d.get("offset", "0.0") not in ("0", "0.0") else "")
            for d in u.findall("DisplayUnit")
        )
        out.append((u.get("name"), exps or "(dimensionless)", shown))
    return out


def index_html(name, fmi_version, description, readme_text, md_bytes):
    """documentation/index.html (UTF-8 bytes)."""
    e = html.escape
    head = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{e(name)} (FMI {e(fmi_version)} Co-Simulation FMU)</title>",
        f"<style>{_STYLE}</style></head><body>",
        f"<h1>{e(name)}</h1>",
        f"<p>FMI {e(fmi_version)} Co-Simulation FMU. {e(description)}</p>",
        "<h2>Model and equations</h2>",
        "<p>Equation numbers are those of the paper <em>Adaptive sliding-mode attitude control for autonomous "
        "underwater vehicles with input nonlinearities</em> (Ocean Engineering, 2016).</p>",
        readme_html(readme_text),
        "<h2>Variables</h2>",
        '<table id="variables">',
        "<tr>" + "".join(f"<th>{c}</th>" for c in COLUMNS) + "</tr>",
    ]
    for row in variables(md_bytes):
        head.append("<tr>" + "".join(f"<td>{e(c)}</td>" for c in row) + "</tr>")
    head += [
        "</table>",
        "<h2>Units</h2>",
        '<table id="units"><tr><th>unit</th><th>SI base units</th><th>display units</th></tr>',
    ]
    for row in units(md_bytes):
        head.append("<tr>" + "".join(f"<td>{e(c)}</td>" for c in row) + "</tr>")
    head += ["</table>", "</body></html>", ""]
    return "\n".join(head).encode("utf-8")
