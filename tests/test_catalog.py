"""STAC catalogs on Dask (pbsensor.catalog): the same Items from a LocalCluster of worker
processes as from the serial run, failures reported per product, Items that pystac
reads back and that validate against the official STAC JSON schemas (offline copies in
tests/data/stac_schemas), and the out-of-core grids."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

pystac = pytest.importorskip("pystac")
jsonschema = pytest.importorskip("jsonschema")
referencing = pytest.importorskip("referencing")
pytest.importorskip("dask.distributed")

from click.testing import CliRunner  # noqa: E402

import pbsensor  # noqa: E402
from pbsensor.catalog import (  # noqa: E402
    build_catalog,
    geolocation_arrays,
    localize_dask,
    product_item,
    write_zarr,
)
from pbsensor.cli.main import cli  # noqa: E402

SCHEMAS = Path(__file__).parent / "data" / "stac_schemas"
SHARED = Path(os.environ.get("PBSENSOR_SHARED", "/work/shared"))
VENDOR_RPC = sorted((SHARED / "data" / "vendor_rpc").glob("rpc_*"))
#: the real product metadata (WorldView ISD, DIMAP V2, DIMAP v1), read from ../shared
REAL_PRODUCTS = sorted((SHARED / "data" / "real_metadata").glob("*/*.[xX][mM][lL]"))
N_SYNTHETIC = 200


def _registry():
    resources = []
    for p in SCHEMAS.rglob("*.json"):
        doc = json.loads(p.read_text())
        uri = doc["$id"].rstrip("#")
        resources.append((uri, referencing.Resource.from_contents(doc)))
    return referencing.Registry().with_resources(resources)


REGISTRY = _registry()


def _validator(uri):
    schema = REGISTRY.contents(uri.rstrip("#"))
    return jsonschema.Draft7Validator(schema, registry=REGISTRY)


ITEM_SCHEMA = "https://schemas.stacspec.org/v1.0.0/item-spec/json-schema/item.json"
CATALOG_SCHEMA = "https://schemas.stacspec.org/v1.0.0/catalog-spec/json-schema/catalog.json"


def _validate_item(d):
    _validator(ITEM_SCHEMA).validate(d)
    for ext in d.get("stac_extensions", []):
        _validator(ext).validate(d)


def _scene_doc(i):
    return {
        "pbsensor_scene": 1,
        "name": f"synthetic-{i:03d}",
        "instrument": {"preset": ["pleiades", "worldview2", "cbers2b_hrc"][i % 3]},
        "orbit": {
            "model": "circular",
            "node_lon_deg": -170.0 + 1.7 * i,
            "initial_position_deg": (37.0 * i) % 360.0,
        },
        "attitude": {
            "guidance": {
                "roll_deg": -20.0 + (i % 41),
                "pitch_deg": -10.0 + (i % 21),
                "heading_deg": (13.0 * i) % 360.0,
            }
        },
        "duration_s": 0.3,
        "start_time": f"2015-07-{1 + i % 28:02d}T10:{i % 60:02d}:00Z",
    }


@pytest.fixture(scope="module")
def products(tmp_path_factory):
    d = tmp_path_factory.mktemp("products")
    paths = []
    for i in range(N_SYNTHETIC):
        p = d / f"scene_{i:03d}.json"
        p.write_text(json.dumps(_scene_doc(i)))
        paths.append(str(p))
    broken = d / "broken.json"
    doc = _scene_doc(999)
    doc["instrument"] = {"preset": "no-such-camera"}
    broken.write_text(json.dumps(doc))
    return paths, str(broken)


@pytest.fixture(scope="module")
def serial_and_cluster(products, tmp_path_factory):
    paths, broken = products
    inputs = paths[:100] + [broken] + paths[100:] + [str(p) for p in VENDOR_RPC]
    inputs += [str(p) for p in REAL_PRODUCTS]
    out_s = tmp_path_factory.mktemp("serial")
    out_c = tmp_path_factory.mktemp("cluster")
    serial = build_catalog(inputs, out_s, rpc=False, scheduler="serial")
    seen = []
    cluster = build_catalog(
        inputs,
        out_c,
        rpc=False,
        scheduler="processes",
        n_workers=2,
        progress=lambda done, total: seen.append((done, total)),
    )
    return inputs, serial, cluster, seen, broken


def test_cluster_gives_the_same_items_as_the_serial_run(serial_and_cluster):
    inputs, serial, cluster, seen, _ = serial_and_cluster
    assert cluster.scheduler == "processes" and cluster.n_workers == 2
    assert len(serial.items) == len(inputs) - 1
    assert cluster.items == serial.items
    assert seen[-1] == (len(inputs), len(inputs)) and len(seen) == len(inputs)
    ids = [d["id"] for d in serial.items]
    assert len(set(ids)) == len(ids)


def test_a_broken_product_is_one_line_and_does_not_stop_the_batch(serial_and_cluster):
    _, serial, cluster, _, broken = serial_and_cluster
    assert serial.failures == cluster.failures
    assert len(serial.failures) == 1
    line = serial.failures[0]
    assert line.startswith(broken) and line.count(broken) == 1
    assert "\n" not in line and "preset" in line


def test_items_read_back_with_pystac_and_validate_offline(serial_and_cluster):
    _, _, cluster, _, _ = serial_and_cluster
    cat = pystac.Catalog.from_file(str(cluster.catalog_path))
    _validator(CATALOG_SCHEMA).validate(json.loads(Path(cluster.catalog_path).read_text()))
    items = list(cat.get_items(recursive=True))
    assert len(items) == len(cluster.items)
    by_id = {d["id"]: d for d in cluster.items}
    n_sat = 0
    for it in items:
        d = json.loads(Path(it.get_self_href()).read_text())
        _validate_item(d)
        src = by_id[it.id]
        assert d["geometry"] == src["geometry"] and d["bbox"] == src["bbox"]
        assert it.properties["view:incidence_angle"] == src["properties"]["view:incidence_angle"]
        n_sat += "sat:orbit_state" in d["properties"]
    # physical models (synthetic scenes and real products): sat; RPC files: view only
    assert n_sat == N_SYNTHETIC + len(REAL_PRODUCTS)


def test_real_products_are_catalogued(serial_and_cluster):
    """Each real product is one Item: its sensor, its own acquisition time, a footprint
    around the model's own scene centre."""
    assert len(REAL_PRODUCTS) == 6
    _, serial, _, _, _ = serial_and_cluster
    by_id = {d["id"]: d for d in serial.items}
    for p in REAL_PRODUCTS:
        d = by_id[p.stem]
        scene = pbsensor.load_scene(p)
        assert d["properties"]["datetime"].startswith(scene.start_time[:19])
        assert d["properties"]["instruments"] == [scene.sensor]
        lon, lat = scene.model.localize(0.5 * (scene.n_rows - 1), 0.5 * (scene.n_cols - 1), 0.0)
        w, s_, e, n = d["bbox"]
        assert w < lon < e and s_ < lat < n


