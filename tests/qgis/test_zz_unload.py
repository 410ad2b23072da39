"""Runs last (file name): unloading removes the menu entries; loading again restores them."""

MENU = "&Pushbroom Sensor"
PLUGIN = "pushbroom_qgis"
ENTRIES = 8


def test_unload_removes_entries_and_reload(installed, menus):
    import qgis.utils
    from qgis.core import QgsApplication

    before = [a.text() for n, a in menus.raster_menu if n == MENU]
    removed_before = len([r for r in menus.removed if r[0] == MENU])
    assert QgsApplication.processingRegistry().providerById("pbsensor") is not None
    assert qgis.utils.unloadPlugin(PLUGIN)
    assert [a for n, a in menus.raster_menu if n == MENU] == []
    assert len([r for r in menus.removed if r[0] == MENU]) - removed_before == ENTRIES
    assert QgsApplication.processingRegistry().providerById("pbsensor") is None
    # every module of the plugin forgotten (the next load imports the files again)
    import sys

    assert not [n for n in sys.modules if n.startswith(PLUGIN)]
    assert qgis.utils.loadPlugin(PLUGIN) and qgis.utils.startPlugin(PLUGIN)
    new = qgis.utils.plugins[PLUGIN]
    assert QgsApplication.processingRegistry().providerById("pbsensor") is not None
    assert [a.text() for n, a in menus.raster_menu if n == MENU] == before
    assert new is not installed
