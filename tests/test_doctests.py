"""The runnable examples in the core docstrings run."""

import doctest
import importlib

import pytest

CORE = ["pbsensor.rotations", "pbsensor.earth", "pbsensor.instrument", "pbsensor.orbit",
        "pbsensor.attitude", "pbsensor.guidance", "pbsensor.model", "pbsensor.scene",
        "pbsensor.transformer"]


@pytest.mark.parametrize("name", CORE)
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0
    assert res.attempted > 0 or name in ("pbsensor.rotations",)
