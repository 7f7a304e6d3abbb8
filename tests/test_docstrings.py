"""The Examples sections of the docstrings run and print what they show."""

import doctest
import importlib
import pkgutil

import pytest

import r50lib

MODULES = sorted(m.name for m in pkgutil.iter_modules(r50lib.__path__, "r50lib.")
                 if m.name != "r50lib.__main__")


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0


def test_the_modules_with_examples_are_found():
    attempted = {name: doctest.testmod(importlib.import_module(name)).attempted
                 for name in ("r50lib.sweep", "r50lib.riccati", "r50lib.tracking")}
    assert attempted["r50lib.sweep"] >= 9 and attempted["r50lib.riccati"] >= 2
    assert attempted["r50lib.tracking"] >= 1
