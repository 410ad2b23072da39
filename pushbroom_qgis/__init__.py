"""Pushbroom Sensor: the QGIS plugin of pbsensor (UI glue only).

QGIS imports this package and calls :func:`classFactory`; everything heavy (Qt widgets,
pbsensor, numpy) is imported only then.  In the installable zip built by
``scripts/build_plugin.py`` the pbsensor core is vendored under ``ext/``: that folder is
put first on ``sys.path`` so users need no pip.  In a development checkout (no ``ext/``)
the installed ``pbsensor`` is used.
"""

import os
import sys

#: Folder holding the vendored ``pbsensor`` package in the built plugin zip.
EXT_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "ext")


def _use_vendored_core():
    """Put ``ext/`` first on ``sys.path`` when it holds the vendored pbsensor."""
    if os.path.isdir(os.path.join(EXT_DIR, "pbsensor")) and EXT_DIR not in sys.path:
        sys.path.insert(0, EXT_DIR)


_use_vendored_core()


def classFactory(iface):  # noqa: N802 (name required by QGIS)
    """Create the plugin for QGIS (lazy: imports the plugin module only now)."""
    from .plugin import PushbroomPlugin

    return PushbroomPlugin(iface)
