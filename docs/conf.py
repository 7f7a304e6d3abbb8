"""Sphinx configuration of the r50lib book: `make book` builds it into docs/_build.

The book is read from what the repository already checks: the notebooks with the outputs
strict nbval compares (never re-executed here), the README, the notes on the paper and the
docstrings. Before Sphinx reads anything, this file lays out the generated sources, all of
them git-ignored and rewritten only when their text changes (so a second build is
incremental):

- ``chapters/``: the notebooks of ``notebooks/`` and their README (the chapter map), copied,
  and the exercise notebooks of ``notebooks/exercises/`` with their README in
  ``chapters/exercises/``;
- ``api/``: one page per public module of r50lib, found with pkgutil (every module whose
  name does not start with ``_``), and an index;
- ``_generated/``: the chapter map (the table of ``notebooks/README.md``), the notation tables
  and the frames diagram (``notation_tables.py``) and the index of the paper's equations
  (``equation_index.py``).

After reading, two transforms add links (``setup`` at the end): an inline literal naming a
documented object (``model.r50``) links to the API reference, and "eq. (N)" links to the
equations page, "erratum N" to the erratum.

Theme: sphinx-book-theme. It is the theme Jupyter Book uses, made for notebooks read as
chapters (a left table of contents of the chapters, the page's sections on the right, wide
figures, a print stylesheet that hides the navigation for the PDF), and it is built on
pydata-sphinx-theme, which ships its fonts and icons with it (no web fonts, no CDN).
Jupyter Book itself would add a layer over the same Sphinx + myst-nb stack (its 1.x line)
or move to a Node.js build (its 2.x line); plain Sphinx keeps the configuration in this
one Python file, beside autodoc and numpydoc for the API reference.

MathJax: Sphinx loads MathJax from a CDN by default. sphinx-mathjax-offline ships
MathJax 3.2.2 (the last 3.x release; the notebooks' markdown and the docstrings' math are
written for it) and copies it into ``_static/mathjax``, so the book typesets its
equations with no network.
"""

from __future__ import annotations

import filecmp
import importlib
import inspect
import pkgutil
import re
import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(DOCS))

import equation_index  # noqa: E402
import notation_tables  # noqa: E402

import r50lib  # noqa: E402

project = "r50lib"
author = "the r50lib authors"
copyright = "2026, the r50lib authors"
release = version = r50lib.__version__

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "numpydoc",
    "sphinx-mathjax-offline",
]

# --- sources -------------------------------------------------------------------------------

root_doc = "index"
exclude_patterns = ["_build", "jupyter_execute", "**.ipynb_checkpoints", "_generated"]
source_suffix = {".md": "myst-nb", ".ipynb": "myst-nb", ".rst": "restructuredtext"}


def _write(path: Path, text: str) -> None:
    """Write text to path unless it already holds it (keeps the mtime, so Sphinx skips it)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


def _copy(src: Path, dst: Path) -> None:
    if not dst.exists() or not filecmp.cmp(src, dst, shallow=False):
        shutil.copyfile(src, dst)


def _mirror(src: Path, out: Path, wanted: set[str], keep: set[str] = frozenset()) -> None:
    """Copy the files ``wanted`` of ``src`` into ``out``; remove the other files of ``out``
    except the folders ``keep``."""
    out.mkdir(exist_ok=True)
    for name in wanted:
        _copy(src / name, out / name)
    for stale in out.iterdir():
        if stale.name in wanted | keep:
            continue
        if stale.is_dir():
            shutil.rmtree(stale)
        else:
            stale.unlink()


def _chapters() -> None:
    """The chapters and their map into ``chapters/``, the exercises into ``chapters/exercises/``
    (where the chapter map's links to them, relative to the notebooks' README, still hold)."""
    notebooks, exercises = ROOT / "notebooks", ROOT / "notebooks" / "exercises"
    _mirror(notebooks, DOCS / "chapters",
            {p.name for p in notebooks.glob("[0-9][0-9]*_*.ipynb")} | {"README.md"}, {"exercises"})
    _mirror(exercises, DOCS / "chapters" / "exercises",
            {p.name for p in exercises.glob("[0-9][0-9]_*.ipynb")} | {"README.md"})


def public_modules() -> list[str]:
    """Every module of r50lib whose name does not start with ``_``, sorted."""
    return sorted(f"r50lib.{m.name}" for m in pkgutil.iter_modules(r50lib.__path__)
                  if not m.name.startswith("_"))


def _entry(module: str, name: str, obj) -> str:
    """The autodoc directive of one name of a module's ``__all__`` (re-exports included)."""
    if inspect.ismodule(obj):
        return f".. rubric:: ``{name}``\n\nThe module :mod:`{obj.__name__}`.\n"
    if inspect.isclass(obj):
        kind = "exception" if issubclass(obj, BaseException) else "class"
        return f".. auto{kind}:: {module}.{name}\n   :members:\n"
    if callable(obj):
        return f".. autofunction:: {module}.{name}\n"
    return f".. autodata:: {module}.{name}\n"


