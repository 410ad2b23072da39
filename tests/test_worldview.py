"""WorldView ISD reader + ProductModel against the vendor's own RPB (real fixtures).

Truth: the RPB (RPC00B) of the same file.  A correct physical model with velocity
aberration and refraction agrees with it to well under a pixel; without them it is tens
of pixels off along-track (proves the corrections are applied).  The measured maxima
are printed (``pytest -s``) and recorded in ``MEASURED`` for the closing note.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from _shared import SHARED

from pbsensor.enums import Status
from pbsensor.errors import ProductError
from pbsensor.readers._xml import format_utc_ns, parse_utc_ns
from pbsensor.readers.worldview import detect, read_worldview, read_worldview_rpc
from pbsensor.sensor.product_model import ProductModel, product_model_from_dict

WV = SHARED / "data" / "real_metadata" / "worldview"
FIXTURES = ["wv_test1.xml", "wv_test2.xml", "wv_mvp_1.xml", "wv_mvp_2.xml"]
MEASURED: dict = {}


@functools.lru_cache(maxsize=None)
def _scene(name, aberration=True, refraction=True):
    return read_worldview(WV / name, aberration=aberration, refraction=refraction)


def _grid(m, n=21):
    R, C = np.meshgrid(
        np.linspace(0, m.n_rows - 1, n), np.linspace(0, m.n_cols - 1, n), indexing="ij"
    )
    return R.ravel(), C.ravel()


def _vs_rpb(m, rpc):
    R, C = _grid(m)
    worst_r = worst_c = rt = 0.0
    for h in (
        rpc.height_off - 0.8 * rpc.height_scale,
        rpc.height_off,
        rpc.height_off + 0.8 * rpc.height_scale,
    ):
        lon, lat, st = m.localize(R, C, h, return_status=True)
        assert (st == 0).all()
        r2, c2 = rpc.project(lon, lat, h)
        worst_r = max(worst_r, float(np.abs(r2 - R).max()))
        worst_c = max(worst_c, float(np.abs(c2 - C).max()))
        r3, c3, st3 = m.project(lon, lat, h, return_status=True)
        assert (st3 == 0).all()
        rt = max(rt, float(np.abs(r3 - R).max()), float(np.abs(c3 - C).max()))
    return worst_r, worst_c, rt


@pytest.mark.parametrize("name", FIXTURES)
def test_model_agrees_with_its_rpb(name):
    rpc = read_worldview_rpc(WV / name)
    with_c = _vs_rpb(_scene(name).model, rpc)
    without = _vs_rpb(_scene(name, False, False).model, rpc)
    MEASURED[name] = {"with": with_c, "without": without}
    print(
        f"\n{name}: vs RPB 21x21x3, with corrections rows {with_c[0]:.3f} px cols "
        f"{with_c[1]:.3f} px; without rows {without[0]:.2f} px cols {without[1]:.2f} px; "
        f"project(localize) {max(with_c[2], without[2]):.1e} px"
    )
    assert max(with_c[0], with_c[1]) <= 1.0
    assert max(without[0], without[1]) >= 10.0
    assert with_c[2] <= 1e-6 and without[2] <= 1e-6


def test_reader_structure_and_rpc():
    sc = _scene("wv_test1.xml")
    m = sc.model
    assert isinstance(m, ProductModel)
    assert (m.n_rows, m.n_cols) == (22528, 35840)
    assert m.epoch_utc == "2013-05-08T00:03:30.536775Z"
    assert m.corrections.aberration and m.corrections.refraction
    # TLC: line 21756 at 1.0878 s after TLCTIME
    assert float(m.time_s(21756.0)) == pytest.approx(1.0878, abs=1e-12)
    # EPH sample 1 at STARTTIME (12.357931 s before TLCTIME), ATT q4 is the scalar
    assert m.platform.times[0] == pytest.approx(-12.357931, abs=1e-9)
    assert m.platform.positions[0][0] == 1.763095317768136e06
    rpc = read_worldview_rpc(WV / "wv_test1.xml")
    assert (rpc.line_off, rpc.samp_off, rpc.height_off) == (10877.0, 17589.0, 3226.0)
    assert rpc.line_num[0] == -1.773509e-03 and rpc.samp_den[19] == 0.0
    # serialisation round trip of the whole model
    again = product_model_from_dict(m.to_dict())
    R, C = _grid(m, 5)
    a = np.array(m.localize(R, C, 3000.0))
    b = np.array(again.localize(R, C, 3000.0))
    assert np.abs(a - b).max() < 1e-12  # degrees (1e-7 m)
    assert detect((WV / "wv_test1.xml").read_bytes()[:4096])


# ---------------------------------------------------------------------- text form
def _odl_value(el):
    kids = list(el)
    return (el.text or "").strip(), kids


def _write_odl(el, out, indent=""):
    """Our small writer of the separate-file syntax (BEGIN_GROUP / key = value;)."""
    for child in el:
        kids = list(child)
        tag = child.tag
        if tag.endswith("List") and (not kids or all(k.tag == tag[:-4] for k in kids)):
            key = tag[:-4]
            if key.endswith("COEF"):  # a flat list of numbers
                vals = " ".join(k.text.strip() for k in kids).split()
                out.append(f"{indent}{key.lower()} = ({', '.join(vals)});")
            else:
                rows = ["(" + ", ".join(k.text.split()) + ")" for k in kids]
                out.append(f"{indent}{key} = (\n{indent}  " + f",\n{indent}  ".join(rows) + ");")
        elif kids:
            out.append(f"{indent}BEGIN_GROUP = {tag}")
            _write_odl(child, out, indent + "\t")
            out.append(f"{indent}END_GROUP = {tag}")
        else:
            text = (child.text or "").strip()
            if (
                not text.replace(".", "")
                .replace("-", "")
                .replace("+", "")
                .replace("e", "")
                .isdigit()
            ):
                text = text if "T" in text and ":" in text else f'"{text}"'
            out.append(f"{indent}{tag[0]}{tag[1:].lower()} = {text};")


def _separate_files(src: Path, dst: Path) -> Path:
    root = ET.parse(src).getroot()
    stem = dst / "13MAY08000330-P1BS-TEST"
    for block in ("IMD", "EPH", "ATT", "GEO", "RPB"):
        out: list = []
        _write_odl(root.find(block), out)
        out.append("END;")
        stem.with_suffix("." + block).write_text("\n".join(out) + "\n")
    return stem.with_suffix(".IMD")


def test_separate_file_form_gives_the_same_model(tmp_path):
    imd = _separate_files(WV / "wv_mvp_1.xml", tmp_path)
    assert detect(imd.read_bytes()[:4096])
    sep = read_worldview(imd).model
    ref = _scene("wv_mvp_1.xml").model
    assert sep.to_dict()["platform"] == ref.to_dict()["platform"]
    assert sep.to_dict()["camera"] == ref.to_dict()["camera"]
    R, C = _grid(ref, 7)
    a = np.array(ref.localize(R, C, 500.0))
    b = np.array(sep.localize(R, C, 500.0))
    assert np.abs(a - b).max() == 0.0
    ra = read_worldview_rpc(WV / "wv_mvp_1.xml")
    rb = read_worldview_rpc(tmp_path / "13MAY08000330-P1BS-TEST.RPB")
    assert ra.line_num == rb.line_num and ra.samp_den == rb.samp_den
    assert ra.height_off == rb.height_off
    # a missing sibling is named
    (tmp_path / "13MAY08000330-P1BS-TEST.ATT").unlink()
    with pytest.raises(ProductError, match="ATT"):
        read_worldview(imd)


# ---------------------------------------------------------------------- reverse scan
def _reversed_copy(src: Path, dst: Path) -> Path:
    """The same acquisition written as a reverse scan: line L' = N - 1 - L, TLC list
    reversed consistently (time decreases as the line grows)."""
    tree = ET.parse(src)
    root = tree.getroot()
    imd = root.find("IMD")
    img = imd.find("IMAGE")
    n = int(imd.find("NUMROWS").text)
    pairs = [tuple(float(v) for v in e.text.split()) for e in img.find("TLCLISTList")]
    lines = np.array([p[0] for p in pairs])
    secs = np.array([p[1] for p in pairs])
    slope = (secs[-1] - secs[-2]) / (lines[-1] - lines[-2])
    s_last = secs[-1] + (n - 1 - lines[-1]) * slope  # time of the last line
    tlc_ns = parse_utc_ns(img.find("TLCTIME").text)
    new_tlc = tlc_ns + int(round(s_last * 1e9))
    new_pairs = sorted(((n - 1 - L), s - s_last) for L, s in zip(lines, secs))
    new_pairs = [(L, s) for L, s in new_pairs]
    if new_pairs[0][0] != 0:  # make line 0 a pair (the end slope is kept)
        s0 = new_pairs[0][1] - new_pairs[0][0] * (new_pairs[1][1] - new_pairs[0][1]) / (
            new_pairs[1][0] - new_pairs[0][0]
        )
        new_pairs.insert(0, (0.0, s0))
    img.find("TLCTIME").text = format_utc_ns(new_tlc)
    img.find("FIRSTLINETIME").text = format_utc_ns(new_tlc + int(round(new_pairs[0][1] * 1e9)))
    img.find("SCANDIRECTION").text = "Reverse"
    holder = img.find("TLCLISTList")
    for e in list(holder):
        holder.remove(e)
    for L, s in new_pairs:
        ET.SubElement(holder, "TLCLIST").text = f"{L:.15e} {s:.15e}"
    img.find("NUMTLC").text = str(len(new_pairs))
    out = dst / "reverse.xml"
    tree.write(out)
    return out


def test_reverse_scan_mirrors_the_forward_model(tmp_path):
    rev_path = _reversed_copy(WV / "wv_test2.xml", tmp_path)
    fwd = _scene("wv_test2.xml").model
    rev = read_worldview(rev_path).model
    assert rev.timing.is_decreasing
    R, C = _grid(fwd, 9)
    n = fwd.n_rows
    a = np.array(fwd.localize(R, C, 3000.0))
    b = np.array(rev.localize(n - 1 - R, C, 3000.0))
    # the same rays to the ns rounding of the new TLC time (1e-9 s ~ 7 µm on the ground)
    assert np.abs(a - b).max() < 1e-9
    r2, c2, st = rev.project(*a, 3000.0, return_status=True)
    assert (st == 0).all()
    assert np.abs(r2 - (n - 1 - R)).max() < 1e-6 and np.abs(c2 - C).max() < 1e-6


# ---------------------------------------------------------------------- bad products
def _edited(tmp_path, edit, name="wv_test1.xml"):
    tree = ET.parse(WV / name)
    edit(tree.getroot())
    out = tmp_path / "bad.xml"
    tree.write(out)
    return out


def _remove(path):
    def f(root):
        parent_path, _, tag = path.rpartition("/")
        parent = root.find(parent_path) if parent_path else root
        parent.remove(parent.find(tag))

    return f


def _set(path, text):
    def f(root):
        root.find(path).text = text

    return f


@pytest.mark.parametrize(
    "edit, field, words",
    [
        (_remove("GEO"), "GEO", "missing block"),
        (_remove("EPH/STARTTIME"), "EPH/STARTTIME", "missing"),
        (_set("EPH/NUMPOINTS", "1290"), "EPH/EPHEMLISTList", "1291 EPHEMLIST entries"),
        (_set("GEO/OPTICAL_DISTORTION/POLYORDER", "2"), "POLYORDER", "not supported"),
        (_set("ATT/ATTLISTList/ATTLIST", "1 nan 0 0 1"), "ATTLIST[1]", "not a plain decimal"),
        (_set("GEO/PRINCIPAL_DISTANCE/PD", "1e999"), "GEO/PRINCIPAL_DISTANCE/PD", "overflows"),
        (_set("IMD/IMAGE/FIRSTLINETIME", "2013-05-08T00:03:31.536775Z"), "FIRSTLINETIME", "TLC"),
    ],
)
def test_bad_products_name_file_and_element(tmp_path, edit, field, words):
    bad = _edited(tmp_path, edit)
    with pytest.raises(ProductError) as exc:
        read_worldview(bad)
    msg = str(exc.value)
    assert str(bad) in msg and field in (exc.value.field or "") and words in msg


def test_non_monotonic_tlc_and_sample_indices(tmp_path):
    def tlc(root):
        img = root.find("IMD/IMAGE")
        holder = img.find("TLCLISTList")
        ET.SubElement(holder, "TLCLIST").text = "3.0e+04 1.0"  # time goes back
        img.find("NUMTLC").text = "3"

    with pytest.raises(ProductError, match="monotone") as exc:
        read_worldview(_edited(tmp_path, tlc))
    assert "TLCLISTList" in exc.value.field

    def idx(root):
        e = list(root.find("EPH/EPHEMLISTList"))[5]
        e.text = "3.0 " + " ".join(e.text.split()[1:])

    with pytest.raises(ProductError, match="indices must increase") as exc:
        read_worldview(_edited(tmp_path, idx))
    assert "EPHEMLIST[6]" in exc.value.field


def test_rows_outside_the_ephemeris_are_flagged():
    m = _scene("wv_test1.xml").model
    v0, v1 = m.valid_rows
    lon, lat, st = m.localize([v1 + 100.0, v0 - 100.0, 100.0], 100.0, 0.0, return_status=True)
    assert st.tolist() == [Status.OUT_OF_RANGE, Status.OUT_OF_RANGE, 0]
