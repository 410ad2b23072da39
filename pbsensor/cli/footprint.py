"""``pbsensor footprint``: the scene's ground outline as RFC 7946 GeoJSON."""

from __future__ import annotations

import click

from .options import emit, output_option


@click.command(short_help="Scene footprint as GeoJSON (RFC 7946).")
@click.option("--scene", "scene_path", default=None, metavar="demo|FILE",
              help="Scene JSON file, or 'demo'.")
@click.option("--rpc", "rpc_path", default=None, metavar="FILE_OR_TIFF",
              help="An RPC instead of a scene: raster with RPC metadata, _RPC.TXT, .RPB "
                   "or vendor file (DIMAP, DigitalGlobe XML, IKONOS text).")
@click.option("--height", "height_m", type=float, default=None,
              help="Constant height (m); default the scene's reference height or the "
                   "RPC's HEIGHT_OFF.")
@click.option("--dem", "dem", default=None, metavar="DEM.TIF",
              help="Iterate every border vertex to the height of this DEM.")
@click.option("--tolerance-px", "tol_px", type=float, default=0.05, show_default=True,
              help="Largest distance (px) between the polygon and the true border.")
@output_option
def footprint(scene_path, rpc_path, height_m, dem, tol_px, output):
    """Write the footprint of a scene or an RPC as GeoJSON.

    The outline follows the outer edges of the border pixels, densified until the
    polygon stays within the tolerance of the true border; WGS84 lon/lat, a
    counter-clockwise exterior, cut at the antimeridian into a MultiPolygon, 7
    decimals, a bbox.  Properties: sensor, start/end time, rows, cols, height,
    GSD, incidence and azimuth at the scene centre.

    \b
    Examples:
      pbsensor footprint --scene demo -o demo.geojson
      pbsensor footprint --rpc image.tif --dem dem.tif
    """
    from ..errors import InputError
    from ..footprint import footprint_geojson

    if (scene_path is None) == (rpc_path is None):
        raise InputError("give exactly one of --scene or --rpc")
    if height_m is not None and dem is not None:
        raise InputError("give --height or --dem, not both")
    if not tol_px > 0:
        raise InputError(f"expected a positive tolerance, got {tol_px}", field="--tolerance-px")
    if scene_path is not None:
        from ..scene import load_scene
        source = load_scene(scene_path)
    else:
        from ..rpc_io import read_rpc
        source = read_rpc(rpc_path)
    emit(footprint_geojson(source, h=height_m, dem=dem, tol_px=tol_px), output)
