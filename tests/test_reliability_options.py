"""Issue 13, second round: a DEM's CRS given explicitly, a degree the GCPs cannot fit,
the old ``refine --rpc`` spelling's number options, the RPC fit's grid, and numpy
warnings that never reach stderr."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest
from click.testing import CliRunner

import pbsensor
from pbsensor.cli.main import cli
from pbsensor.errors import InputError, LimitError, OptionError
from pbsensor.gis.dem import dem_height_range, dem_sampler

rasterio = pytest.importorskip("rasterio")


def _run(args, **kw):
    return CliRunner().invoke(cli, args, prog_name="pbsensor", **kw)


@pytest.fixture(scope="module")
def demo():
    return pbsensor.load_scene("demo")


def _dem(path, demo, crs, value=250.0):
    from rasterio.transform import from_origin

    lon, lat = demo.model.localize([0, demo.n_rows - 1], [0, demo.n_cols - 1], 0.0)
    w, e = float(lon.min()) - 0.3, float(lon.max()) + 0.3
    s, n = float(lat.min()) - 0.3, float(lat.max()) + 0.3
    kw = dict(driver="GTiff", width=60, height=60, count=1, dtype="float32")
    kw["transform"] = from_origin(w, n, (e - w) / 60, (n - s) / 60)
    if crs:
        kw["crs"] = crs
    z = value + np.arange(60 * 60, dtype="float32").reshape(1, 60, 60) % 7
    with rasterio.open(path, "w", **kw) as ds:
        ds.write(z)
    return str(path)


# -- 3. a DEM without CRS: its CRS given explicitly ---------------------------------


def test_dem_crs_given_for_a_dem_without_one_equals_the_dem_with_it(tmp_path, demo):
    bare = _dem(tmp_path / "bare.tif", demo, None)
    geo = _dem(tmp_path / "geo.tif", demo, "EPSG:4326")
    res = _run(["footprint", "--scene", "demo", "--dem", bare])
    assert res.exit_code == 2 and "DEM has no CRS" in res.stderr  # never guessed
    a = _run(["footprint", "--scene", "demo", "--dem", bare, "--dem-crs", "EPSG:4326"])
    b = _run(["footprint", "--scene", "demo", "--dem", geo])
    assert a.exit_code == 0 and b.exit_code == 0, (a.stderr, b.stderr)
    ga, gb = (json.loads(r.stdout)["features"][0]["geometry"] for r in (a, b))
    assert ga == gb
    # the library, both ways
    lon, lat = np.array([-149.4]), np.array([-0.2])
    ha, ia = dem_sampler(bare, dem_crs="EPSG:4326")(lon, lat)
    hb, ib = dem_sampler(geo)(lon, lat)
    assert ia[0] and ib[0] and ha[0] == hb[0]
    assert dem_height_range(demo, bare, dem_crs="EPSG:4326") == dem_height_range(demo, geo)
    with pytest.raises(InputError, match="DEM has no CRS"):
        dem_height_range(demo, bare)


def test_dem_crs_wrong_or_contradicting_is_refused(tmp_path, demo):
    bare = _dem(tmp_path / "bare.tif", demo, None)
    geo = _dem(tmp_path / "geo.tif", demo, "EPSG:4326")
    for args, words in [
        (["--dem", bare, "--dem-crs", "EPSG:999999"], "unknown CRS 'EPSG:999999'"),
        (["--dem", geo, "--dem-crs", "EPSG:32611"], "DEM has its own CRS (WGS 84)"),
        (["--dem-crs", "EPSG:4326"], "--dem-crs applies to --dem only"),
    ]:
        res = _run(["footprint", "--scene", "demo", *args])
        assert res.exit_code == 2 and words in res.stderr, (args, res.stderr)
        assert len(res.stderr.splitlines()) == 1
    # the same CRS spelled another way is no contradiction
    res = _run(["footprint", "--scene", "demo", "--dem", geo, "--dem-crs", "OGC:CRS84"])
    assert res.exit_code == 0, res.stderr


# -- 4. a degree the GCPs cannot fit ----------------------------------------------


def _gcps(path, demo, rows):
    cols = np.linspace(3000.0, 27000.0, len(rows))
    lon, lat = demo.model.localize(np.asarray(rows, float), cols, 0.0)
    path.write_text(
        "id,row,col,lon,lat,h\n"
        + "".join(
            f"g{k},{rows[k]},{cols[k]},{float(lon[k])!r},{float(lat[k])!r},0\n"
            for k in range(len(rows))
        )
    )
    return str(path)


def test_an_explicit_degree_the_gcps_cannot_fit_is_refused(tmp_path, demo):
    g = _gcps(tmp_path / "g.csv", demo, [3000.0, 12000.0, 21000.0, 32000.0])
    out = tmp_path / "out.json"
    res = _run(["refine", "--scene", "demo", "--gcp", g, "-o", str(out), "--degree", "5"])
    assert res.exit_code == 2 and len(res.stderr.splitlines()) == 1, res.stderr
    assert "a degree-5 correction needs GCPs at 6 distinct rows, 4 usable" in res.stderr
    assert res.stderr.startswith(f"Error: {g}: ") and not out.exists()
    res = _run(["refine", "--scene", "demo", "--gcp", g, "-o", str(out), "--degree", "3"])
    assert res.exit_code == 0 and res.stderr == "", res.stderr


def test_the_default_degree_is_lowered_with_one_warning_line(tmp_path, demo):
    g = _gcps(tmp_path / "g.csv", demo, [3000.0, 17000.0, 32000.0])
    out = tmp_path / "out.json"
    res = _run(["refine", "--scene", "demo", "--gcp", g, "-o", str(out)])
    assert res.exit_code == 0, res.stderr
    assert res.stderr.splitlines() == [
        "Warning: degree lowered from 3 to 2: a degree-3 correction needs GCPs at 4 "
        "distinct rows, 3 usable (--degree 2 or lower fits them)"
    ]
    assert out.exists()


# -- 5. refine --rpc (the old spelling): strict numbers ------------------------------


@pytest.mark.parametrize("value", ["1_0", "nan", "inf", "12.5 degrees north"])
def test_old_refine_rpc_spelling_has_strict_numbers(value):
    res = _run(["refine", "--rpc", "x_RPC.TXT", "--gcp", "g.csv", "--gcp-sigma-px", value])
    new = _run(["refine-rpc", "--rpc", "x_RPC.TXT", "--gcp", "g.csv", "--gcp-sigma-px", value])
    assert res.exit_code == new.exit_code == 2
    lines = res.stderr.splitlines()
    assert lines[0].startswith("Warning: pbsensor refine --rpc is deprecated")
    assert lines[1:] == new.stderr.splitlines(), (res.stderr, new.stderr)
    assert "is not a finite number" in lines[1]


# -- 7. the RPC fit's grid; numpy warnings -------------------------------------------


def test_rpc_fit_grid_is_bounded_before_any_work(demo, monkeypatch):
    with pytest.raises(LimitError, match="PBSENSOR_MAX_RPC_FIT_POINTS"):
        pbsensor.fit_rpc(demo, grid_size=(1000, 1000))
    with pytest.raises(LimitError, match="RPC fit points is more than the limit of 500000"):
        pbsensor.fit_rpc(demo, n_layers=100_000)
    with pytest.raises(OptionError, match="n_iter must be at most 100"):
        pbsensor.fit_rpc(demo, n_iter=10**9)
    monkeypatch.setenv("PBSENSOR_MAX_RPC_FIT_POINTS", "100")
    with pytest.raises(LimitError, match="limit of 100 "):
        pbsensor.fit_rpc(demo)  # the default 21 x 21 x 7 grid, past a lowered limit


def test_all_nan_trials_give_one_pbsensor_warning_line():
    for extra in ([], ["--json"]):
        res = _run(
            ["simulate", "--n-gcp", "4", "--trials", "3", "--seed", "1"]
            + extra
            + [
                "--eta-urad",
                "1e12",
            ]
        )
        assert res.exit_code == 0, res.stderr
        lines = res.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("Warning: no trial gave a finite")
        assert "All-NaN" not in res.stderr
    # the library itself raises no numpy RuntimeWarning
    from pbsensor.refine.simulate import simulate

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = simulate(n_gcp=4, trials=3, seed=1, eta_urad=1e12)
        res.summary()
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)], caught
    assert len(caught) == 1 and "no trial gave a finite" in str(caught[0].message)
