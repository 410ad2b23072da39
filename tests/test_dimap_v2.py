"""DIMAP V2 sensor products (SPOT 6/7, Pléiades 1A/1B, Pléiades Neo) against the
vendor's own truth.

* SPOT 6 (``shared/data/real_metadata/dimap_v2/SPOT6.XML``, read from there): the five
  ``Dataset_Extent`` points (4 corners + centre, DIMAP's 1-based col/row) are
  reproduced at one common height, found here by a 1-D minimisation.
* Pléiades 1A/1B (polynomial quaternions, ms line period, the PHR look-angle layout)
  and Pléiades Neo / SPOT 7 (profile renames): files derived from SPOT6.XML in
  ``tmp_path``; the model must not change.
* ``project(localize(.))`` round trips.
"""

import re

import numpy as np
import pytest
from _shared import SHARED

from pbsensor.readers import detect_product, read_dimap_v2, read_product
from pbsensor.readers._xml import parse_utc_ns, seconds_between
from pbsensor.readers.dimap_v2 import parse_dimap_v2

SPOT6 = SHARED / "data" / "real_metadata" / "dimap_v2" / "SPOT6.XML"
A_WGS84, F_WGS84 = 6378137.0, 1.0 / 298.257223563


def ecef(lon_deg, lat_deg, h):
    """Closed-form geodetic -> ECEF (WGS84), independent of the library."""
    e2 = F_WGS84 * (2.0 - F_WGS84)
    lon, lat = np.radians(lon_deg), np.radians(lat_deg)
    n = A_WGS84 / np.sqrt(1.0 - e2 * np.sin(lat) ** 2)
    return np.stack(
        [
            (n + h) * np.cos(lat) * np.cos(lon),
            (n + h) * np.cos(lat) * np.sin(lon),
            (n * (1.0 - e2) + h) * np.sin(lat),
        ],
        axis=-1,
    )


@pytest.fixture(scope="module")
def spot6():
    return read_dimap_v2(SPOT6)


@pytest.fixture(scope="module")
def text6():
    return SPOT6.read_bytes().decode("latin-1")


def _write(tmp_path, text, name):
    p = tmp_path / name
    p.write_bytes(text.encode("latin-1"))
    return p


def _grid(model, n=7):
    rows = np.linspace(0, model.n_rows - 1, n)
    cols = np.linspace(0, model.n_cols - 1, n)
    R, C = np.meshgrid(rows, cols, indexing="ij")
    return R.ravel(), C.ravel()


def _max_px(model_a, model_b, h=500.0, n=7):
    """Largest |row|, |col| difference (px): ground points of model_a, projected by b."""
    r, c = _grid(model_a, n)
    lon, lat = model_a.localize(r, c, h)[:2]
    r2, c2 = model_b.project(lon, lat, h)[:2]
    return float(max(np.max(np.abs(r2 - r)), np.max(np.abs(c2 - c))))


# ---------------------------------------------------------------------- SPOT 6
def test_spot6_scene(spot6):
    assert detect_product(SPOT6) == "dimap_v2"
    m = spot6.model
    assert (m.n_rows, m.n_cols) == (25533, 25669)
    assert spot6.start_time == "2018-09-15T18:19:26.678361Z" == m.epoch_utc
    assert spot6.name == "SEN_SPOT6_20180915_181926300_000"
    assert spot6.sensor == "SPOT 6" and spot6.product_path == str(SPOT6)
    assert spot6.duration_s == pytest.approx(25533 * 229.110269e-6, rel=1e-12)
    # row 0 at START, the last row at START + 25532 line periods (<= END)
    assert float(m.time_s(0.0)) == 0.0
    end = seconds_between(
        parse_utc_ns("2018-09-15T18:19:32.528005Z"), parse_utc_ns("2018-09-15T18:19:26.678361Z")
    )
    assert 0 < end - float(m.time_s(25532.0)) < 229.110269e-6
    assert not m.corrections.aberration and not m.corrections.refraction
    assert read_dimap_v2(SPOT6, aberration=True).model.corrections.aberration


