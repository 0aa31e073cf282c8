"""The master's modules: every one imports, and the imports among them form no cycle.

The graph is read from the sources with :mod:`ast` (every ``import`` statement, also those inside
functions or under ``if TYPE_CHECKING``), so a cycle is found even where Python would tolerate it
at run time.
"""

import ast
import importlib
import pkgutil
import sys
from pathlib import Path

import pytest

import auvcosim.master

PACKAGE = "auvcosim.master"
FOLDER = Path(auvcosim.master.__file__).resolve().parent
MODULES = sorted(m.name for m in pkgutil.iter_modules([str(FOLDER)]))


def imports_of(name: str) -> set[str]:
    """The modules of the package that module ``name`` imports (the package itself excluded)."""
    path = FOLDER / ("__init__.py" if name == "__init__" else f"{name}.py")
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level == 1:
                base = node.module
            elif node.level == 0 and node.module and node.module.startswith(PACKAGE + "."):
                base = node.module[len(PACKAGE) + 1 :]
            elif node.level == 0 and node.module == PACKAGE:
                base = None
            else:
                continue  # another package (or a parent: auvcosim.*)
            if base is None:  # from . import a, b
                found |= {a.name for a in node.names if a.name in MODULES}
            else:
                found.add(base.split(".")[0])
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith(PACKAGE + "."):
                    found.add(a.name[len(PACKAGE) + 1 :].split(".")[0])
    found.discard(name)
    return found & set(MODULES)


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of nodes (first == last), or None."""
    state: dict[str, int] = {}  # 1: on the path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt) :] + [nxt]
            if nxt not in state:
                cycle = visit(nxt)
                if cycle:
                    return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


def test_the_package_has_the_modules_of_its_layout():
    # a module per responsibility (docs/master.md, "Where things are")
    for name in ("fmi1", "fmi2", "fmi3", "instance", "pool", "phases", "loops", "signals", "watchdog", "capture"):
        assert name in MODULES


@pytest.mark.parametrize("name", MODULES)
def test_every_module_imports(name):
    module = importlib.import_module(f"{PACKAGE}.{name}")
    assert module.__doc__ and module.__doc__.strip(), f"{name} has no module docstring"


def test_the_imports_among_the_modules_form_no_cycle():
    graph = {name: imports_of(name) for name in MODULES}
    assert graph["simulator"] >= {"engine", "pool"}  # the reader sees real edges
    assert "simulator" not in graph["engine"]
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph) or [])


def test_the_cycle_finder_finds_cycles():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": set()}) is None
    assert find_cycle({"a": {"a"}}) == ["a", "a"]


def test_the_relative_import_reader_sees_every_form(tmp_path, monkeypatch):
    (tmp_path / "x.py").write_text(
        "from . import y, z\nfrom .w import q\nimport auvcosim.master.v\nfrom auvcosim.master.u import t\n"
        "def f():\n    from .s import r\n"
    )
    for n in "yzwvus":
        (tmp_path / f"{n}.py").write_text("")
    monkeypatch.setattr(sys.modules[__name__], "FOLDER", tmp_path)
    monkeypatch.setattr(sys.modules[__name__], "MODULES", sorted("xyzwvus"))
    assert imports_of("x") == set("yzwvus")


def test_public_api_is_unchanged():
    from auvcosim import master

    for name in (
        "CsvRecorder",
        "EnvelopeRecorder",
        "InvalidSystemError",
        "MemoryRecorder",
        "Metrics",
        "Observer",
        "Result",
        "RunInfo",
        "RunOutcome",
        "SimulationError",
        "SimulationTimeout",
        "Simulator",
        "System",
        "Terminated",
        "load_system",
        "simulate",
    ):
        assert name in master.__all__ and hasattr(master, name)
    assert issubclass(master.Terminated, KeyboardInterrupt)
    from auvcosim.master.engine import CALL_CONVENTIONS, CHUNK_ROWS, EXIT_TIMEOUT, LOG_LIMIT, run_plan

    assert (CALL_CONVENTIONS, CHUNK_ROWS, EXIT_TIMEOUT, LOG_LIMIT) == (("auto", "release", "hold"), 4096, 124, 1000)
    assert callable(run_plan)
