"""Bad or unsupported product metadata: one ProductError naming the file and the element.

The bad files are made in ``tmp_path`` by editing the real fixtures of
``shared/data/real_metadata`` (read from there, never copied into the repository).
Also the safe XML helpers of ``pbsensor.readers._xml``: no DTD/entities, size cap,
strict numbers, UTC times to the nanosecond.
"""

import re

import numpy as np
import pytest
from _shared import SHARED

from pbsensor.errors import InputError, ProductError
from pbsensor.readers import _xml, detect_product, read_dimap_v1, read_dimap_v2, read_product
from pbsensor.readers.dimap_v1 import parse_dimap_v1
from pbsensor.readers.dimap_v2 import parse_dimap_v2

REAL = SHARED / "data" / "real_metadata"
SPOT6 = REAL / "dimap_v2" / "SPOT6.XML"
SPOT5 = REAL / "dimap_v1" / "spot_example1.xml"


def _text(path):
    return path.read_bytes().decode("latin-1")


def _write(tmp_path, text, name="bad.xml"):
    p = tmp_path / name
    p.write_bytes(text.encode("latin-1"))
    return p


def _sub(text, pattern, repl, count=1, flags=re.S):
    new, n = re.subn(pattern, repl, text, count=count, flags=flags)
    assert n >= 1, f"pattern {pattern!r} not found"
    return new


def _expect(path, fn, element, message):
    """fn(path) raises one ProductError whose field ends with ``element`` and whose text
    names the file, the element and contains ``message``."""
    with pytest.raises(ProductError) as info:
        fn(path)
    err = info.value
    assert isinstance(err, InputError)
    assert err.path == str(path)
    assert err.field is not None and err.field.endswith(element), err.field
    text = str(err)
    assert str(path) in text and element in text
    assert re.search(message, text, flags=re.I), text
    assert "\n" not in text
    return err