def test_spot6_dataset_extent_at_one_height(spot6):
    """The five Dataset_Extent points at one common height: <= 0.05 m each."""
    from scipy.optimize import minimize_scalar  # noqa: PLC0415 - test only

    ext = parse_dimap_v2(SPOT6).extent  # lon, lat, row (0-based), col (0-based)
    assert ext.shape == (5, 4)
    m = spot6.model

    def residuals(h):
        lon, lat, st = m.localize(ext[:, 2], ext[:, 3], h, return_status=True)
        assert np.all(st == 0)
        return np.linalg.norm(ecef(lon, lat, h) - ecef(ext[:, 0], ext[:, 1], h), axis=1)

    best = minimize_scalar(
        lambda h: float(np.sum(residuals(h) ** 2)),
        bounds=(-500.0, 4000.0),
        method="bounded",
        options={"xatol": 1e-4},
    )
    h = float(best.x)
    res = residuals(h)
    print(f"\nSPOT 6 Dataset_Extent: common height {h:.3f} m, residuals (m) {np.round(res, 4)}")
    assert 835.0 < h < 838.0
    assert np.all(res <= 0.05)
    # the height is well determined: 20 m off, the corners are metres off
    assert residuals(h + 20.0).max() > 1.0


@pytest.mark.parametrize("h", [-200.0, 836.5, 4000.0])
def test_spot6_round_trip(spot6, h):
    m = spot6.model
    r, c = _grid(m, 9)
    r = np.concatenate([r, [0.0, 25532.0, 12766.3]])
    c = np.concatenate([c, [25668.0, 0.0, 12834.7]])
    lon, lat, st = m.localize(r, c, h, return_status=True)
    assert np.all(st == 0)
    r2, c2, st2 = m.project(lon, lat, h, return_status=True)
    assert np.all(st2 == 0)
    assert np.max(np.abs(r2 - r)) <= 1e-6 and np.max(np.abs(c2 - c)) <= 1e-6


def test_read_product_dispatches(spot6, tmp_path, text6):
    renamed = _write(tmp_path, text6, "metadata.bin")  # content, not name
    sc = read_product(renamed)
    r, c = _grid(spot6.model, 3)
    np.testing.assert_array_equal(
        sc.model.localize(r, c, 100.0)[:2], spot6.model.localize(r, c, 100.0)[:2]
    )


# ---------------------------------------------------------------------- derived files
def _quaternion_samples(text):
    t0 = parse_utc_ns(re.search(r"<START>([^<]+)</START>", text).group(1))
    block = re.search(r"<Quaternion_List>.*?</Quaternion_List>", text, re.S).group(0)
    quats = re.findall(r"<Quaternion>.*?</Quaternion>", block, re.S)
    q = np.array(
        [
            [float(re.search(rf"<{k}>([^<]+)</{k}>", s).group(1)) for k in ("Q0", "Q1", "Q2", "Q3")]
            for s in quats
        ]
    )
    t = np.array(
        [
            seconds_between(parse_utc_ns(re.search(r"<TIME>([^<]+)</TIME>", s).group(1)), t0)
            for s in quats
        ]
    )
    for k in range(1, len(q)):
        if q[k] @ q[k - 1] < 0:
            q[k] = -q[k]
    return t0, t, q, block


def _cubic_fit(t, q):
    offset, scale = float(t.mean()), float((t[-1] - t[0]) / 2.0)
    u = (t - offset) / scale
    coefs = np.linalg.lstsq(np.vander(u, 4, increasing=True), q, rcond=None)[0].T  # (4, 4)
    return offset, scale, coefs


