"""Print a pip constraints file holding every declared dependency at its floor (``name==floor``).

    python .ci/floors.py > floors.txt && pip install -e ".[test]" -c floors.txt

Reads pyproject.toml (needs CPython 3.11+ for tomllib). Every requirement must declare a floor
(``>=`` or ``==``); one without is an error, so a dependency cannot be added without one.
"""

import re
import sys
from pathlib import Path

import tomllib

REQ = re.compile(r"^\s*([A-Za-z0-9_.-]+)(\[[^\]]*\])?\s*([^;]*?)\s*(;.*)?$")


def floors(pyproject: Path) -> list[str]:
    project = tomllib.loads(pyproject.read_text("utf-8"))["project"]
    reqs = list(project["dependencies"])
    for extra, items in project.get("optional-dependencies", {}).items():
        if extra != "lint":  # the linters are pinned and installed on their own
            reqs += items
    out, problems = [], []
    for req in reqs:
        m = REQ.match(req)
        if not m:
            problems.append(f"cannot read requirement {req!r}")
            continue
        name, _, spec, marker = m.groups()
        if name == project["name"]:
            continue  # a self-reference to other extras
        low = re.search(r"(?:>=|==)\s*([^,\s]+)", spec)
        if not low:
            problems.append(f"{req!r} declares no floor (>= or ==)")
            continue
        out.append(f"{name}=={low.group(1)}{marker or ''}")
    if problems:
        sys.exit("floors.py: " + "; ".join(problems))
    return out


if __name__ == "__main__":
    print("\n".join(floors(Path(__file__).resolve().parents[1] / "pyproject.toml")))