# ---------------------------------------------------------------------- DIMAP V2
V2_CASES = {
    "ortho profile": (
        (r"<METADATA_PROFILE>S6_SENSOR<", "<METADATA_PROFILE>S6_ORTHO<"),
        "Metadata_Identification/METADATA_PROFILE",
        "ortho-rectified or projected",
    ),
    "projected profile": (
        (r"<METADATA_PROFILE>S6_SENSOR<", "<METADATA_PROFILE>PHR_PROJECTED<"),
        "METADATA_PROFILE",
        "no physical sensor model",
    ),
    "unknown profile": (
        (r"<METADATA_PROFILE>S6_SENSOR<", "<METADATA_PROFILE>XYZ_SENSOR<"),
        "METADATA_PROFILE",
        "unsupported profile 'XYZ_SENSOR'.*S6_SENSOR",
    ),
    "DIMAP version 1 in a V2 file": (
        (r'<METADATA_FORMAT version="2.12">', '<METADATA_FORMAT version="1.1">'),
        "METADATA_FORMAT",
        "expected 2.x",
    ),
    "missing ephemeris": (
        (r"<Ephemeris>.*?</Ephemeris>", ""),
        "Refined_Model/Ephemeris/Point_List",
        "missing element",
    ),
    "missing quaternions": (
        (r"<Quaternion_List>.*?</Quaternion_List>", ""),
        "Attitudes/Quaternion_List",
        "missing element",
    ),
    "missing look angles": (
        (r"<Polynomial_Look_Angles>.*?</Polynomial_Look_Angles>", ""),
        "Band_Calibration[1]/Polynomial_Look_Angles",
        "missing element",
    ),
    "missing XLOS_0": (
        (r"<XLOS_0>[^<]*</XLOS_0>", ""),
        "Polynomial_Look_Angles/XLOS_0",
        "missing element",
    ),
    "missing line period": (
        (r"<LINE_PERIOD[^>]*>[^<]*</LINE_PERIOD>", ""),
        "Time_Stamp/LINE_PERIOD",
        "missing element",
    ),
    "missing rows": (
        (r"<NROWS>25533</NROWS>", ""),
        "Raster_Dimensions/NROWS",
        "missing element",
    ),
    "two values in LOCATION_XYZ": (
        (r"(<LOCATION_XYZ unit=\"m\">)(\S+) (\S+) (\S+)<", r"\1\2 \3<"),
        "Point_List/Point[1]/LOCATION_XYZ",
        "2 values given, expected 3",
    ),
    "rows against Time_Range": (
        (r"<NROWS>25533</NROWS>", "<NROWS>51066</NROWS>"),
        "Time_Stamp/LINE_PERIOD",
        "51066 rows .* Time_Range",
    ),
    "non-monotonic ephemeris": (
        (r"<TIME>2018-09-15T18:19:26.929466Z</TIME>", "<TIME>2018-09-15T18:19:26.700000Z</TIME>"),
        "Point_List/Point[3]/TIME",
        "strictly increase",
    ),
    "non-monotonic quaternions": (
        (
            r"(<Q3>[^<]*</Q3>\s*<TIME>)2018-09-15T18:19:26.709749Z",
            r"\g<1>2018-09-15T18:19:26.600000Z",
        ),
        "Quaternion_List/Quaternion[2]/TIME",
        "strictly increase",
    ),
    "unnormalised quaternion": (
        (r"<Q0>0.4408006788225401<", "<Q0>1.4408006788225401<"),
        "Quaternion_List/Quaternion[1]",
        "quaternion norm 1.6.*expected 1",
    ),
    "NaN coefficient": (
        (r"<XLOS_1>[^<]*<", "<XLOS_1>NaN<"),
        "Polynomial_Look_Angles/XLOS_1",
        "not a plain decimal number",
    ),
    "empty coefficient": (
        (r"<XLOS_1>[^<]*<", "<XLOS_1> <"),
        "Polynomial_Look_Angles/XLOS_1",
        "empty",
    ),
    "overflowing coefficient": (
        (r"<XLOS_1>[^<]*<", "<XLOS_1>1e999<"),
        "Polynomial_Look_Angles/XLOS_1",
        "overflows",
    ),
    "hexadecimal coefficient": (
        (r"<YLOS_0>[^<]*<", "<YLOS_0>0x1p-3<"),
        "Polynomial_Look_Angles/YLOS_0",
        "not a plain decimal number",
    ),
    "infinite velocity": (
        (r"(<VELOCITY_XYZ unit=\"m/s\">)\S+", r"\1inf"),
        "Point[1]/VELOCITY_XYZ",
        "value 1: 'inf' is not a plain decimal number",
    ),
    "unknown unit": (
        (r'<LINE_PERIOD unit="microsecond">', '<LINE_PERIOD unit="fortnight">'),
        "Time_Stamp/LINE_PERIOD",
        "unknown unit 'fortnight'",
    ),
    "negative line period": (
        (r'(<LINE_PERIOD unit="microsecond">)', r"\1-"),
        "Time_Stamp/LINE_PERIOD",
        "must be positive",
    ),
    "bad UTC time": (
        (r"<START>2018-09-15T18:19:26.678361Z<", "<START>2018-13-15T18:19:26.678361Z<"),
        "Time_Range/START",
        "not a valid UTC time",
    ),
    "time that is not a time": (
        (r"<END>[^<]*<", "<END>yesterday<"),
        "Time_Range/END",
        "not a UTC time",
    ),
    "duplicated block": (
        (r"(<Time_Stamp>.*?</Time_Stamp>)", r"\1\1"),
        "Refined_Model/Time/Time_Stamp",
        "appears 2 times",
    ),
    "look angles that do not vary": (
        (r"<XLOS_1>[^<]*<", "<XLOS_1>0.0<"),
        "Polynomial_Look_Angles",
        "vary with the column",
    ),
    "wrong root": (
        (r"<(/?)Dimap_Document", r"<\1Other_Document"),
        "Other_Document",
        "expected <Dimap_Document>",
    ),
}


@pytest.mark.parametrize("case", sorted(V2_CASES))
def test_bad_dimap_v2(tmp_path, case):
    (pattern, repl), element, message = V2_CASES[case]
    flags = re.S
    count = 0 if case == "wrong root" else 1
    bad = _write(tmp_path, _sub(_text(SPOT6), pattern, repl, count=count, flags=flags))
    _expect(bad, read_dimap_v2, element, message)