def test_schemas_reject_a_bad_item(serial_and_cluster):
    """The offline validation can fail: a bad view angle and a missing geometry."""
    d = json.loads(json.dumps(serial_and_cluster[1].items[0]))
    d["properties"]["view:incidence_angle"] = 120.0
    with pytest.raises(jsonschema.ValidationError):
        _validate_item(d)
    d = json.loads(json.dumps(serial_and_cluster[1].items[0]))
    del d["geometry"]
    with pytest.raises(jsonschema.ValidationError):
        _validate_item(d)


def test_item_values_against_the_library(products, demo):
    paths, _ = products
    d = product_item(paths[5], rpc=False)
    scene = pbsensor.load_scene(paths[5])
    inc, az, gr, gc = pbsensor.gis.angles.view_angles(
        scene.model, 0.5 * (scene.n_rows - 1), 0.5 * (scene.n_cols - 1), 0.0
    )
    p = d["properties"]
    assert p["view:incidence_angle"] == pytest.approx(inc, abs=1e-5)
    assert p["view:azimuth"] == pytest.approx((az + 180.0) % 360.0, abs=1e-5)
    assert p["gsd"] == pytest.approx(0.5 * (gr + gc), abs=1e-4)
    assert p["start_datetime"].startswith("2015-07-06T10:05:00")
    fp = pbsensor.gis.footprint.footprint_feature(scene)
    assert d["geometry"] == fp["geometry"]
    # orbit state from the satellite's velocity
    t = np.array([0.1, 0.2])
    S, _ = scene.model.orbit.state(t, scene.model.earth)
    assert p["sat:orbit_state"] == ("ascending" if S[1, 2] > S[0, 2] else "descending")


