"""What the plugin remembers: the user's last choices in QgsSettings (``pbsensor/...``,
per QGIS profile) and, in the QGIS project, the current scene (pbsensor scene JSON) and
the GCP table (JSON), written as project entries (scope ``pbsensor``) whenever they
change, so saving the project saves them, opening it restores them, and a new project
starts without them."""

from __future__ import annotations

import json

from qgis.core import QgsProject, QgsSettings

SCOPE = "pbsensor"
PREFIX = "pbsensor/"


def setting(key, default=None, type_=None):
    """The stored value of ``key`` (``default`` when none; ``type_`` converts)."""
    v = QgsSettings().value(PREFIX + key, default)
    if v is None or type_ is None:
        return v
    try:
        return type_(v)
    except (TypeError, ValueError):
        return default


def set_setting(key, value):
    QgsSettings().setValue(PREFIX + key, value)


def save_scene(scene, project=None):
    """Store ``scene`` (or nothing, None) in the project."""
    from ._vendor.pbsensor.io.scene import scene_to_dict

    project = project or QgsProject.instance()
    if scene is None:
        project.removeEntry(SCOPE, "/scene")
    else:
        project.writeEntry(SCOPE, "/scene", json.dumps(scene_to_dict(scene)))


def load_scene(project=None):
    """The scene stored in the project, or None (bad JSON raises pbsensor's error)."""
    from ._vendor.pbsensor.io.scene import scene_from_dict

    project = project or QgsProject.instance()
    text, ok = project.readEntry(SCOPE, "/scene", "")
    if not ok or not text:
        return None
    return scene_from_dict(json.loads(text), path="project entry pbsensor/scene")


def save_gcps(records, project=None):
    project = project or QgsProject.instance()
    keys = ("id", "row", "col", "lon_deg", "lat_deg", "h", "enabled")
    rows = [{k: r.get(k) for k in keys} for r in records]
    project.writeEntry(SCOPE, "/gcps", json.dumps(rows))


def load_gcps(project=None):
    project = project or QgsProject.instance()
    text, ok = project.readEntry(SCOPE, "/gcps", "")
    if not ok or not text:
        return []
    rows = json.loads(text)
    return rows if isinstance(rows, list) else []