def test_wrong_root_is_not_a_product(tmp_path):
    bad = _write(tmp_path, _sub(_text(SPOT6), r"<(/?)Dimap_Document", r"<\1Other_Document", 0))
    assert detect_product(bad) is None
    with pytest.raises(ProductError, match=r"not a recognised product metadata file.*DIMAP V2"):
        read_product(bad)


def test_ortho_product_is_detected_then_refused(tmp_path):
    bad = _write(tmp_path, _sub(_text(SPOT6), "S6_SENSOR", "S6_ORTHO"))
    assert detect_product(bad) == "dimap_v2"
    _expect(bad, read_product, "METADATA_PROFILE", "ortho")


def test_polynomial_quaternion_count_mismatch(tmp_path):
    block = (
        "<Polynomial_Quaternions><OFFSET>65966.0</OFFSET><SCALE>3.0</SCALE>"
        + "".join(
            f"<{k}><DEGREE>3</DEGREE><COEFFICIENTS>{c}</COEFFICIENTS></{k}>"
            for k, c in (("Q0", "1 0 0 0"), ("Q1", "0 0 0"), ("Q2", "0 0 0 0"), ("Q3", "0 0 0 0"))
        )
        + "</Polynomial_Quaternions>"
    )
    text = _sub(_text(SPOT6), r"<Quaternion_List>.*?</Quaternion_List>", block)
    text = _sub(text, "S6_SENSOR", "PHR_SENSOR")
    text = _sub(
        text, r'<LINE_PERIOD unit="microsecond">229.110269', '<LINE_PERIOD unit="ms">0.229110269'
    )
    bad = _write(tmp_path, text)
    _expect(
        bad, read_dimap_v2, "Polynomial_Quaternions/Q1/COEFFICIENTS", "3 values given, expected 4"
    )


def test_several_bands_need_a_choice(tmp_path):
    text = _text(SPOT6)
    band = re.search(r"<Band_Calibration>.*?</Band_Calibration>", text, re.S).group(0)
    text = text.replace(band, band + band.replace("<BAND_ID>P<", "<BAND_ID>B0<"))
    # equal look angles: no ambiguity, the first band
    same = _write(tmp_path, text, "same.xml")
    assert parse_dimap_v2(same).band == "P"
    other = band.replace("<BAND_ID>P<", "<BAND_ID>B0<").replace(
        "<XLOS_0>-0.02675", "<XLOS_0>-0.02676"
    )
    bad = _write(tmp_path, _text(SPOT6).replace(band, band + other))
    _expect(
        bad, parse_dimap_v2, "Band_Calibration_List", "2 bands are calibrated differently.*P, B0"
    )
    assert parse_dimap_v2(bad, band="B0").band == "B0"
    assert parse_dimap_v2(bad, band="B0").xlos[0] == -0.02676844533
    _expect(bad, lambda p: parse_dimap_v2(p, band="B9"), "Band_Calibration_List", "'B9' not found")


def test_uncovered_image_is_refused(tmp_path):
    # the ephemeris stops 1.5 s before the last row (a gap of ~12 samples)
    text = _text(SPOT6)
    points = re.findall(r"<Point>.*?</Point>", text, re.S)
    for p in points[-12:]:
        text = text.replace(p, "")
    bad = _write(tmp_path, text)
    _expect(bad, read_dimap_v2, "Ephemeris/Point_List", "do not cover the image")


