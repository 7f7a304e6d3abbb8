"""No tracker talk where readers look: README, docs/, the chapters and the docstrings.

Readers of the README, the book (docs/), the notebooks (their markdown and their stored
outputs) and ``help()`` on the package never see the project's tracker, so none of that text
may cite an issue by number ("issue 10", "#20"), speak of "the issue" or "the review", or
state the code's own policy ("a module over 500 lines").
"""

from __future__ import annotations

import ast
import json
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent

TRACKER_TALK = re.compile("|".join((
    r"\bissues?\s*#?\d+",                       # issue 10, issues 3 and 4, issue #12
    r"(?<![\w&/])#\d+\b(?![\w.])",              # #20 (a tracker reference)
    r"\b(?:the|this|that|our)\s+issue(?:'s)?\b",
    r"\b(?:the|this|a|code|second|after)\s+review\b",
    r"\breview(?:er|ers|ed by)\b",
    r"\bpull\s+request\b",
    r"\b(?:bug\s+)?tracker's\s+(?:issue|ticket)s?\b",
    r"\btickets?\s*#?\d+",
    r"\b\d{3,}\s+lines\b",                      # code-policy sentences: "a module over 500 lines"
)), re.IGNORECASE)


def _tracked(*patterns: str) -> list[Path]:
    out = subprocess.run(["git", "ls-files", *patterns], cwd=ROOT, capture_output=True, text=True)
    if out.returncode != 0:
        pytest.skip("not a git checkout: the tracked files cannot be listed")
    return [ROOT / line for line in out.stdout.splitlines() if (ROOT / line).is_file()]


def _texts():
    """(where, text) for every piece of reader-facing text."""
    yield "README.md", (ROOT / "README.md").read_text(encoding="utf-8")
    for path in _tracked("docs"):
        if path.suffix in {".md", ".py", ".rst", ".txt", ".svg"}:
            yield path.relative_to(ROOT).as_posix(), path.read_text(encoding="utf-8")
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")) + [ROOT / "notebooks" / "README.md"]:
        where = path.relative_to(ROOT).as_posix()
        if path.suffix == ".md":
            yield where, path.read_text(encoding="utf-8")
            continue
        nb = json.loads(path.read_text(encoding="utf-8"))
        for k, cell in enumerate(nb["cells"]):
            if cell["cell_type"] == "markdown":
                yield f"{where} cell {k} (markdown)", "".join(cell["source"])
            for output in cell.get("outputs", []):
                texts = [output.get("text", "")] + [output.get("data", {}).get(m, "")
                                                     for m in ("text/plain", "text/html", "text/markdown")]
                yield f"{where} cell {k} (output)", "".join("".join(t) for t in texts)
    for path in sorted((ROOT / "r50lib").glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
                doc = ast.get_docstring(node, clean=False)
                if doc:
                    name = getattr(node, "name", "module docstring")
                    yield f"{path.relative_to(ROOT).as_posix()}: {name}", doc


def _hits(text: str) -> list[str]:
    return [text[max(0, m.start() - 30):m.end() + 30].replace("\n", " ") for m in TRACKER_TALK.finditer(text)]


def test_the_patterns_catch_tracker_talk():
    for bad in ("see issue 10", "Issues 3 and 4", "issue #12", "as #20 asks", "the issue's targets",
                "after the review", "a module over 500 lines"):
        assert _hits(bad), bad
    for fine in ("the tracker flies the path", "a numerical issue", "eq. (58)", "Case 3", "&#39;",
                 "color #1f77b4", "fig02.png"):
        assert not _hits(fine), fine


def test_no_tracker_talk_where_readers_look():
    found = {}
    for where, text in _texts():
        hits = _hits(text)
        if hits:
            found.setdefault(where, []).extend(hits)
    assert found == {}