def test_rpc_assets_are_written_and_read_back(tmp_path, products):
    paths, _ = products
    res = build_catalog(paths[:2] + ["demo"], tmp_path / "cat", scheduler="threads", n_workers=2)
    assert not res.failures and res.scheduler == "threads"
    cat = pystac.Catalog.from_file(str(res.catalog_path))
    items = {it.id: it for it in cat.get_items(recursive=True)}
    assert set(items) == {"scene_000", "scene_001", "demo"}
    for it in items.values():
        href = it.assets["rpc"].get_absolute_href()
        rpc = pbsensor.io.rpc_files.read_rpc(href)
        assert it.properties["pbsensor:rpc_fit_max_error_px"] < 1e-3
        scene = pbsensor.load_scene(it.assets["metadata"].get_absolute_href())
        lon, lat = scene.model.localize(100.0, 200.0, 0.0)
        r, c = rpc.project(lon, lat, 0.0)
        assert abs(r - 100.0) < 1e-3 and abs(c - 200.0) < 1e-3
        _validate_item(json.loads(Path(it.get_self_href()).read_text()))


def test_bad_scheduler_is_an_option_error(tmp_path):
    with pytest.raises(pbsensor.errors.OptionError, match="scheduler"):
        build_catalog(["demo"], tmp_path, scheduler="cloud")


def test_cli_catalog_reports_failures_and_writes_the_rest(tmp_path, products):
    paths, broken = products
    out = tmp_path / "catalog"
    r = CliRunner().invoke(
        cli,
        ["catalog", paths[0], broken, paths[1], "-o", str(out), "--scheduler", "threads"]
        + ["--no-rpc", "--workers", "2"],
    )
    # the others are written; one FAILED line per bad product, one warning line
    assert r.exit_code == 0, r.output
    failed = [ln for ln in r.stdout.splitlines() if ln.startswith("FAILED")]
    assert len(failed) == 1 and broken in failed[0]
    assert "2 of 3 products" in r.stdout
    assert r.stderr.strip().splitlines() == ["Warning: 1 of 3 products failed (listed above)"]
    cat = pystac.Catalog.from_file(str(out / "catalog.json"))
    assert sorted(it.id for it in cat.get_items(recursive=True)) == ["scene_000", "scene_001"]
    # an existing folder is never written into; --strict writes nothing on any failure
    r = CliRunner().invoke(cli, ["catalog", "demo", "-o", str(out), "--scheduler", "serial"])
    assert r.exit_code == 2 and "exists already" in r.stderr
    strict = tmp_path / "strict"
    r = CliRunner().invoke(
        cli,
        ["catalog", paths[0], broken, "-o", str(strict), "--scheduler", "serial", "--strict"]
        + ["--no-rpc"],
    )
    assert r.exit_code == 2 and "--strict" in r.stderr and not strict.exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".strict-tmp-")]
    r = CliRunner().invoke(cli, ["catalog", "demo", "-o", str(out), "--scheduler", "nowhere"])
    assert r.exit_code == 2 and "scheduler" in r.output


