"""SPOT 1–5 DIMAP v1 level 1A products against the vendor's own truth.

* SPOT 5 HRS segment (``shared/data/real_metadata/dimap_v1/spot_example1.xml``, read
  from there): its column-1 ``Dataset_Frame`` corners at h = 0.  (The segment was cut
  to 300 detectors by its source; the corners of column 300 and the centre still
  describe the full 12 000-detector swath, so only column 1 is truth for this file.)
* SPOT 1–4 attitude (two absolute samples + angular speeds) and first/last look angles:
  a SPOT 4-style file derived from the fixture in ``tmp_path`` gives the same model
  as the SPOT 5 file carrying the same attitude and line of sight.
* ``project(localize(.))`` round trips.
"""

import re

import numpy as np
import pytest
from _shared import SHARED

from pbsensor.readers import detect_product, read_dimap_v1, read_product
from pbsensor.readers._xml import format_utc_ns, parse_utc_ns, seconds_between
from pbsensor.readers.dimap_v1 import parse_dimap_v1

SPOT5 = SHARED / "data" / "real_metadata" / "dimap_v1" / "spot_example1.xml"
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
def spot5():
    return read_dimap_v1(SPOT5)


@pytest.fixture(scope="module")
def text5():
    return SPOT5.read_bytes().decode("utf-8")


def _write(tmp_path, text, name):
    p = tmp_path / name
    p.write_bytes(text.encode("utf-8"))
    return p


def _grid(model, n=7):
    rows = np.linspace(0, model.n_rows - 1, n)
    cols = np.linspace(0, model.n_cols - 1, n)
    R, C = np.meshgrid(rows, cols, indexing="ij")
    return R.ravel(), C.ravel()


def _max_px(model_a, model_b, h=0.0, n=7):
    r, c = _grid(model_a, n)
    lon, lat = model_a.localize(r, c, h)[:2]
    r2, c2 = model_b.project(lon, lat, h)[:2]
    return float(max(np.max(np.abs(r2 - r)), np.max(np.abs(c2 - c))))


def test_spot5_scene(spot5):
    assert detect_product(SPOT5) == "dimap_v1"
    m = spot5.model
    assert (m.n_rows, m.n_cols) == (96168, 300)
    assert spot5.sensor == "SPOT 5 HRS 1" and spot5.product_path == str(SPOT5)
    # row 0 = SCENE_CENTER_TIME - (48085 - 1) line periods, to the microsecond
    center = parse_utc_ns("2008-03-04T12:31:39.349737")
    row0 = center - round(48084 * 7.5199705115e-04 * 1e9)
    assert spot5.start_time == format_utc_ns(round(row0, -3)) == m.epoch_utc
    assert spot5.start_time == "2008-03-04T12:31:03.190711Z"
    t_center = seconds_between(center, parse_utc_ns(spot5.start_time))
    assert float(m.time_s(48084.0)) == pytest.approx(t_center, abs=1e-9)
    assert float(m.time_s(1.0) - m.time_s(0.0)) == pytest.approx(7.5199705115e-04, rel=1e-12)
    assert not m.corrections.aberration and not m.corrections.refraction
    assert read_product(SPOT5).model.n_rows == 96168


def test_spot5_column1_corners_at_h0(spot5):
    """The Dataset_Frame corners of column 1 (rows 1 and 96168) at h = 0."""
    frame = parse_dimap_v1(SPOT5).frame  # lon, lat, row (0-based), col (0-based)
    col1 = frame[frame[:, 3] == 0.0]
    assert col1.shape == (2, 4) and set(col1[:, 2]) == {0.0, 96167.0}
    lon, lat, st = spot5.model.localize(col1[:, 2], col1[:, 3], 0.0, return_status=True)
    assert np.all(st == 0)
    res = np.linalg.norm(ecef(lon, lat, 0.0) - ecef(col1[:, 0], col1[:, 1], 0.0), axis=1)
    print(f"\nSPOT 5 column-1 corners at h = 0: residuals (m) {np.round(res, 3)}")
    # the corners are given to 1e-6 degree (0.11 m in latitude)
    assert np.all(res <= 0.1)
    # and h matters: 50 m up, the corners are ~20 m off (incidence ~23 degrees)
    lon, lat = spot5.model.localize(col1[:, 2], col1[:, 3], 50.0)[:2]
    assert (
        np.linalg.norm(ecef(lon, lat, 50.0) - ecef(col1[:, 0], col1[:, 1], 50.0), axis=1).min() > 10
    )


