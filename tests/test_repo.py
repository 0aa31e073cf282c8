"""The repository stands alone: no reference to files outside it."""

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# file references that point outside the repository (the paper notes of a team's shared folder, which
# a clone does not have)
OUTSIDE = re.compile(r"\bNOTES(\.md)?\b|\.\./shared|shared/(paper|INTEROP|STYLE)|/work/|/root/|INTEROP\.md|STYLE\.md")


def _tracked_text_files():
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    for name in out.splitlines():
        path = ROOT / name
        if path.suffix in {".png", ".fmu", ".ssp", ".zip"} or not path.is_file():
            continue
        try:
            yield name, path.read_text("utf-8")
        except UnicodeDecodeError:
            continue


def test_no_reference_outside_the_repository():
    hits = []
    for name, text in _tracked_text_files():
        if name == "tests/test_repo.py":
            continue
        for lineno, line in enumerate(text.splitlines(), 1):
            if OUTSIDE.search(line):
                hits.append(f"{name}:{lineno}: {line.strip()[:100]}")
    assert not hits, "references outside the repository:\n" + "\n".join(hits)


def test_paper_notes_sections_cited_exist():
    notes = (ROOT / "docs" / "paper-notes.md").read_text("utf-8")
    present = set(re.findall(r"^## §(\d+)", notes, re.M))
    cited = set()
    for _, text in _tracked_text_files():
        cited.update(re.findall(r"paper[- ]notes(?:\.md)? §(\d+)", text))
        cited.update(re.findall(r"paper[- ]notes(?:\.md)? §\d+ and §(\d+)", text))
    assert cited, "nothing cites docs/paper-notes.md"
    assert cited <= present, f"cited sections missing from docs/paper-notes.md: {sorted(cited - present)}"


# words that speak of how the project was made rather than to its users: issue numbers (links to other
# projects' issues are fine), work phases, briefs, sessions
PROCESS = re.compile(
    r"\bissues? ?#?\d|\(issue\b|\b[Pp]hase \d+ (done|gave)|(checked|done) in phase \d|\(phase \d\)"
    r"|\bthe brief\b|\b(this|earlier|previous|cut-off|last) session\b"
)


def test_no_process_words_in_the_repository():
    hits = []
    for name, text in _tracked_text_files():
        if name == "tests/test_repo.py":
            continue
        for lineno, line in enumerate(text.splitlines(), 1):
            if PROCESS.search(line):
                hits.append(f"{name}:{lineno}: {line.strip()[:100]}")
    assert not hits, "words a user cannot follow:\n" + "\n".join(hits)