def test_localize_dask_equals_localize(demo):
    import dask.array as da

    m = demo.model
    rng = np.random.default_rng(4)
    row = rng.uniform(0, demo.n_rows - 1, (300, 40))
    col = rng.uniform(0, demo.n_cols - 1, (300, 40))
    lon, lat, st = localize_dask(m, da.from_array(row, chunks=(64, 16)), col, 120.0)
    import dask

    lo, la, s = dask.compute(lon, lat, st)
    ref = m.localize(row, col, 120.0, return_status=True)
    np.testing.assert_array_equal(lo, ref[0])
    np.testing.assert_array_equal(la, ref[1])
    np.testing.assert_array_equal(s, ref[2])


def test_geolocation_arrays_to_zarr_and_cog(tmp_path):
    zarr = pytest.importorskip("zarr")
    rasterio = pytest.importorskip("rasterio")
    from pbsensor.catalog import write_cog

    rpc, _ = pbsensor.fit_rpc(pbsensor.load_scene("demo"))
    small = rpc.replace(n_rows=300, n_cols=250)
    lon, lat, st = geolocation_arrays(small, chunks=128)
    write_zarr(tmp_path / "g.zarr", lon, lat, st)
    g = zarr.open_group(str(tmp_path / "g.zarr"), mode="r")
    rows, cols = np.meshgrid(np.arange(300.0), np.arange(250.0), indexing="ij")
    ref = small.localize(rows, cols, small.height_off)
    np.testing.assert_array_equal(g["lon_deg"][:], ref[0])
    np.testing.assert_array_equal(g["lat_deg"][:], ref[1])
    assert not g["status"][:].any()
    write_cog(tmp_path / "g.tif", lon, lat, blocksize=128)
    with rasterio.Env(), pytest.warns(rasterio.errors.NotGeoreferencedWarning):
        ds = rasterio.open(tmp_path / "g.tif")
    with ds:
        assert ds.count == 2 and ds.shape == (300, 250)
        np.testing.assert_array_equal(ds.read(1), ref[0])
        np.testing.assert_array_equal(ds.read(2), ref[1])


def test_a_scheduler_address_is_used(products, serial_and_cluster):
    """``scheduler="tcp://..."``: the Items of a running cluster reached by its address."""
    from dask.distributed import LocalCluster

    paths, _ = products
    with LocalCluster(
        n_workers=1, processes=False, protocol="tcp", dashboard_address=None
    ) as cluster:
        addr = cluster.scheduler_address
        assert addr.startswith("tcp://") or addr.startswith("inproc://")
        if not addr.startswith("tcp://"):
            pytest.skip("the local cluster has no TCP address here")
        res = build_catalog(paths[:5], None, rpc=False, scheduler=addr)
    assert res.scheduler == addr and not res.failures
    serial = serial_and_cluster[1]
    by_id = {d["id"]: d for d in serial.items}
    assert res.items == [by_id[d["id"]] for d in res.items]


def test_groups_cover_every_product_once():
    from pbsensor.catalog.build import _MAX_PER_TASK, _TASKS_PER_WORKER, _groups

    for total, workers in ((1, 2), (7, 2), (213, 2), (240, 2), (10_000, 2), (10_000, 16), (5, 64)):
        gs = _groups(total, workers)
        covered = [i for g in gs for i in range(g.start, g.stop)]
        assert covered == list(range(total))
        assert all(0 < g.stop - g.start <= _MAX_PER_TASK for g in gs)
        assert len(gs) <= max(workers * _TASKS_PER_WORKER, -(-total // _MAX_PER_TASK))
        if total >= workers * _TASKS_PER_WORKER:
            assert len(gs) >= workers * _TASKS_PER_WORKER // 2  # the load still balances
