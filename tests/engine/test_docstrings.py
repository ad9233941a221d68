"""The engine's docstring examples run as tests (as colour-science's do): a wrong example fails the suite."""

import doctest
import importlib
import pkgutil

import pytest

import ldrm_addon

MODULES = sorted(m.name for m in pkgutil.iter_modules(ldrm_addon.__path__, "ldrm_addon.")
                 if m.name != "ldrm_addon.__main__")


def test_the_engine_has_examples():
    finder = doctest.DocTestFinder()
    total = sum(len(t.examples) for m in MODULES for t in finder.find(importlib.import_module(m)))
    assert total >= 10, f"only {total} docstring examples found; the discovery is broken"


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} docstring examples in {name} failed"
