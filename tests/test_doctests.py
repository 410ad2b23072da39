"""The runnable examples in the core docstrings run."""

import doctest
import importlib

import pytest

CORE = ["pbsensor.rotations", "pbsensor.earth", "pbsensor.instrument", "pbsensor.orbit",
        "pbsensor.attitude", "pbsensor.guidance", "pbsensor.model", "pbsensor.scene",
        "pbsensor.transformer", "pbsensor.fileio",
        # products, refinement, real orbits
        "pbsensor.rpc", "pbsensor.rpc_io", "pbsensor.rpc_refine", "pbsensor.footprint",
        "pbsensor.geoloc", "pbsensor.gcps", "pbsensor.refine.pointwise", "pbsensor.refine.qp",
        "pbsensor.refine.core", "pbsensor.refine.report", "pbsensor.refine.global_",
        "pbsensor.simulate", "pbsensor.platforms", "pbsensor.wgs84", "pbsensor.lookangles",
        "pbsensor.bundle"]


@pytest.mark.parametrize("name", CORE)
def test_docstring_examples(name):
    mod = importlib.import_module(name)
    res = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert res.failed == 0
    assert res.attempted > 0