# ---------------------------------------------------------------------- DIMAP v1
V1_CASES = {
    "level 2A": (
        (r"<PROCESSING_LEVEL>1A<", "<PROCESSING_LEVEL>2A<"),
        "Data_Processing/PROCESSING_LEVEL",
        "only level 1A",
    ),
    "level 1B": (
        (r"<PROCESSING_LEVEL>1A<", "<PROCESSING_LEVEL>1B<"),
        "PROCESSING_LEVEL",
        "resampled",
    ),
    "ortho profile": (
        (r"<METADATA_PROFILE>SPOTSEGMENT_1A<", "<METADATA_PROFILE>SPOTVIEW_2A<"),
        "Metadata_Id/METADATA_PROFILE",
        "no physical sensor model",
    ),
    "not SPOT": (
        (r"<METADATA_PROFILE>SPOTSEGMENT_1A<", "<METADATA_PROFILE>LANDSAT_1<"),
        "METADATA_PROFILE",
        "not a SPOT 1-5 product",
    ),
    "missing ephemeris": (
        (r"<Points>.*?</Points>", ""),
        "Data_Strip/Ephemeris/Points",
        "missing element",
    ),
    "missing attitudes": (
        (r"<Satellite_Attitudes>.*?</Satellite_Attitudes>", "<Satellite_Attitudes/>"),
        "Satellite_Attitudes/Corrected_Attitudes",
        "neither Corrected_Attitudes nor",
    ),
    "missing look angles": (
        (r"<Instrument_Look_Angles_List>.*?</Instrument_Look_Angles_List>", ""),
        "Sensor_Configuration/Instrument_Look_Angles_List",
        "missing element",
    ),
    "missing line period": (
        (r"<LINE_PERIOD>[^<]*</LINE_PERIOD>", ""),
        "Time_Stamp/LINE_PERIOD",
        "missing element",
    ),
    "detector outside NCOLS": (
        (r"<NCOLS>300</NCOLS>", "<NCOLS>200</NCOLS>"),
        "Look_Angles[300]/DETECTOR_ID",
        "outside the image's columns 1..200",
    ),
    "detectors that do not span NCOLS": (
        (r"<NCOLS>300</NCOLS>", "<NCOLS>600</NCOLS>"),
        "Instrument_Look_Angles[1]/Look_Angles_List",
        "detectors 1..300 but the image has columns 1..600",
    ),
    "non-monotonic ephemeris": (
        (r"<TIME>2008-03-04T12:29:27.000000</TIME>", "<TIME>2008-03-04T12:28:00.000000</TIME>"),
        "Points/Point[3]/TIME",
        "strictly increase",
    ),
    "non-monotonic attitude": (
        (
            r"<TIME>2008-03-04T12:31:03.331912</TIME>\s*<YAW>1.1622064463e-03",
            "<TIME>2008-03-04T12:31:03.000000</TIME><YAW>1.1622064463e-03",
        ),
        "Corrected_Attitude/Angles[2]/TIME",
        "strictly increase",
    ),
    "NaN look angle": (
        (r"<PSI_X>3.4977750140e-01<", "<PSI_X>nan<"),
        "Look_Angles[1]/PSI_X",
        "not a plain decimal",
    ),
    "overflowing line period": (
        (r"<LINE_PERIOD>[^<]*<", "<LINE_PERIOD>1e999<"),
        "Time_Stamp/LINE_PERIOD",
        "overflows",
    ),
    "repeated detector": (
        (r"<DETECTOR_ID>2</DETECTOR_ID>", "<DETECTOR_ID>1</DETECTOR_ID>"),
        "Look_Angles[2]/DETECTOR_ID",
        "strictly increase",
    ),
    "wrong root": (
        (r"<(/?)Dimap_Document", r"<\1Spot_Document"),
        "Spot_Document",
        "expected <Dimap_Document>",
    ),
}


@pytest.mark.parametrize("case", sorted(V1_CASES))
def test_bad_dimap_v1(tmp_path, case):
    (pattern, repl), element, message = V1_CASES[case]
    count = 0 if case == "wrong root" else 1
    bad = _write(tmp_path, _sub(_text(SPOT5), pattern, repl, count=count))
    _expect(bad, read_dimap_v1, element, message)


def test_level_2a_is_detected_then_refused(tmp_path):
    bad = _write(tmp_path, _sub(_text(SPOT5), r"<PROCESSING_LEVEL>1A<", "<PROCESSING_LEVEL>2A<"))
    assert detect_product(bad) == "dimap_v1"
    _expect(bad, read_product, "PROCESSING_LEVEL", "only level 1A")


def test_uncovered_attitude_is_refused(tmp_path):
    # drop the first 40 corrected attitudes (5 s): more than the 4 steps bridged
    text = _text(SPOT5)
    block = re.search(r"<Corrected_Attitude>(.*?)</Corrected_Attitude>", text, re.S).group(1)
    samples = re.findall(r"<Angles>.*?</Angles>", block, re.S)
    text = text.replace(block, "".join(samples[40:]))
    bad = _write(tmp_path, text)
    _expect(bad, read_dimap_v1, "Corrected_Attitudes/Corrected_Attitude", "do not cover the image")