@pytest.mark.parametrize("h", [-300.0, 0.0, 3000.0])
def test_spot5_round_trip(spot5, h):
    m = spot5.model
    r, c = _grid(m, 9)
    r = np.concatenate([r, [0.0, 96167.0, 48084.5]])
    c = np.concatenate([c, [299.0, 0.0, 149.25]])
    lon, lat, st = m.localize(r, c, h, return_status=True)
    assert np.all(st == 0)
    r2, c2, st2 = m.project(lon, lat, h, return_status=True)
    assert np.all(st2 == 0)
    assert np.max(np.abs(r2 - r)) <= 1e-6 and np.max(np.abs(c2 - c)) <= 1e-6


def test_look_angles_are_the_listed_ones(spot5):
    p = parse_dimap_v1(SPOT5)
    cam = spot5.model.camera
    along, across = cam.ratios(p.detector_cols)
    np.testing.assert_allclose(along, np.tan(p.psi_x_rad), rtol=0, atol=1e-15)
    np.testing.assert_allclose(across, np.tan(p.psi_y_rad), rtol=0, atol=1e-15)
    assert p.psi_x_rad[0] == 3.4977750140e-01 and p.psi_y_rad[0] == -7.1371362400e-02


# ---------------------------------------------------------------------- SPOT 1-4
def _angles_block(tag, times, yaw, pitch, roll, flags=None):
    out = []
    for k, t in enumerate(times):
        flag = "N" if flags is None else flags[k]
        out.append(
            f"<{tag}>\n<TIME>{t}</TIME>\n<YAW>{float(yaw[k])!r}</YAW>\n<PITCH>{float(pitch[k])!r}</PITCH>\n"
            f"<ROLL>{float(roll[k])!r}</ROLL>\n<OUT_OF_RANGE>{flag}</OUT_OF_RANGE>\n</{tag}>\n"
        )
    return "".join(out)


def _smooth_attitude(text):
    """Cubic fits of the fixture's corrected yaw/pitch/roll (times as strings and s)."""
    block = re.search(r"<Corrected_Attitude>.*?</Corrected_Attitude>", text, re.S).group(0)
    times = re.findall(r"<TIME>([^<]+)</TIME>", block)
    ns = np.array([parse_utc_ns(s) for s in times])
    t = (ns - ns[0]) / 1e9
    polys = []
    for k in ("YAW", "PITCH", "ROLL"):
        v = np.array([float(x) for x in re.findall(rf"<{k}>([^<]+)</{k}>", block)])
        polys.append(np.polynomial.Polynomial.fit(t, v, 3))
    return block, times, t, polys


def _spot5_with(text, block, times, t, polys):
    """The fixture with the cubic attitude as its corrected attitude and look angles
    linear between the first and last detector."""
    vals = [p(t) for p in polys]
    new = "<Corrected_Attitude>\n" + _angles_block("Angles", times, *vals) + "</Corrected_Attitude>"
    out = text.replace(block, new)
    la = re.search(r"<Look_Angles_List>.*?</Look_Angles_List>", out, re.S).group(0)
    items = re.findall(r"<Look_Angles>.*?</Look_Angles>", la, re.S)
    get = lambda s, k: float(re.search(rf"<{k}>([^<]+)</{k}>", s).group(1))  # noqa: E731
    x0, x1 = get(items[0], "PSI_X"), get(items[-1], "PSI_X")
    y0, y1 = get(items[0], "PSI_Y"), get(items[-1], "PSI_Y")
    f = np.arange(len(items)) / (len(items) - 1)
    px, py = x0 + (x1 - x0) * f, y0 + (y1 - y0) * f
    lin = "".join(
        f"<Look_Angles>\n<DETECTOR_ID>{i + 1}</DETECTOR_ID>\n<PSI_X>{float(px[i])!r}</PSI_X>\n"
        f"<PSI_Y>{float(py[i])!r}</PSI_Y>\n</Look_Angles>\n"
        for i in range(len(items))
    )
    return out.replace(la, "<Look_Angles_List>\n" + lin + "</Look_Angles_List>"), items


def _spot4_with(text, times, t, polys, items, flag_first=False, bad_speeds=()):
    """A SPOT 4-style file: mission 4, no corrected attitude, two absolute AOCS samples
    + angular speeds (the cubic's derivative), the first and last detectors only."""
    first_last = [0, len(t) - 1]
    absolute = [p(t[first_last]) for p in polys]
    flags = ["Y" if flag_first else "N", "N"]
    if flag_first:
        absolute = [np.array([9.9, a[1]]) for a in absolute]  # garbage, flagged
    rates = [p.deriv()(t) for p in polys]
    sflags = ["N"] * len(t)
    for k in bad_speeds:
        sflags[k] = "Y"
        for r in rates:
            r[k] = 5.0  # garbage, flagged
    aocs = (
        "<Aocs_Attitude>\n<Angles_List>\n"
        + _angles_block("Angles", [times[i] for i in first_last], *absolute, flags)
        + "</Angles_List>\n<Angular_Speeds_List>\n"
        + _angles_block("Angular_Speeds", times, *rates, sflags)
        + "</Angular_Speeds_List>\n</Aocs_Attitude>"
    )
    out = re.sub(r"<Aocs_Attitude>.*?</Aocs_Attitude>", aocs, text, count=1, flags=re.S)
    out = re.sub(r"<Corrected_Attitudes>.*?</Corrected_Attitudes>", "", out, count=1, flags=re.S)
    out = out.replace("<MISSION_INDEX>5<", "<MISSION_INDEX>4<")
    la = re.search(r"<Look_Angles_List>.*?</Look_Angles_List>", out, re.S).group(0)
    out = out.replace(la, "<Look_Angles_List>\n" + items[0] + items[-1] + "\n</Look_Angles_List>")
    return out


