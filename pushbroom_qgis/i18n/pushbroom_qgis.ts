<?xml version="1.0" encoding="utf-8"?>
<!DOCTYPE TS>
<TS version="2.1">
<context>
    <name>FootprintDialog</name>
    <message>
        <source>Pushbroom Sensor — Footprint</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Ground</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Constant height</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>0</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Height above the Earth model (m)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>m</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>DEM layer</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Raster layer of heights above the Earth model (m)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Border tolerance</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Largest distance (px) between the true curved image border and the polygon (segments are bisected until it holds)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>px</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Output</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Layer name</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Footprint</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Temporary (memory) layer</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>GeoPackage</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Zoom to the footprint</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>GcpDialog</name>
    <message>
        <source>Pick on the map, heights, CRS, .points</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>from the file</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Pick GCP on the map</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Click the image point on the raw image layer (pixel coordinates), then the ground point on any layer; the GCP is added to the table</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Fill missing heights from DEM</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Import .points…</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Export .points…</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>CRS of a file without one</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Raw image layer</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>DEM for heights</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Pushbroom Sensor — Ground control points</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Load ground control points</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Point layer</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>id</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>row</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>col</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>h (m)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Height field; empty: the point's Z, else 0</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Load from layer</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>GCP file</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>CSV (id,row,col,lon_deg,lat_deg,h), Shapefile or GeoPackage point layer</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Load file</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Add row</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Remove selected</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Export CSV…</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Export GeoPackage…</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Add as layer</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>PushbroomProcessing</name>
    <message>
        <source>Pushbroom sensor model</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Cancelled.</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Scene JSON</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>or an RPC (raster or RPC text file)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Height (m; empty: the scene's reference height)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>DEM</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Border tolerance (px)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Footprint</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Give a scene or an RPC, not both.</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Give a scene (SCENE) or an RPC (RPC).</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Image points</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Row field</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Column field</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Height field (m)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Height (m) without a height field or DEM</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Ground points</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Method</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Attitude accuracy eta (µrad)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Polynomial degree</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Refined scene</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>GCP residuals</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>RPC (raster or RPC text file)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Correction</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Refined RPC</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Also write into this GeoTIFF (the scene's image)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>RPC file</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Node spacing (px)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Open the lon/lat grid</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Geolocation VRT</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Raw image</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Resolution (target CRS units; 0: the scene's GSD)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Target CRS (empty: UTM zone of the scene)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Resampling</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Output nodata value</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Cloud Optimized GeoTIFF</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Orthoimage</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Give a scene (SCENE) or an RPC (RPC): the raw image has no RPC ({})</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Warping with GDAL…</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Pushbroom Sensor</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Pushbroom Sensor (pbsensor {})</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>PushbroomSensor</name>
    <message>
        <source>Scene…</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Define the scene: sensor preset, orbit, attitude</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Footprint</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Add the footprint of the current scene as a polygon layer</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>GCP table…</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Ground control points: load, edit, residuals, export</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Refine attitude</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Refine the attitude of the current scene from the enabled GCPs</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Undo scene change</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Restore the scene as it was before the last refinement or Scene… edit</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Export RPC…</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Fit an RPC to the current scene and write it into a raster or an _RPC.TXT file</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Orthorectify…</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Orthorectify the raw image of the current scene (Processing dialog)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Help</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The plugin's help page</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>No scene yet: open Raster ▸ Pushbroom Sensor ▸ Scene… and define one first.</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Scene unchanged.</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The DEM layer is no longer in the project.</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>A refinement is already running.</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>No enabled GCP in the table.</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Refinement cancelled: the scene is unchanged.</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Refinement discarded: the scene was changed while it ran.</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Nothing to undo.</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Undone: the previous scene is current again.</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The Processing algorithm pbsensor:orthorectify is not available.</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>RefineDialog</name>
    <message>
        <source>Vendor RPC (instead of the scene's attitude)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Refine a vendor RPC with these GCPs</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>RPC or raster (*_RPC.TXT *.TXT *.txt *.RPB *.rpb *.XML *.xml *.tif *.TIF);;All files (*)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>shift (2 parameters, ≥ 1 GCP)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>affine (6 parameters, ≥ 3 GCPs)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>RPC text (*_RPC.TXT *.TXT *.txt)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Vendor RPC</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Correction</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Refined RPC file</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Choose the vendor RPC (a raster with RPC metadata or an RPC file)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Choose the refined RPC file</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Pushbroom Sensor — Refine attitude</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Method</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Attitude bound η</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Bound on the correction of each angle over the scene (pointwise/global)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>µrad</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Correction degree</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Degree of the correction polynomials</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>RpcDialog</name>
    <message>
        <source>Pushbroom Sensor — Export RPC</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Fit</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Lowest height</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Lowest ground height of the scene above the Earth model</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>m</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Highest height</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Highest ground height of the scene above the Earth model</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Write the RPC</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Into a raster (GDAL metadata)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>As an _RPC.TXT file</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Add the raster to the project, warped on the fly with the RPC</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>SceneDialog</name>
    <message>
        <source>Load scene or product</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Scenes and products (*.json *.xml *.XML *.dim *.DIM);;All files (*)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>A vendor product's sensor model (its own camera, attitude and line timing): it is used exactly as read; this form cannot edit it.</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Pushbroom Sensor — Scene</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Sensor preset</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Fill the instrument and orbit from a sensor preset</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Load scene…</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Scene name</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Save scene…</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Instrument</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Focal length f</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Focal length of the telescope (m)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>m</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Pixel size w</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Detector pitch (µm)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>µm</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Columns (detectors)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Number of detectors of the array = image columns</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>px</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Dwell time δt</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Line period: time between two image rows (ms)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>ms</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Principal point column y0</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Column of the principal point (default: n_cols / 2)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Orbit (circular)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Sun-synchronous (inclination from J2 and altitude)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Altitude a</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Flying altitude above the Earth model (km)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>km</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Inclination i</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Inclination of the orbital plane</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>°</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Ascending node λ0</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Longitude of the ascending node at t = 0</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Position on orbit α0</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Angular position on the orbit at row 0, from the ascending node</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Earth (sphere)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Radius R</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Radius of the spherical Earth (km)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Gravitational parameter μ</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>G M of the Earth</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>m³/s²</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Sidereal day</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Rotation period of the Earth</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>s</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>J2</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Oblateness coefficient (used for sun-synchronous inclinations)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Attitude</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Guidance: initial pointing and ground heading (IPOL Algorithm 5)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Roll Ψx</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Initial pointing: across-track tilt of the optical axis</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Pitch Ψy</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Initial pointing: along-track tilt of the optical axis</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Ground heading γ</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Direction of the scan on the ground, clockwise from North</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Polynomial degree</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Degree of the fitted roll/pitch/yaw polynomials</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Attitude samples</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Number of attitude samples fitted (≥ degree + 1)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Scene height h0</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Rough height of the scene above the Earth model</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Explicit attitude polynomials (camera in the local orbital frame)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Roll φ(t)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Comma-separated coefficients in increasing powers of t (s from row 0)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>rad, rad/s, …</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Pitch ψ(t)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Yaw ω(t)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Acquisition</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Duration Δt</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Acquisition duration</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Rows</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Number of image rows (the default is duration / dwell time)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Start time (UTC)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Optional UTC time of row 0, e.g. 2015-07-11T10:00:00Z</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>ISO 8601</source>
        <translation type="unfinished"></translation>
    </message>
</context>
</TS>