def _phr_text(text, t0_ns, offset, scale, coefs, first_col=1):
    """SPOT6.XML as a Pléiades 1A/1B product: PHR_SENSOR, LINE_PERIOD in ms,
    Polynomial_Quaternions (OFFSET in seconds since midnight UTC), the PHR look-angle
    layout (Swath_Range and Polynomial_Look_Angles directly in Instrument_Calibration)."""
    midnight = (t0_ns // 86_400_000_000_000) * 86_400_000_000_000
    off_midnight = offset + seconds_between(t0_ns, midnight)
    poly = "<Polynomial_Quaternions>\n"
    poly += f"<OFFSET>{off_midnight!r}</OFFSET>\n<SCALE>{scale!r}</SCALE>\n"
    for k, row in zip(("Q0", "Q1", "Q2", "Q3"), coefs):
        poly += f"<{k}><DEGREE>3</DEGREE><COEFFICIENTS>{' '.join(repr(float(x)) for x in row)}"
        poly += f"</COEFFICIENTS></{k}>\n"
    poly += "</Polynomial_Quaternions>"
    out = re.sub(r"<Quaternion_List>.*?</Quaternion_List>", poly, text, count=1, flags=re.S)
    out = out.replace("<METADATA_PROFILE>S6_SENSOR<", "<METADATA_PROFILE>PHR_SENSOR<")
    out = out.replace(
        '<LINE_PERIOD unit="microsecond">229.110269<', '<LINE_PERIOD unit="ms">0.229110269<'
    )
    swath = (
        f"<Swath_Range><FIRST_COL>{first_col}</FIRST_COL><LAST_COL>25669</LAST_COL></Swath_Range>"
    )
    la = re.search(r"<Polynomial_Look_Angles>.*?</Polynomial_Look_Angles>", out, re.S).group(0)
    out = re.sub(
        r"<Band_Calibration_List>.*?</Band_Calibration_List>",
        swath + la,
        out,
        count=1,
        flags=re.S,
    )
    assert "Polynomial_Quaternions" in out and "PHR_SENSOR" in out and 'unit="ms"' in out
    return out


def _sampled_text(text, block, t, coefs, offset, scale):
    """SPOT6.XML whose Quaternion_List holds the samples of the fitted polynomials."""
    u = (t - offset) / scale
    q = np.vander(u, 4, increasing=True) @ coefs.T
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    new_block = block
    quats = re.findall(r"<Quaternion>.*?</Quaternion>", block, re.S)
    for s, row in zip(quats, q):
        s2 = s
        for k, v in zip(("Q0", "Q1", "Q2", "Q3"), row):
            s2 = re.sub(rf"<{k}>[^<]+</{k}>", f"<{k}>{float(v)!r}</{k}>", s2)
        new_block = new_block.replace(s, s2)
    return text.replace(block, new_block)


def test_pleiades_polynomial_quaternions(tmp_path, text6, spot6):
    t0, t, q, block = _quaternion_samples(text6)
    offset, scale, coefs = _cubic_fit(t, q)
    phr_path = _write(tmp_path, _phr_text(text6, t0, offset, scale, coefs), "DIM_PHR.XML")
    assert detect_product(phr_path) == "dimap_v2"
    phr = read_product(phr_path)
    p = parse_dimap_v2(phr_path)
    assert p.profile == "PHR_SENSOR" and p.quat_wxyz is None
    assert p.line_period_s == pytest.approx(229.110269e-6, rel=1e-14)
    assert p.poly_offset_s == pytest.approx(offset, abs=1e-9)  # back on the scene axis
    # the same polynomials sampled into a SPOT 6 quaternion list: the same model
    ref = read_dimap_v2(
        _write(tmp_path, _sampled_text(text6, block, t, coefs, offset, scale), "DIM_S6_SAMPLED.XML")
    )
    d_ref = max(_max_px(ref.model, phr.model), _max_px(phr.model, ref.model, h=2000.0))
    # and against the original SPOT 6 model, the cubic fit's own residual (~2e-9 in q)
    d_orig = _max_px(spot6.model, phr.model)
    print(
        f"\nPHR polynomial vs sampled polynomial: {d_ref:.2e} px; vs SPOT 6 list: {d_orig:.2e} px"
    )
    assert d_ref <= 1e-3
    assert d_orig <= 5e-3
    # round trip on the polynomial model
    r, c = _grid(phr.model)
    lon, lat = phr.model.localize(r, c, 0.0)[:2]
    r2, c2 = phr.model.project(lon, lat, 0.0)[:2]
    assert max(np.abs(r2 - r).max(), np.abs(c2 - c).max()) <= 1e-6


def test_pleiades_first_col(tmp_path, text6):
    """PHR: c = col - (FIRST_COL - 1); col c of FIRST_COL = 11 looks like col c - 10 of
    FIRST_COL = 1."""
    t0, t, q, _ = _quaternion_samples(text6)
    offset, scale, coefs = _cubic_fit(t, q)
    a = read_dimap_v2(_write(tmp_path, _phr_text(text6, t0, offset, scale, coefs, 1), "a.xml"))
    b = read_dimap_v2(_write(tmp_path, _phr_text(text6, t0, offset, scale, coefs, 11), "b.xml"))
    assert b.model.camera.first_col == 10.0
    rows = np.array([0.0, 1000.0, 25000.0])
    cols = np.array([10.0, 5000.0, 25668.0])
    la = np.array(a.model.localize(rows, cols - 10.0, 300.0)[:2])
    lb = np.array(b.model.localize(rows, cols, 300.0)[:2])
    assert np.max(np.abs(la - lb)) < 1e-12


@pytest.mark.parametrize(
    "profile, version, unit",
    [
        ("PNEO_SENSOR", "3.0", 'unit="microsecond"'),
        ("PNEO_SENSOR", "2.12", ""),  # no unit attribute: Neo's documented µs
        ("S7_SENSOR", "2.12", 'unit="us"'),
        ("S6_SENSOR", "2.12", 'unit="s"'),
    ],
)
def test_neo_and_spot7_renames(tmp_path, text6, spot6, profile, version, unit):
    text = text6.replace("<METADATA_PROFILE>S6_SENSOR<", f"<METADATA_PROFILE>{profile}<")
    text = text.replace(
        '<METADATA_FORMAT version="2.12">', f'<METADATA_FORMAT version="{version}">'
    )
    value = "0.000229110269" if unit == 'unit="s"' else "229.110269"
    sep = " " if unit else ""
    text = text.replace(
        '<LINE_PERIOD unit="microsecond">229.110269<', f"<LINE_PERIOD{sep}{unit}>{value}<"
    )
    path = _write(tmp_path, text, f"DIM_{profile}.XML")
    assert detect_product(path) == "dimap_v2"
    sc = read_product(path)
    assert parse_dimap_v2(path).profile == profile
    assert _max_px(spot6.model, sc.model) <= 1e-6


def test_look_angles_of_any_degree(tmp_path, text6, spot6):
    # explicit zero higher terms change nothing
    zeros = "<XLOS_2>0.0</XLOS_2><XLOS_3>0</XLOS_3><YLOS_2>0.0</YLOS_2></Polynomial_Look_Angles>"
    same = read_dimap_v2(
        _write(tmp_path, text6.replace("</Polynomial_Look_Angles>", zeros, 1), "z.xml")
    )
    assert same.model.camera.coefs_across[3] == 0.0
    assert _max_px(spot6.model, same.model) <= 1e-6
    # a curved detector line: the camera gets every coefficient, in order
    curved = "<XLOS_2>1.5e-12</XLOS_2><YLOS_2>-2e-12</YLOS_2></Polynomial_Look_Angles>"
    txt = text6.replace("</Polynomial_Look_Angles>", curved, 1)
    txt = txt.replace("<YLOS_1>0.0000000000000000<", "<YLOS_1>1e-8<")
    sc = read_dimap_v2(_write(tmp_path, txt, "c.xml"))
    cam = sc.model.camera
    assert cam.coefs_across == (-0.02675844533, 2.2171403835e-06, 1.5e-12)
    assert cam.coefs_along == (0.0, 1e-8, -2e-12)
    col = np.array([0.0, 12834.0, 25668.0])
    along, across = cam.ratios(col)
    np.testing.assert_allclose(
        across, -0.02675844533 + 2.2171403835e-06 * col + 1.5e-12 * col**2, rtol=0, atol=1e-15
    )
    np.testing.assert_allclose(along, 1e-8 * col - 2e-12 * col**2, rtol=0, atol=1e-15)
    r, c = _grid(sc.model)
    lon, lat = sc.model.localize(r, c, 0.0)[:2]
    r2, c2 = sc.model.project(lon, lat, 0.0)[:2]
    assert max(np.abs(r2 - r).max(), np.abs(c2 - c).max()) <= 1e-6


def test_short_sample_lists_are_bridged(tmp_path, text6, spot6):
    """Ephemeris and quaternions that stop a sample short of the first or last row (as
    Neo's often do) are extrapolated over the gap: the model barely changes (the
    extrapolation of the samples' mm-level noise over one 0.126 s ephemeris step is
    the ~0.01 px left)."""
    text = text6
    last_point = re.findall(r"<Point>.*?</Point>", text, re.S)[-1]
    text = text.replace(last_point, "")
    quats = re.findall(r"<Quaternion>.*?</Quaternion>", text, re.S)
    for s in quats[-2:] + quats[:1]:
        text = text.replace(s, "")
    sc = read_dimap_v2(_write(tmp_path, text, "short.xml"))
    d = _max_px(spot6.model, sc.model, n=5)
    print(f"\nSPOT 6 with a short ephemeris and attitude: {d:.2e} px")
    assert d <= 0.05