def _package_names() -> str:
    """The names ``import r50lib`` gives: each re-export linked to its home, and the
    exceptions, which are the package's own (their ``__module__`` is ``r50lib``)."""
    lines, own = ["The package re-exports:\n"], []
    for name in r50lib.__all__:
        obj = getattr(r50lib, name)
        if inspect.ismodule(obj):
            lines.append(f"- :mod:`{obj.__name__}`")
        elif getattr(obj, "__module__", None) == "r50lib":
            own.append(_entry("r50lib", name, obj))
        else:
            role = "class" if inspect.isclass(obj) else "func"
            lines.append(f"- :{role}:`{name} <{obj.__module__}.{obj.__qualname__}>`")
    return "\n".join(lines) + "\n\n" + "\n".join(own)


def _api() -> None:
    out = DOCS / "api"
    out.mkdir(exist_ok=True)
    modules = public_modules()
    pages = {}
    for name in modules:
        module = importlib.import_module(name)
        title = f"``{name}``"
        body = [f"{title}\n{'=' * len(title)}\n", f".. automodule:: {name}\n   :no-members:\n"]
        for public in getattr(module, "__all__", ()):
            body.append(_entry(name, public, getattr(module, public)))
        pages[f"{name}.rst"] = "\n".join(body)
    toc = "\n".join(f"   {name}" for name in modules)
    pages["index.rst"] = (
        "API reference\n=============\n\n"
        "One page per public module of the package, generated from its docstrings; each page\n"
        "documents every name of the module's ``__all__``.\n\n"
        ".. automodule:: r50lib\n   :no-members:\n\n"
        + _package_names()
        + f"\n.. toctree::\n   :maxdepth: 1\n\n{toc}\n")
    for fname, text in pages.items():
        _write(out / fname, text)
    for stale in out.iterdir():
        if stale.name not in pages:
            stale.unlink()


def _chapter_map() -> None:
    """The chapter table of notebooks/README.md (its one source), linked from the landing page."""
    rows = [line for line in (ROOT / "notebooks" / "README.md").read_text(encoding="utf-8").splitlines()
            if line.startswith("|")]
    text = "\n".join(re.sub(r"\]\((\d\d[a-z]?_\w+\.ipynb|exercises/README\.md)\)", r"](chapters/\1)", row)
                     for row in rows)
    _write(DOCS / "_generated" / "chapter_map.md", text + "\n")


_chapters()
_chapter_map()
_api()
notation_tables.write(DOCS / "_generated")
equation_index.write(DOCS / "_generated", public_modules(), ROOT / "notebooks")

# --- notebooks (myst-nb) -------------------------------------------------------------------

nb_execution_mode = "off"  # the stored outputs, checked by strict nbval, are the book's
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
myst_heading_anchors = 3
# The chapters sometimes open a display equation inside a paragraph ("minimize\n$$J = ...$$\nsubject
# to"), as JupyterLab allows; parse it as display math there too.
myst_dmath_double_inline = True
# Chapter 05's explorer is a live ipywidgets view: without a kernel it has nothing to show, and
# its JavaScript would come from a CDN. The book shows its text form, as GitHub does (the
# chapter says so); the static figure just above it is the stored PNG.
nb_ipywidgets_js = {}
nb_mime_priority_overrides = [
    ("html", "application/vnd.jupyter.widget-view+json", None),
    ("singlehtml", "application/vnd.jupyter.widget-view+json", None),
]

# --- API reference (autodoc + numpydoc) ----------------------------------------------------

autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc's Parameters sections say the types
numpydoc_show_class_members = False
numpydoc_xref_param_type = False

# --- HTML ----------------------------------------------------------------------------------

