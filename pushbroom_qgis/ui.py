"""Helpers shared by the dialogs: Designer forms loaded beside their ``.py``, the dialog
message bar, and the guard every button/slot handler runs under."""

from __future__ import annotations

import functools
import os
import traceback

from qgis.core import Qgis, QgsMessageLog
from qgis.PyQt import uic

_HERE = os.path.dirname(os.path.abspath(__file__))
LOG_TAG = "Pushbroom Sensor"


#: the translation context of the plugin's own strings (menu, toolbar, messages)
TR_CONTEXT = "PushbroomSensor"


def tr(text: str) -> str:
    """``text`` translated (context :data:`TR_CONTEXT`; the ``.qm`` of the user's locale
    in ``i18n/`` is installed by the plugin)."""
    from qgis.PyQt.QtCore import QCoreApplication

    return QCoreApplication.translate(TR_CONTEXT, text)


def tr_noop(text: str) -> str:
    """Marks ``text`` for translation where it is defined (a table of labels); it is
    translated with :func:`tr` where it is shown."""
    return text


def install_translator():
    """Install ``i18n/pushbroom_qgis_<locale>.qm`` for QGIS's user locale, if there is
    one; returns the QTranslator (keep a reference) or None."""
    from qgis.core import QgsSettings
    from qgis.PyQt.QtCore import QCoreApplication, QTranslator

    locale = str(QgsSettings().value("locale/userLocale", "") or "")[:2]
    path = os.path.join(_HERE, "i18n", f"pushbroom_qgis_{locale}.qm")
    if not locale or not os.path.isfile(path):
        return None
    translator = QTranslator()
    if not translator.load(path):
        return None
    QCoreApplication.installTranslator(translator)
    return translator


def load_form(name: str):
    """``(FormClass, BaseClass)`` of ``<name>.ui`` in the plugin folder."""
    return uic.loadUiType(os.path.join(_HERE, name + ".ui"))


def icon_path(name: str = "icon.png") -> str:
    return os.path.join(_HERE, "icons", name)


def one_line(exc) -> str:
    """One message line for any exception: pbsensor's own text for bad input, else the
    exception type and its first line (the traceback goes to the log panel)."""
    from ._vendor.pbsensor.errors import PbsensorError

    text = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    if isinstance(exc, PbsensorError):
        return text or type(exc).__name__
    return (
        f"{type(exc).__name__}: {text} (details in the log panel, tab '{LOG_TAG}')"
        if text
        else f"{type(exc).__name__} (details in the log panel, tab '{LOG_TAG}')"
    )


def log_exception(exc):
    from ._vendor.pbsensor.errors import PbsensorError

    if not isinstance(exc, PbsensorError):
        QgsMessageLog.logMessage(
            "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)),
            LOG_TAG,
            Qgis.Critical,
        )


def guard(report: str):
    """Decorator factory: run a method so that any exception (QGIS, GDAL, pbsensor, a
    bug) is logged and becomes one error line through ``self.<report>(text)``, never a
    traceback dialog."""

    def deco(fn):
        @functools.wraps(fn)
        def wrapper(self, *args, **kwargs):
            try:
                return fn(self, *args, **kwargs)
            except Exception as exc:  # noqa: BLE001 - the UI boundary
                log_exception(exc)
                getattr(self, report)(one_line(exc))
                return None

        return wrapper

    return deco


#: dialog methods: errors go to the dialog's own message bar
guarded_slot = guard("show_error")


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


class CheckedAcceptMixin:
    """``accept`` refuses to close while ``self._problems()`` lists anything and shows
    the first problem in the message bar (dialogs whose inputs are validated as a list
    of problems; put it before the Qt base class)."""

    @guarded_slot
    def accept(self):
        problems = self._problems()
        if problems:
            self.show_error(problems[0])
            return
        remember = getattr(self, "remember", None)
        if remember is not None:  # the choices to offer next time (QgsSettings)
            remember()
        super().accept()
