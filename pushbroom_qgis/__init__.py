"""Pushbroom Sensor: the QGIS plugin of pbsensor (UI glue only).

QGIS imports this package and calls :func:`classFactory`; everything heavy (Qt widgets,
pbsensor, numpy) is imported only then.  The pbsensor core is the plugin's own
subpackage ``pushbroom_qgis._vendor.pbsensor`` (see :mod:`._vendor`): nothing is put on
``sys.path``, so the plugin never shadows another pbsensor and an upgrade loads the new
core.  For ``qgis_process`` and the Processing Toolbox the plugin also has a Processing
provider (``initProcessing``, id ``pbsensor``; :mod:`.processing_provider`).
"""


def classFactory(iface):  # noqa: N802 (name required by QGIS)
    """Create the plugin for QGIS (lazy: imports the plugin module only now)."""
    from .plugin import PushbroomPlugin

    return PushbroomPlugin(iface)
