"""The generated part of the equations page: which docstrings and chapters cite each equation.

``write(folder, modules)`` is called by ``conf.py``. A citation is "eq. N", "eq. (N)",
"eqs. N-M" or "eqs. (N)-(M)" (every number of a range counts); the paper numbers its
equations 1 to 58, in the sections listed in ``SECTIONS``.
"""

from __future__ import annotations

import importlib
import inspect
import json
import re
from pathlib import Path

LAST = 58
# (first, last, section of the paper)
SECTIONS = (
    (1, 4, "2.1, lateral and longitudinal fuselage dynamics"),
    (5, 5, "2.2, heave dynamics"),
    (6, 7, "2.3, yaw dynamics"),
    (8, 13, "2.4, coupled rotor and stabilizer-bar dynamics"),
    (14, 14, "2.5, the state-space model"),
    (15, 33, "3.1, the linear regulator problem"),
    (34, 44, "3.2, the path-tracking formulation"),
    (45, 56, "3.3, control under input constraints"),
    (57, 58, "4, the coordinate transformation of the numerical simulation"),
)
CITATION = re.compile(r"\beqs?\.\s*\(?(\d{1,2})\)?(?:\s*(?:-|–|to|and)\s*\(?(\d{1,2})\)?)?")


def cited(text: str) -> set[int]:
    """The equation numbers a text cites."""
    out = set()
    for m in CITATION.finditer(text):
        first = int(m.group(1))
        last = int(m.group(2)) if m.group(2) else first
        if last < first or last - first > 30:
            last = first
        out.update(n for n in range(first, last + 1) if 1 <= n <= LAST)
    return out


def _objects(modules):
    for name in modules:
        module = importlib.import_module(name)
        yield name, name, inspect.getdoc(module) or ""
        for public in getattr(module, "__all__", ()):
            obj = getattr(module, public)
            if inspect.ismodule(obj) or getattr(obj, "__module__", None) != name:
                continue  # a re-export: cited where it is defined
            if inspect.isclass(obj) or inspect.isfunction(obj):
                yield f"{name}.{public}", name, inspect.getdoc(obj) or ""
                for attr, member in vars(obj).items() if inspect.isclass(obj) else ():
                    if inspect.isfunction(member) and not attr.startswith("_"):
                        yield f"{name}.{public}.{attr}", name, inspect.getdoc(member) or ""


def write(folder: Path, modules, chapters: Path) -> None:
    where: dict[int, list[str]] = {n: [] for n in range(1, LAST + 1)}
    for full, _module, doc in _objects(modules):
        for n in cited(doc):
            short = full.removeprefix("r50lib.")
            where[n].append(f"{{py:obj}}`{short} <{full}>`")
    for path in sorted(chapters.glob("[0-9][0-9]*_*.ipynb")):
        nb = json.loads(path.read_text(encoding="utf-8"))
        text = "\n".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "markdown")
        for n in cited(text):
            where[n].append(f"{{doc}}`chapter {path.stem.split('_')[0]} <chapters/{path.stem}>`")
    lines = []
    for first, last, section in SECTIONS:
        lines.append(f"## Section {section} (eqs. {first}-{last})\n" if first != last
                     else f"## Section {section} (eq. {first})\n")
        for n in range(first, last + 1):
            refs = ", ".join(where[n]) if where[n] else "not cited by the package or the chapters"
            lines.append(f"(eq-{n})=\n**Eq. ({n})**: {refs}\n")
    text = "\n".join(lines)
    path = folder / "equations.md"
    folder.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")
