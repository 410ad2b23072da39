"""DIMAP RPC pixel origin by format: Pléiades 1A/1B and SPOT 6/7 (DIMAP V2) count rows
and columns from 1, Pléiades Neo (DIMAP V3) from 0.

The Neo files are derived from the real Pléiades RPC of the shared data: the same
image's RPC written in the Neo layout (``GroundtoImage_Values``,
``ImagetoGround_Validity_Domain``, profile ``PNEO_SENSOR``) with its offsets in the
0-based convention.  Both must read to the same RPC00B (0-based) model.
"""

import os
import re

import numpy as np
import pytest
from _shared import VENDOR_DIR

from pbsensor.errors import RpcError
from pbsensor.io.rpc_files import parse_rpc_xml, read_rpc

PHR = os.path.join(VENDOR_DIR, "rpc_PLEIADES.xml")


def _shift(text, tag, delta):
    def sub(m):
        return f"<{tag}>{float(m.group(1)) + delta!r}</{tag}>"

    return re.sub(rf"<{tag}>([^<]+)</{tag}>", sub, text)


def _as_neo(text, with_domain=True):
    """The PHR file in the Pléiades Neo layout, 0-based."""
    t = text.replace("PHR_SENSOR", "PNEO_SENSOR").replace('version="2.0"', 'version="3.0"')
    t = t.replace("Inverse_Model>", "GroundtoImage_Values>")
    t = t.replace("Direct_Model>", "ImagetoGround_Values>")
    t = t.replace("Inverse_Model_Validity_Domain>", "GroundtoImage_Validity_Domain>")
    t = t.replace("Direct_Model_Validity_Domain>", "ImagetoGround_Validity_Domain>")
    for tag in ("LINE_OFF", "SAMP_OFF", "FIRST_ROW", "FIRST_COL", "LAST_ROW", "LAST_COL"):
        t = _shift(t, tag, -1.0)
    if not with_domain:
        t = re.sub(
            r"<ImagetoGround_Validity_Domain>.*?</ImagetoGround_Validity_Domain>", "", t, flags=re.S
        )
    return t


@pytest.fixture(scope="module")
def phr_text():
    with open(PHR, encoding="utf-8") as f:
        return f.read()


@pytest.mark.parametrize("with_domain", [True, False])
def test_neo_counts_from_zero(phr_text, with_domain):
    phr = read_rpc(PHR)
    neo = parse_rpc_xml(_as_neo(phr_text, with_domain), path="neo.xml")
    assert neo.sensor == "PNEO_SENSOR" and phr.sensor == "PHR_SENSOR"
    # the 1-based PHR offsets lose 1, the 0-based Neo ones nothing: the same model
    assert neo.line_off == phr.line_off == 18087.5
    assert neo.samp_off == phr.samp_off == 19999.5
    assert neo.samp_num == phr.samp_num and neo.line_den == phr.line_den
    if with_domain:
        assert (neo.n_rows, neo.n_cols) == (phr.n_rows, phr.n_cols) == (36176, 40000)
    lon, lat = phr.localize([0.0, 20000.0, 36175.0], [0.0, 15000.0, 39999.0], 70.0)
    r1, c1 = phr.project(lon, lat, 70.0)
    r2, c2 = neo.project(lon, lat, 70.0)
    assert np.abs(r1 - r2).max() < 1e-9 and np.abs(c1 - c2).max() < 1e-9


def test_validity_domain_states_the_origin(phr_text):
    """A V3 file whose domain starts at 1 is read as 1-based (the domain wins over the
    profile, as in GDAL)."""
    t = _shift(_shift(_as_neo(phr_text), "FIRST_ROW", 1.0), "FIRST_COL", 1.0)
    t = _shift(_shift(t, "LINE_OFF", 1.0), "SAMP_OFF", 1.0)
    neo = parse_rpc_xml(t)
    assert (neo.line_off, neo.samp_off) == (18087.5, 19999.5)


def test_neo_without_inverse_model_names_the_element(phr_text):
    t = re.sub(
        r"<GroundtoImage_Values>.*?</GroundtoImage_Values>", "", _as_neo(phr_text), flags=re.S
    )
    with pytest.raises(RpcError, match="GroundtoImage_Values") as exc:
        parse_rpc_xml(t, path="neo.xml")
    assert "neo.xml" in str(exc.value) and "Global_RFM" in str(exc.value)