# ---------------------------------------------------------------------- safe XML
def test_entities_and_doctype_are_refused(tmp_path):
    lol = (
        '<?xml version="1.0"?><!DOCTYPE d [<!ENTITY a "aaaaaaaaaa">'
        '<!ENTITY b "&a;&a;&a;&a;&a;&a;&a;&a;&a;&a;">]><Dimap_Document>&b;</Dimap_Document>'
    )
    p = _write(tmp_path, lol)
    with pytest.raises(ProductError, match="document type declaration") as info:
        _xml.parse_xml(p)
    assert info.value.path == str(p)
    assert detect_product(p) is None
    ext = '<?xml version="1.0"?><!DOCTYPE d SYSTEM "file:///etc/passwd"><d>x</d>'
    with pytest.raises(ProductError, match="document type declaration"):
        _xml.parse_xml(_write(tmp_path, ext, "ext.xml"))


def test_size_cap_and_malformed_xml(tmp_path):
    with pytest.raises(ProductError, match="larger than the 1000 bytes"):
        _xml.parse_xml(SPOT6, max_bytes=1000)
    cut = _write(tmp_path, _text(SPOT6)[:5000])
    with pytest.raises(ProductError, match="not well-formed XML.*line") as info:
        read_dimap_v2(cut)
    assert info.value.path == str(cut)
    with pytest.raises(ProductError, match="cannot read the file"):
        _xml.parse_xml(tmp_path / "missing.xml")
    with pytest.raises(ProductError, match="no such file"):
        read_product(tmp_path / "missing.xml")
    empty = _write(tmp_path, "", "empty.xml")
    assert detect_product(empty) is None
    with pytest.raises(ProductError, match="not well-formed"):
        _xml.parse_xml(empty)


@pytest.mark.parametrize(
    "text, value",
    [
        ("12", 12.0),
        (" -3.5 ", -3.5),
        ("+.5e-3", 5e-4),
        ("7.", 7.0),
        ("1E+2", 100.0),
        ("1e-999", 0.0),
    ],
)
def test_plain_numbers(text, value):
    assert _xml.parse_number(text) == value


@pytest.mark.parametrize(
    "text",
    [
        "",
        "  ",
        None,
        "nan",
        "NaN",
        "inf",
        "-Infinity",
        "1e999",
        "-1e400",
        "0x10",
        "1_000",
        "1,5",
        "١٢",
        "1.2.3",
        "e5",
        "--1",
        "1e",
        "½",
    ],
)
def test_not_plain_numbers(text):
    with pytest.raises(ValueError):
        _xml.parse_number(text)


def test_utc_times_keep_sub_microsecond_precision():
    a = _xml.parse_utc_ns("2018-09-15T18:19:26.678361Z")
    assert a == _xml.parse_utc_ns("2018-09-15 18:19:26.678361+00:00")
    assert a == _xml.parse_utc_ns("2018-09-15T18:19:26.678361")
    assert _xml.parse_utc_ns("2018-09-15T18:19:26.6783615Z") - a == 500
    assert _xml.parse_utc_ns("2018-09-15T18:19:26.67836149999Z") - a == 500  # rounded to ns
    assert _xml.parse_utc(("2018-09-15T18:19:26.678361Z")) == np.datetime64(
        "2018-09-15T18:19:26.678361", "ns"
    )
    assert _xml.format_utc_ns(a) == "2018-09-15T18:19:26.678361Z"
    assert _xml.format_utc_ns(a + 7) == "2018-09-15T18:19:26.678361007Z"
    # seconds from an epoch: integer difference first (no loss at 1e9 s since 1970)
    assert _xml.seconds_between(a + 1, a) == 1e-9
    np.testing.assert_array_equal(_xml.seconds_between(np.array([a, a + 1500]), a), [0.0, 1.5e-6])
    # across midnight and a leap day
    assert (
        _xml.parse_utc_ns("2016-03-01T00:00:00Z") - _xml.parse_utc_ns("2016-02-28T23:59:59Z")
        == 86401 * 10**9
    )


