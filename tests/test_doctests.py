"""The runnable examples in the docstrings run: every module of the package that has
examples is found by walking the package (no hand-kept list to forget a module in)."""

import doctest
import importlib
import pkgutil

import pytest
from _shared import importable

import pbsensor


def _modules_with_examples():
    names = []
    for info in pkgutil.walk_packages(pbsensor.__path__, prefix="pbsensor."):
        if not importable(info.name):  # (an optional dependency's module: no examples)
            continue
        mod = importlib.import_module(info.name)
        finder = doctest.DocTestFinder(exclude_empty=True)
        if any(t.examples for t in finder.find(mod)):
            names.append(info.name)
    return names


MODULES = _modules_with_examples()


def test_the_walk_finds_every_layer():
    layers = {name.split(".")[1] for name in MODULES}
    assert {"geodesy", "attitude", "platforms", "sensor", "io", "gis", "refine"} <= layers


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0
    assert res.attempted > 0
