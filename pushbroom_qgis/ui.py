"""Helpers shared by the dialogs: Designer forms loaded beside their ``.py``."""

from __future__ import annotations

import os

from qgis.core import Qgis
from qgis.PyQt import uic

_HERE = os.path.dirname(os.path.abspath(__file__))


def load_form(name: str):
    """``(FormClass, BaseClass)`` of ``<name>.ui`` in the plugin folder."""
    return uic.loadUiType(os.path.join(_HERE, name + ".ui"))


def icon_path(name: str = "icon.png") -> str:
    return os.path.join(_HERE, "icons", name)


class MessagesMixin:
    """Errors and notes shown in the dialog's own ``bar`` (a QgsMessageBar)."""

    TITLE = "Pushbroom Sensor"

    def show_error(self, message: str):
        self.bar.clearWidgets()
        self.bar.pushMessage(self.TITLE, str(message), level=Qgis.Critical, duration=0)

    def show_warning(self, message: str):
        self.bar.pushMessage(self.TITLE, str(message), level=Qgis.Warning, duration=0)

    def show_info(self, message: str):
        self.bar.pushMessage(self.TITLE, str(message), level=Qgis.Info, duration=8)

    def messages(self, level=None) -> list:
        """Texts in the dialog's message bar (optionally of one ``Qgis`` level)."""
        return [it.text() for it in self.bar.items() if level is None or it.level() == level]