@pytest.mark.parametrize("case", ["plain", "first absolute out of range", "speeds out of range"])
def test_spot1_4_attitude_and_look_angles(tmp_path, text5, case):
    block, times, t, polys = _smooth_attitude(text5)
    ref_text, items = _spot5_with(text5, block, times, t, polys)
    ref = read_dimap_v1(_write(tmp_path, ref_text, "spot5_smooth.xml"))
    kw = {
        "plain": {},
        "first absolute out of range": {"flag_first": True},
        "speeds out of range": {"bad_speeds": (3, 100, 101, 400)},
    }[case]
    path = _write(tmp_path, _spot4_with(text5, times, t, polys, items, **kw), "spot4.xml")
    assert detect_product(path) == "dimap_v1"
    p = parse_dimap_v1(path)
    assert (p.mission_index, p.attitude_source, p.detector_cols.tolist()) == (4, "aocs", [0, 299])
    sc = read_product(path)
    d = max(_max_px(ref.model, sc.model), _max_px(sc.model, ref.model, h=1000.0))
    print(f"\nSPOT 1-4 attitude ({case}) vs the same corrected attitude: {d:.2e} px")
    assert d <= 1e-3


def test_spot1_4_integration_is_exact_for_linear_rates(tmp_path, text5):
    """Trapezoidal integration of linear rates is exact: the angles are the quadratic."""
    block, times, t, _ = _smooth_attitude(text5)
    quad = [
        np.polynomial.Polynomial([1e-3, 2e-5, -3e-7]),
        np.polynomial.Polynomial([-5e-4, 1e-6, 4e-8]),
        np.polynomial.Polynomial([2e-4, -3e-6, 1e-7]),
    ]
    ref_text, items = _spot5_with(text5, block, times, t, quad)
    path = _write(tmp_path, _spot4_with(text5, times, t, quad, items), "spot4q.xml")
    p4, p5 = parse_dimap_v1(path), parse_dimap_v1(_write(tmp_path, ref_text, "spot5q.xml"))
    np.testing.assert_array_equal(p4.att_times_s, p5.att_times_s)
    for a, b in (
        (p4.yaw_rad, p5.yaw_rad),
        (p4.pitch_rad, p5.pitch_rad),
        (p4.roll_rad, p5.roll_rad),
    ):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-15)


def test_empty_corrected_block_falls_back_to_aocs(tmp_path, text5):
    text = re.sub(
        r"<Corrected_Attitude>.*?</Corrected_Attitude>",
        "<Corrected_Attitude></Corrected_Attitude>",
        text5,
        count=1,
        flags=re.S,
    )
    p = parse_dimap_v1(_write(tmp_path, text, "empty_corrected.xml"))
    assert p.attitude_source == "aocs" and p.yaw_rad.size == 578


def test_aocs_speeds_follow_the_corrected_attitude(tmp_path, text5):
    """Sign convention of the SPOT 1-4 path, checked on the SPOT 5 fixture, which has
    both: its raw AOCS angular speeds, integrated as for SPOT 1-4, move like its
    corrected yaw/pitch/roll (same signs), so both feed the same M(yaw, pitch, roll)."""
    corrected = parse_dimap_v1(SPOT5)
    text = re.sub(r"<Corrected_Attitudes>.*?</Corrected_Attitudes>", "", text5, count=1, flags=re.S)
    aocs = parse_dimap_v1(_write(tmp_path, text, "aocs.xml"))
    assert aocs.attitude_source == "aocs"
    t = corrected.att_times_s
    for name, min_corr in (("pitch_rad", 0.99), ("roll_rad", 0.95), ("yaw_rad", 0.5)):
        a = getattr(corrected, name)
        b = np.interp(t, aocs.att_times_s, getattr(aocs, name))
        da = a - np.polyval(np.polyfit(t, a, 1), t)  # the motion, without the offsets
        db = b - np.polyval(np.polyfit(t, b, 1), t)
        assert np.corrcoef(da, db)[0, 1] > min_corr, name
