"""Runs last (file name): unloading removes the menu entries; loading again restores them."""

MENU = "&Pushbroom Sensor"
PLUGIN = "pushbroom_qgis"
ENTRIES = 6


def test_unload_removes_entries_and_reload(installed, menus):
    import qgis.utils

    before = [a.text() for n, a in menus.raster_menu if n == MENU]
    assert qgis.utils.unloadPlugin(PLUGIN)
    assert [a for n, a in menus.raster_menu if n == MENU] == []
    assert len([r for r in menus.removed if r[0] == MENU]) == ENTRIES
    assert qgis.utils.loadPlugin(PLUGIN) and qgis.utils.startPlugin(PLUGIN)
    new = qgis.utils.plugins[PLUGIN]
    assert [a.text() for n, a in menus.raster_menu if n == MENU] == before
    assert new is not installed
