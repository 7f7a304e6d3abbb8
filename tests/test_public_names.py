"""The public face of the package names only public things.

A reader of the API reference (or of ``help()``) meets every public module's ``__all__``,
the return types of its functions and the exceptions and warnings its docstrings
promise; each of them must be importable from a public module.
"""

import builtins
import importlib
import inspect
import pkgutil
import re

import pytest

import r50lib

PUBLIC_MODULES = sorted(m.name for m in pkgutil.iter_modules(r50lib.__path__, "r50lib.")
                        if not m.name.rpartition(".")[2].startswith("_"))

#: A dotted name with a private part (``r50lib._qp.BoxLQ``, ``_store.Interrupted``).
_PRIVATE_PART = re.compile(r"(?:^|[\s\[(|,.])_[A-Za-z]\w*\.\w|\b\w+\._[A-Za-z]\w*")
#: The first line of a numpydoc section and its underline.
_SECTION = re.compile(r"^(\s*)(Raises|Warns)\n\1-+\n", re.M)


def _public_objects(module):
    """(qualified name, object) for every name of ``__all__`` and the public methods and
    properties of the classes among them."""
    for name in module.__all__:
        obj = getattr(module, name)
        yield f"{module.__name__}.{name}", obj
        if inspect.isclass(obj) and obj.__module__ in (module.__name__, "r50lib"):
            for attr, member in vars(obj).items():
                if not attr.startswith("_") or attr == "__init__":
                    yield f"{module.__name__}.{name}.{attr}", member


def _callable(obj):
    return obj.fget if isinstance(obj, property) else getattr(obj, "__func__", obj)


def _documented_exceptions(doc: str) -> list[str]:
    """The entries (not their descriptions) of the Raises and Warns sections."""
    names = []
    for match in _SECTION.finditer(doc):
        indent = len(match.group(1))
        lines = doc[match.end():].splitlines() + [""]
        for line, following in zip(lines[:-1], lines[1:], strict=True):
            depth = len(line) - len(line.lstrip())
            if not line.strip() or depth > indent:
                continue
            if depth < indent or re.fullmatch(r"\s*-+\s*", following):
                break
            names.extend(n.strip() for n in line.strip().split(","))
    return [n for n in names if re.fullmatch(r"[\w.]+", n)]


def _resolve(name: str, module):
    """The object ``name`` (``ValueError``, ``r50lib.qp.ConvergenceWarning``, ``InputTypeError``)."""
    if "." not in name:
        for where in (builtins, module, r50lib):
            if hasattr(where, name):
                return getattr(where, name)
        raise LookupError(name)
    path, _, attr = name.rpartition(".")
    return getattr(importlib.import_module(path), attr)


def test_the_public_modules_are_found():
    assert {"r50lib.model", "r50lib.qp", "r50lib.flight", "r50lib.trajectories"} <= set(PUBLIC_MODULES)


@pytest.mark.parametrize("name", PUBLIC_MODULES)
def test_all_lists_public_names_that_exist(name):
    module = importlib.import_module(name)
    assert hasattr(module, "__all__"), f"{name} has no __all__"
    for attr in module.__all__:
        assert not attr.startswith("_"), f"{name}.__all__ lists the private {attr}"
        assert hasattr(module, attr), f"{name}.__all__ lists {attr}, which it lacks"


@pytest.mark.parametrize("name", PUBLIC_MODULES)
def test_return_types_are_public(name):
    module = importlib.import_module(name)
    leaks = []
    for qualified, obj in _public_objects(module):
        fn = _callable(obj)
        if not callable(fn) or inspect.isclass(fn):
            continue
        try:
            annotation = inspect.signature(fn).return_annotation
        except (TypeError, ValueError):
            continue
        text = annotation if isinstance(annotation, str) else getattr(annotation, "__name__", "")
        if text and (_PRIVATE_PART.search(text) or re.search(r"(?:^|[\s\[(|,])_[A-Z]", text)):
            leaks.append(f"{qualified} -> {text}")
    assert not leaks, "public functions return private types: " + "; ".join(leaks)


@pytest.mark.parametrize("name", PUBLIC_MODULES)
def test_documented_exceptions_are_public(name):
    module = importlib.import_module(name)
    problems = []
    for qualified, obj in _public_objects(module):
        doc = inspect.getdoc(_callable(obj)) or ""
        for entry in _documented_exceptions(doc):
            if _PRIVATE_PART.search(entry) or entry.startswith("_"):
                problems.append(f"{qualified} documents the private {entry}")
                continue
            try:
                kind = _resolve(entry, module)
            except (LookupError, AttributeError, ImportError):
                problems.append(f"{qualified} documents {entry}, which is not importable")
                continue
            if not (inspect.isclass(kind) and issubclass(kind, BaseException)):
                problems.append(f"{qualified} documents {entry}, which is not an exception")
    assert not problems, "; ".join(problems)


def test_the_check_finds_a_private_name():
    assert _PRIVATE_PART.search("r50lib._qp.ConvergenceWarning")
    assert _PRIVATE_PART.search("_store.WorkerLost")
    assert not _PRIVATE_PART.search("r50lib.qp.ConvergenceWarning")
    doc = "Do it.\n\nRaises\n------\nValueError\n    If bad.\nr50lib._store.WorkerLost\n    If lost.\n"
    assert _documented_exceptions(doc) == ["ValueError", "r50lib._store.WorkerLost"]