html_theme = "sphinx_book_theme"
html_title = "r50lib: optimal tracking of a small helicopter"
html_static_path = ["_static"]
html_css_files = ["print.css"]
html_favicon = "_static/favicon.svg"  # without one, the browser asks for /favicon.ico
html_context = {"default_mode": "light"}
html_copy_source = False
html_show_sourcelink = False
html_last_updated_fmt = None
html_theme_options = {
    "use_download_button": False,
    "use_fullscreen_button": False,
    "show_toc_level": 2,
    "home_page_in_toc": True,
    "navigation_with_keys": False,
}


# --- links from the text to the API reference ----------------------------------------------
# An inline literal that names a documented object, in full (``r50lib.model.r50``) or from the
# package (``model.r50``, ``bounded.optimal(...)``), becomes a link to its entry in the API
# reference: the chapters name the functions they call, and the reader gets there in one click.

_NAME = re.compile(r"^([A-Za-z_][\w.]*\w)(?:\(.*\))?$")


def _link_literals(app, doctree, docname):
    from docutils import nodes

    if docname.startswith("api/"):
        return  # autodoc has linked these already
    objects = app.env.get_domain("py").objects
    for literal in list(doctree.findall(nodes.literal)):
        if any(isinstance(a, nodes.reference | nodes.title | nodes.Structural)
               for a in _ancestors(literal, stop=nodes.section)):
            continue
        match = _NAME.match(literal.astext())
        if not match or "." not in match.group(1) and not match.group(1).startswith("r50lib"):
            continue
        name = match.group(1)
        target = next((n for n in (name, f"r50lib.{name}") if n in objects), None)
        if target is None:
            continue
        entry = objects[target]
        uri = _uri(app, docname, entry.docname, entry.node_id)
        ref = nodes.reference("", "", internal=True, refuri=uri, reftitle=target)
        literal.replace_self(ref)
        ref += literal


def _uri(app, docname, target, anchor):
    """The link from docname to an anchor of target (one page in singlehtml: the anchor alone)."""
    base = app.builder.get_relative_uri(docname, target)
    return f"#{anchor}" if "#" in base else f"{base}#{anchor}"


def _ancestors(node, stop):
    node = node.parent
    while node is not None and not isinstance(node, stop):
        yield node
        node = node.parent


# "eq. (N)" in the text (chapters, pages, docstrings) links to the equation's entry on the
# equations page, and "erratum N" to the erratum on the errata page.
def _link_equations(app, doctree, docname):
    from docutils import nodes

    if docname == "equations":
        return
    skip = (nodes.reference, nodes.literal, nodes.literal_block, nodes.title, nodes.math,
            nodes.math_block, nodes.raw, nodes.FixedTextElement, nodes.target)
    for text in list(doctree.findall(nodes.Text)):
        parent = text.parent
        lineage = [parent, *_ancestors(parent, stop=nodes.document)] if parent is not None else []
        if not lineage or any(isinstance(a, skip) for a in lineage):
            continue
        source = str(text)
        pieces, last = [], 0
        for m in _EQ.finditer(source):
            if m.group(3):
                n = int(m.group(3))
                if n not in _ERRATA:
                    continue
                uri, title = _uri(app, docname, "NOTES", f"erratum-{n}"), f"erratum {n}"
            else:
                n = int(m.group(1) or m.group(2))
                if not 1 <= n <= equation_index.LAST:
                    continue
                uri, title = _uri(app, docname, "equations", f"eq-{n}"), f"eq. ({n}) of the paper"
            pieces.append(nodes.Text(source[last:m.start()]))
            pieces.append(nodes.reference(m.group(0), m.group(0), internal=True, refuri=uri,
                                          reftitle=title))
            last = m.end()
        if pieces:
            pieces.append(nodes.Text(source[last:]))
            index = parent.index(text)
            parent.remove(text)
            for k, piece in enumerate(pieces):
                parent.insert(index + k, piece)


_EQ = re.compile(r"\beqs?\.\s*(?:\((\d{1,2})\)|(\d{1,2})\b)|\berratum\s+(\d{1,2})\b", re.IGNORECASE)
# The numbered errata of docs/NOTES.md, each marked there by <a id="erratum-N">.
_ERRATA = {int(n) for n in re.findall(r'id="erratum-(\d+)"', (DOCS / "NOTES.md").read_text(encoding="utf-8"))}


def setup(app):
    app.connect("doctree-resolved", _link_literals)
    app.connect("doctree-resolved", _link_equations)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