@pytest.mark.parametrize(
    "text",
    [
        "2018-09-15",
        "2018-09-15T18:19",
        "2018-02-30T00:00:00Z",
        "2018-09-15T24:00:00Z",
        "2018-09-15T18:19:26.5+02:00",
        "18:19:26",
        "",
        "2018-09-15T18:19:60Z",
    ],
)
def test_bad_utc_times(text):
    with pytest.raises(ValueError):
        _xml.parse_utc_ns(text)


def test_detection_reads_content_not_names(tmp_path):
    # the fixtures under misleading names
    for src, kind in ((SPOT6, "dimap_v2"), (SPOT5, "dimap_v1")):
        p = tmp_path / f"renamed_{kind}.txt"
        p.write_bytes(src.read_bytes())
        assert detect_product(p) == kind
    wv = REAL / "worldview" / "wv_test1.xml"
    assert detect_product(wv) == "worldview"
    imd = tmp_path / "x.dat"
    imd.write_text(
        'version = "28.4";\ngenerationTime = 2015-01-01T00:00:00.000000Z;\n'
        'productOrderId = "052254911010_01_P001";\nBEGIN_GROUP = BAND_P\n'
    )
    assert detect_product(imd) == "worldview"
    # a Pléiades Neo head (DIMAP 3.x) and a DIMAP without version
    neo = _sub(_text(SPOT6), r'<METADATA_FORMAT version="2.12">', '<METADATA_FORMAT version="3.0">')
    neo = _sub(neo, "S6_SENSOR", "PNEO_SENSOR")
    assert detect_product(_write(tmp_path, neo, "neo.xml")) == "dimap_v2"
    nover = _sub(_text(SPOT5), r"<METADATA_FORMAT version='1.1'>", "<METADATA_FORMAT>")
    assert detect_product(_write(tmp_path, nover, "nover.xml")) == "dimap_v1"
    for junk in (b"", b"\x00\x01binary", b"<html><body>x</body></html>", b"<Dimap_Document>"):
        p = tmp_path / "junk.bin"
        p.write_bytes(junk)
        assert detect_product(p) is None
    assert detect_product(tmp_path) is None  # a directory
    assert detect_product(tmp_path / "nothing") is None
    # only the head is read: a file cut after the identification is still detected
    head = _write(tmp_path, _text(SPOT6)[:2000], "head.xml")
    assert detect_product(head) == "dimap_v2"


def test_parse_only_needs_the_blocks(tmp_path):
    """The parsed arrays of both fixtures (every block the model needs)."""
    p = parse_dimap_v2(SPOT6)
    assert (p.profile, p.n_rows, p.n_cols, p.band) == ("S6_SENSOR", 25533, 25669, "P")
    assert p.line_period_s == pytest.approx(229.110269e-6, rel=1e-15)
    assert p.eph_positions.shape == (48, 3) and p.quat_wxyz.shape == (188, 4)
    assert p.eph_times_s[0] == 0.0 and p.end_s == pytest.approx(5.849644, abs=1e-12)
    assert np.ptp(np.diff(p.eph_times_s)) > 0  # uneven sample times are kept as given
    np.testing.assert_array_equal(p.xlos, [-0.02675844533, 0.0000022171403835])
    np.testing.assert_array_equal(
        p.extent[:, 2:], [[0, 0], [0, 25668], [25532, 25668], [25532, 0], [12766, 12834]]
    )
    q = parse_dimap_v1(SPOT5)
    assert (q.profile, q.mission_index, q.n_rows, q.n_cols) == ("SPOTSEGMENT_1A", 5, 96168, 300)
    assert q.attitude_source == "corrected" and q.yaw_rad.size == 578
    np.testing.assert_array_equal(q.detector_cols, np.arange(300.0))
    # row 0 at SCENE_CENTER_TIME - 48084 line periods; the epoch is it to the µs
    assert abs(q.row0_s) < 5e-7
    t_center = q.row0_s + 48084 * q.line_period_s
    assert _xml.seconds_between(_xml.parse_utc_ns("2008-03-04T12:31:39.349737"), q.epoch_ns) == (
        pytest.approx(t_center, abs=1e-9)
    )
