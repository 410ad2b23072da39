"""Scene… dialog: a sensor preset, every model parameter (unit, valid range, inline
messages), guidance inputs or explicit attitude coefficients, load/save scene JSON.

The dialog edits a pbsensor scene *document* (the dict of ``pbsensor.scene``); it returns
plain values: :meth:`SceneDialog.document` and the validated ``pbsensor.Scene`` built from
it by ``pbsensor.io.scene.scene_from_dict``.

Round trip: every part of the loaded document (name, instrument, earth, orbit, attitude,
rows, duration, start time) that the user did not edit is returned *verbatim* from the
loaded document, and an unchanged document returns the loaded scene object itself.  The
parts the dialog cannot represent (a WGS 84 Earth, a state-vector / UCL Kepler /
polynomial platform, an ``orbit_attitude`` with its rotation order, axes, boresight and
sigmas) are shown read-only with a note and kept exactly.

Ranges: at most 600 s and 2 000 000 rows.  The model tabulates its rows lazily (about
16 bytes per row; 2e6 rows: 33 MB, 0.1 s), 2e6 rows are 1400 km of ground track at
Pléiades' 0.7 m (longer than any real strip), 600 s are 4000 km.  The live summary
localizes only the scene centre with the exact (untabulated) ray, so it costs well under
a millisecond whatever the size.
"""

from __future__ import annotations

import copy
import datetime as _dt

import numpy as np
from qgis.PyQt.QtCore import QTimer
from qgis.PyQt.QtWidgets import QDialogButtonBox, QFileDialog

from ._vendor import pbsensor
from ._vendor.pbsensor.errors import PbsensorError
from ._vendor.pbsensor.io.scene import scene_from_dict, scene_to_dict
from ._vendor.pbsensor.platforms.circular import sun_synchronous_inclination_deg
from ._vendor.pbsensor.sensor.instrument import PRESETS, preset
from .fields import ERROR_STYLE, OK_STYLE, CoefficientsField, NumberField
from .ui import MessagesMixin, guarded_slot, load_form

FORM, BASE = load_form("scene_dialog")

#: Display names of the presets (others are shown by their key).
PRESET_NAMES = {"pleiades": "Pléiades", "worldview2": "WorldView-2", "cbers2b_hrc": "CBERS-2B HRC"}
CUSTOM = "custom"

#: What the read-only notes call the models the dialog cannot edit.
PLATFORM_NAMES = {
    "state_vectors": "State-vector platform",
    "ucl_kepler": "Modified UCL Kepler platform",
    "polynomial": "Polynomial platform",
}
EARTH_NAMES = {"wgs84": "WGS 84 ellipsoid"}
ATTITUDE_NAMES = {
    "orbit_attitude": "Orbit-attitude model (roll/pitch/yaw polynomials with "
    "rotation order, axes, boresight and sigmas)"
}
#: Parts of a scene document, in the order of :meth:`SceneDialog.document`.
PARTS = (
    "pbsensor_scene",
    "name",
    "instrument",
    "earth",
    "orbit",
    "attitude",
    "n_rows",
    "duration_s",
    "start_time",
    "description",
)


def _note(kind, names, part) -> str:
    model = part.get("model", "?")
    what = names.get(model, f"{kind} model '{model}'")
    extra = ""
    if model == "state_vectors" and isinstance(part.get("times_s"), list):
        t = part["times_s"]
        extra = f", {len(t)} samples, t = {min(t):g} … {max(t):g} s"
    elif model == "wgs84":
        extra = (
            f", a = {part.get('semi_major_axis_m', '?')} m, "
            f"1/f = {part.get('inverse_flattening', '?')}"
        )
    elif model == "orbit_attitude":
        extra = f", order {part.get('order', '?')}, axes {part.get('axes', '?')}"
    return f"{what} from file{extra}: not editable here (kept exactly as loaded)."


# widget prefix, document key, label, lo, hi, options
INSTRUMENT = [
    ("focalLength", "focal_length_m", "Focal length", 0, 100, dict(lo_open=True)),
    ("pixelSize", "pixel_size_m", "Pixel size", 0, 1000, dict(lo_open=True, scale=1e6)),
    ("nCols", "n_cols", "Columns", 1, 1_000_000, dict(integer=True)),
    ("dwellTime", "dwell_time_s", "Dwell time", 0, 1000, dict(lo_open=True, scale=1e3)),
    ("principalPoint", "principal_point_col", "Principal point", -1e6, 1e6, {}),
]
ORBIT = [
    ("altitude", "altitude_m", "Altitude", 100, 100_000, dict(scale=1e-3)),
    ("inclination", "inclination_deg", "Inclination", 0, 180, {}),
    ("nodeLon", "node_lon_deg", "Ascending node", -360, 360, {}),
    ("initialPosition", "initial_position_deg", "Position on orbit", -360, 360, {}),
]
EARTH = [
    ("radius", "radius_m", "Earth radius", 1000, 10_000, dict(scale=1e-3)),
    # what pbsensor accepts: any μ > 0 (the Moon's 4.9e12 too), |J2| <= 1 (physics: J2 of
    # any body is far below 1)
    ("mu", "mu", "μ", 0, None, dict(lo_open=True)),
    ("siderealDay", "sidereal_day_s", "Sidereal day", 0, 1e7, dict(lo_open=True)),
    ("j2", "j2", "J2", -1, 1, {}),
]
GUIDANCE = [
    ("roll", "roll_deg", "Roll", -44.9, 44.9, {}),
    ("pitch", "pitch_deg", "Pitch", -44.9, 44.9, {}),
    ("heading", "heading_deg", "Heading", -360, 360, {}),
    ("degree", "degree", "Degree", 0, 10, dict(integer=True)),
    ("nSamples", "n_samples", "Samples", 2, 10_000, dict(integer=True)),
    ("h0", "h0", "Scene height", -1000, 10_000, {}),
]
#: Largest acquisition the dialog builds (see the module docstring).
MAX_DURATION_S = 600.0
MAX_ROWS = 2_000_000
ACQUISITION = [
    ("duration", "duration_s", "Duration", 0, MAX_DURATION_S, dict(lo_open=True)),
    ("nRows", "n_rows", "Rows", 1, MAX_ROWS, dict(integer=True)),
]
COEFFS = [
    ("rollCoeffs", "roll", "Roll coefficients"),
    ("pitchCoeffs", "pitch", "Pitch coefficients"),
    ("yawCoeffs", "yaw", "Yaw coefficients"),
]


class SceneDialog(MessagesMixin, BASE, FORM):
    """Edit a scene.  ``exec_()``/``show()``; on accept, :meth:`scene` is the new scene."""

    def __init__(self, scene=None, parent=None):
        super().__init__(parent)
        self.setupUi(self)
        self._scene = None
        self._passthrough = {}  # parts of the document this dialog cannot edit
        self._source_doc, self._source_scene, self._shown = {}, None, {}
        self._product = False
        self._loading = False
        self.fields = {}
        for group in (INSTRUMENT, ORBIT, EARTH, GUIDANCE, ACQUISITION):
            for prefix, _key, name, lo, hi, opts in group:
                self.fields[prefix] = NumberField(
                    getattr(self, prefix + "Edit"),
                    getattr(self, prefix + "Msg"),
                    name,
                    lo,
                    hi,
                    on_change=self._changed,
                    **opts,
                )
        for prefix, _key, name in COEFFS:
            self.fields[prefix] = CoefficientsField(
                getattr(self, prefix + "Edit"),
                getattr(self, prefix + "Msg"),
                name,
                on_change=self._changed,
            )
        self.fields["nSamples"].extra_check = self._check_samples
        self.fields["nRows"].extra_check = self._check_rows
        self.startTimeEdit.textChanged.connect(self._validate_start_time)
        self.startTimeEdit.textChanged.connect(self._changed)
        self.nameEdit.textChanged.connect(self._changed)

        self.presetCombo.clear()
        for key in PRESETS:
            self.presetCombo.addItem(PRESET_NAMES.get(key, key), key)
        self.presetCombo.addItem("Custom instrument", CUSTOM)
        self.presetCombo.activated.connect(self._preset_chosen)
        self.sunSyncCheck.toggled.connect(self._sun_sync_toggled)
        self.guidanceRadio.toggled.connect(self._attitude_mode_changed)
        self.durationEdit.textEdited.connect(self._rows_from_duration)
        self.dwellTimeEdit.textEdited.connect(self._rows_from_duration)
        self.altitudeEdit.textChanged.connect(self._update_sun_sync)
        self.loadButton.clicked.connect(lambda: self.load_file())
        self.saveButton.clicked.connect(lambda: self.save_file())
        self.buttonBox.accepted.connect(self.accept)

        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(250)
        self._timer.timeout.connect(self._update_summary)

        if scene is None:
            scene = pbsensor.load_scene("demo")
        self.set_document(scene_to_dict(scene), scene=scene)

    # -- document <-> widgets ---------------------------------------------------
    def set_document(self, doc: dict, scene=None):
        """Show a scene document (as written by ``pbsensor.io.scene.scene_to_dict``).

        ``scene`` is the scene it describes (built from ``doc`` when not given): it is
        what :meth:`build_scene` returns while nothing is edited."""
        doc = copy.deepcopy(doc)
        if scene is None:
            scene = scene_from_dict(doc, path="<Scene dialog>")
        self._source_doc = copy.deepcopy(doc)
        self._source_scene = scene
        # a vendor product's model (DIMAP, WorldView...: its own camera and attitude, no
        # IPOL instrument): shown as far as the form can, kept exactly, not editable
        self._product = getattr(scene.model, "instrument", None) is None
        self._shown = {}
        self._passthrough = {}
        self._loading = True
        try:
            self._fill(doc)
        finally:
            self._loading = False
        # what the widgets give back untouched: a part equal to it was not edited
        self._shown = self._widget_parts()
        self._changed()

    def _fill(self, doc):
        self.nameEdit.setText(str(doc.get("name", "")))
        ins = doc.get("instrument", {})
        if "preset" in ins:
            key = preset(ins["preset"])["instrument"].name
            vals = preset(key)["instrument"].to_dict()
            vals.update({k: v for k, v in ins.items() if k not in ("preset", "name")})
        else:
            key = ins.get("name") if ins.get("name") in PRESETS else CUSTOM
            vals = ins
        self._select_preset(key)
        for prefix, dkey, *_ in INSTRUMENT:
            self.fields[prefix].set_value(vals.get(dkey))
        self._instrument_name = ins.get("name", key if key != CUSTOM else "")

        earth = doc.get("earth") or {"model": "sphere"}
        is_sphere = earth.get("model", "sphere") == "sphere"
        ref = pbsensor.SphericalEarth().to_dict()
        for prefix, dkey, *_ in EARTH:
            self.fields[prefix].set_value(earth.get(dkey, ref.get(dkey)) if is_sphere else None)
        self._set_group_editable(
            self.earthGroup, self.earthNote, is_sphere, earth, "earth", EARTH_NAMES
        )

        orbit = doc.get("orbit", {})
        is_circ = orbit.get("model", "circular") == "circular"
        self.sunSyncCheck.setChecked(bool(orbit.get("sun_synchronous", False)))
        for prefix, dkey, *_ in ORBIT:
            self.fields[prefix].set_value(
                orbit.get(dkey, 0.0 if "lon" in dkey or "position" in dkey else None)
                if is_circ
                else None
            )
        self._set_group_editable(
            self.orbitGroup, self.orbitNote, is_circ, orbit, "orbit", PLATFORM_NAMES
        )
        self._update_sun_sync()

        att = doc.get("attitude", {})
        g = att.get("guidance")
        editable_att = "model" not in att
        defaults = {"degree": 3, "n_samples": 20, "h0": 0.0}
        if g is not None:
            for prefix, dkey, *_ in GUIDANCE:
                self.fields[prefix].set_value(g.get(dkey, defaults.get(dkey)))
            for prefix, _k, _n in COEFFS:
                self.fields[prefix].edit.setText("")
            self.guidanceRadio.setChecked(True)
        else:
            for prefix, dkey, *_ in COEFFS:
                self.fields[prefix].set_value(att.get(dkey, [0.0]))
            for prefix, dkey, *_ in GUIDANCE:
                self.fields[prefix].set_value(defaults.get(dkey, 0.0))
            self.coeffRadio.setChecked(True)
        self._set_group_editable(
            self.attitudeGroup, self.attitudeNote, editable_att, att, "attitude", ATTITUDE_NAMES
        )
        self._attitude_mode_changed()

        self.fields["duration"].set_value(doc.get("duration_s"))
        self.fields["nRows"].set_value(doc.get("n_rows"))
        if doc.get("n_rows") is None and doc.get("duration_s") is not None:
            self._rows_from_duration()
        self.startTimeEdit.setText(doc.get("start_time") or "")
        self._validate_start_time()
        for f in self.fields.values():  # read-only groups show no "required" message
            f.validate()

    def _set_group_editable(self, group, note, editable, part, name, names):
        group.setEnabled(editable)
        if group.property("editableTitle") is None:
            group.setProperty("editableTitle", group.title())
        title = group.property("editableTitle")
        group.setTitle(
            title if editable else f"{title.split(' (')[0]} ({part.get('model', '?')}, read-only)"
        )
        if not editable:
            self._passthrough[name] = copy.deepcopy(part)
            text = _note(name, names, part)
            note.setText(text)
            group.setToolTip(text)
        else:
            note.setText("")
            group.setToolTip("")
        note.setVisible(not editable)

    def read_only_notes(self) -> dict:
        """part -> the note shown for each part kept read-only from the loaded file."""
        return {
            k: w.text()
            for k, w in (
                ("earth", self.earthNote),
                ("orbit", self.orbitNote),
                ("attitude", self.attitudeNote),
            )
            if w.text()
        }

    def _widget_parts(self) -> dict:
        """Each part of the document as the widgets give it (parts with an invalid field
        are missing)."""
        out = {"pbsensor_scene": 1, "name": self.nameEdit.text().strip()}
        builders = (
            ("instrument", self._instrument_part),
            ("earth", self._earth_part),
            ("orbit", self._orbit_part),
            ("attitude", self._attitude_part),
        )
        for key, fn in builders:
            try:
                out[key] = fn()
            except ValueError:
                pass
        for p, key in (("nRows", "n_rows"), ("duration", "duration_s")):
            try:
                out[key] = self.fields[p].value()
            except ValueError:
                pass
        start = self.startTimeEdit.text().strip()
        if start:
            out["start_time"] = start
        return out

    def _instrument_part(self):
        vals = {dkey: self.fields[p].value() for p, dkey, *_ in INSTRUMENT}
        key = self.presetCombo.currentData()
        if key != CUSTOM and preset(key)["instrument"] == pbsensor.Instrument(**vals, name=key):
            return {"preset": key}
        part = dict(vals)
        name = key if key != CUSTOM else self._instrument_name
        if name:
            part["name"] = name
        return part

    def _earth_part(self):
        if "earth" in self._passthrough:
            return copy.deepcopy(self._passthrough["earth"])
        return {"model": "sphere", **{dkey: self.fields[p].value() for p, dkey, *_ in EARTH}}

    def _orbit_part(self):
        if "orbit" in self._passthrough:
            return copy.deepcopy(self._passthrough["orbit"])
        orbit = {"model": "circular"}
        for p, dkey, *_ in ORBIT:
            if dkey == "inclination_deg" and self.sunSyncCheck.isChecked():
                orbit["sun_synchronous"] = True
                continue
            orbit[dkey] = self.fields[p].value()
        return orbit

    def _attitude_part(self):
        if "attitude" in self._passthrough:
            return copy.deepcopy(self._passthrough["attitude"])
        if self.guidanceRadio.isChecked():
            return {"guidance": {dkey: self.fields[p].value() for p, dkey, *_ in GUIDANCE}}
        return {dkey: self.fields[p].value() for p, dkey, _n in COEFFS}

    def document(self) -> dict:
        """The scene document of the widgets (raises ValueError naming a bad field).

        Every part equal to what the loaded document showed is the loaded part itself
        (so a loaded file round-trips exactly); edited parts are rebuilt."""
        errors = self.field_errors()
        if errors:
            raise ValueError(errors[0])
        parts = self._widget_parts()
        src = self._source_doc
        doc = {}
        for key in PARTS:
            if (
                key in parts
                and key in self._shown
                and parts[key] == self._shown[key]
                and key in src
            ):
                doc[key] = copy.deepcopy(src[key])
            elif key in parts:
                doc[key] = parts[key]
            elif key == "description" and key in src:
                doc[key] = copy.deepcopy(src[key])
        return doc

    def is_modified(self) -> bool:
        """True when the widgets describe another document than the loaded one."""
        try:
            return self.document() != self._source_doc
        except ValueError:
            return True

    def build_scene(self):
        """The pbsensor Scene of the widgets (raises ValueError or SceneError): the
        loaded scene itself while nothing is edited."""
        if getattr(self, "_product", False):
            return self._source_scene
        doc = self.document()
        if doc == self._source_doc:
            return self._source_scene
        return scene_from_dict(doc, path="<Scene dialog>")

    def scene(self):
        """The scene accepted by the user (None before a successful accept)."""
        return self._scene

    # -- validation -----------------------------------------------------------
    def _active_fields(self):
        for p, f in self.fields.items():
            if f.edit.isEnabled():
                yield p, f

    def field_errors(self) -> list:
        """Messages of every invalid field (empty when the form is valid; a vendor
        product's model is kept as loaded, so its form has none)."""
        if getattr(self, "_product", False):
            return []
        errs = [f.error() for _p, f in self._active_fields()]
        st = self._start_time_error()
        return [e for e in errs if e] + ([st] if st else [])

    def _check_samples(self, n):
        deg = self.fields["degree"]
        if deg.error() is None and deg.text() and n < deg.value() + 1:
            return "Samples: must be at least degree + 1"
        return None

    def _check_rows(self, n_rows):
        dur, dt = self.fields["duration"], self.fields["dwellTime"]
        if dur.error() is None and dt.error() is None and dur.text() and dt.text():
            if abs(n_rows * dt.value() - dur.value()) > dt.value():
                return (
                    f"Rows: {n_rows} rows of {dt.text()} ms do not last {dur.text()} s "
                    "(edit the duration to update the rows)"
                )
        return None

    def _start_time_error(self):
        t = self.startTimeEdit.text().strip()
        if not t:
            return None
        try:
            v = _dt.datetime.fromisoformat(t.replace("Z", "+00:00"))
        except ValueError:
            return f"Start time: '{t}' is not an ISO 8601 time (e.g. 2015-07-11T10:00:00Z)"
        if v.tzinfo is not None and v.utcoffset() != _dt.timedelta(0):
            return "Start time: must be UTC (suffix Z)"
        return None

    def _validate_start_time(self, *_):
        err = self._start_time_error()
        self.startTimeMsg.setText(err.split(": ", 1)[-1] if err else "optional, UTC")
        self.startTimeMsg.setStyleSheet(ERROR_STYLE if err else OK_STYLE)

    @guarded_slot
    def _changed(self, *_):
        if getattr(self, "_loading", False):
            return
        for p in ("nSamples", "nRows"):  # depend on other fields
            self.fields[p].validate()
        ok = not self.field_errors()
        self.buttonBox.button(QDialogButtonBox.Ok).setEnabled(ok)
        self.saveButton.setEnabled(ok)
        key = self.presetCombo.currentData()
        if key and key != CUSTOM:
            src = preset(key)["source"]
            try:
                vals = {dkey: self.fields[p].value() for p, dkey, *_ in INSTRUMENT}
                same = preset(key)["instrument"] == pbsensor.Instrument(**vals, name=key)
            except ValueError:
                same = False
            self.presetSourceLabel.setText(
                ("" if same else "Modified from the preset. ") + "Preset source: " + src
            )
        else:
            self.presetSourceLabel.setText("Custom instrument.")
        self._timer.start()

    @guarded_slot
    def _update_summary(self):
        try:
            scene = self.build_scene()
            text = (
                f"{scene.n_rows} rows × {scene.n_cols} columns, {scene.duration_s:g} s. "
                + centre_text(scene)
            )
            if self.read_only_notes():
                text += " Parts kept from the file are shown read-only."
            self.summaryLabel.setStyleSheet(OK_STYLE)
        except (ValueError, PbsensorError) as exc:
            text = str(exc)
            self.summaryLabel.setStyleSheet(ERROR_STYLE)
        self.summaryLabel.setText(text)

    # -- reactions --------------------------------------------------------------
    def _select_preset(self, key):
        i = self.presetCombo.findData(key)
        self.presetCombo.setCurrentIndex(i if i >= 0 else self.presetCombo.findData(CUSTOM))

    @guarded_slot
    def _preset_chosen(self, _index=None):
        key = self.presetCombo.currentData()
        if key == CUSTOM:
            self._changed()
            return
        p = preset(key)
        vals = p["instrument"].to_dict()
        for prefix, dkey, *_ in INSTRUMENT:
            self.fields[prefix].set_value(vals[dkey])
        if "orbit" not in self._passthrough:
            self.fields["altitude"].set_value(p["altitude_m"])
            if not self.sunSyncCheck.isChecked():
                self.fields["inclination"].set_value(p["inclination_deg"])
        self._rows_from_duration()
        self._changed()

    @guarded_slot
    def _rows_from_duration(self, *_):
        dur, dt = self.fields["duration"], self.fields["dwellTime"]
        if dur.error() is None and dt.error() is None and dur.text() and dt.text():
            self.fields["nRows"].set_value(max(1, int(round(dur.value() / dt.value()))))

    @guarded_slot
    def _sun_sync_toggled(self, on):
        self.inclinationEdit.setEnabled(not on)
        self._update_sun_sync()
        self._changed()

    def _update_sun_sync(self, *_):
        if not self.sunSyncCheck.isChecked():
            self.fields["inclination"].validate()
            return
        alt, r = self.fields["altitude"], self.fields["radius"]
        try:
            if "earth" in self._passthrough:
                earth = self._source_scene.model.earth
            else:
                earth = pbsensor.SphericalEarth(
                    r.value(),
                    self.fields["mu"].value(),
                    self.fields["siderealDay"].value(),
                    self.fields["j2"].value(),
                )
            inc = sun_synchronous_inclination_deg(alt.value(), earth)
            self.inclinationEdit.setText(f"{inc:.6f}")
            self.inclinationMsg.setText("sun-synchronous (computed)")
            self.inclinationMsg.setStyleSheet(OK_STYLE)
        except (ValueError, TypeError) as exc:
            self.inclinationEdit.setText("")
            self.inclinationMsg.setText(str(exc).split(": ", 1)[-1])
            self.inclinationMsg.setStyleSheet(ERROR_STYLE)

    @guarded_slot
    def _attitude_mode_changed(self, *_):
        guid = self.guidanceRadio.isChecked()
        if not guid and any(self.fields[p].error() for p, *_ in COEFFS):
            # start the explicit polynomials from the guidance attitude
            try:
                doc = self.document_with_mode(guidance=True)
                att = scene_from_dict(doc).model.attitude
                for p, dkey, _n in COEFFS:
                    self.fields[p].set_value(getattr(att, dkey))
            except (ValueError, PbsensorError):
                pass
        for p, *_ in GUIDANCE:
            self.fields[p].edit.setEnabled(guid)
            self.fields[p].validate()
        for p, *_ in COEFFS:
            self.fields[p].edit.setEnabled(not guid)
            self.fields[p].validate()
        self._changed()

    def document_with_mode(self, guidance: bool) -> dict:
        """:meth:`document` as if the guidance (True) or explicit (False) mode were chosen."""
        was = self.guidanceRadio.isChecked()
        self.guidanceRadio.blockSignals(True)
        self.coeffRadio.blockSignals(True)
        states = {p: self.fields[p].edit.isEnabled() for p in self.fields}
        try:
            (self.guidanceRadio if guidance else self.coeffRadio).setChecked(True)
            for p, *_ in GUIDANCE:
                self.fields[p].edit.setEnabled(guidance)
            for p, *_ in COEFFS:
                self.fields[p].edit.setEnabled(not guidance)
            return self.document()
        finally:
            (self.guidanceRadio if was else self.coeffRadio).setChecked(True)
            for p, en in states.items():
                self.fields[p].edit.setEnabled(en)
            self.guidanceRadio.blockSignals(False)
            self.coeffRadio.blockSignals(False)

    # -- files and accept -------------------------------------------------------
    @guarded_slot
    def load_file(self, path=None) -> bool:
        """Load a scene into the form: a pbsensor scene JSON, or whatever
        ``pbsensor.load_scene`` reads (product metadata files, e.g. DIMAP / WorldView
        XML, once the core reads them); errors go to the dialog's message bar."""
        if path is None:
            path, _ = QFileDialog.getOpenFileName(
                self,
                self.tr("Load scene or product"),
                "",
                self.tr("Scenes and products (*.json *.xml *.XML *.dim *.DIM);;All files (*)"),
            )
            if not path:
                return False
        try:
            scene = pbsensor.load_scene(path)
        except PbsensorError as exc:
            self.show_error(exc)
            return False
        self.set_document(scene_to_dict(scene), scene=scene)
        self.bar.clearWidgets()
        self.show_info(f"Loaded {path}")
        if self._product:
            self.show_warning(
                self.tr(
                    "A vendor product's sensor model (its own camera, attitude and line "
                    "timing): it is used exactly as read; this form cannot edit it."
                )
            )
        return True

    @guarded_slot
    def save_file(self, path=None) -> bool:
        """Validate the form and save it as a scene JSON file."""
        try:
            scene = self.build_scene()
        except (ValueError, PbsensorError) as exc:
            self.show_error(exc)
            return False
        if path is None:
            path, _ = QFileDialog.getSaveFileName(
                self, "Save scene", "", "pbsensor scenes (*.json)"
            )
            if not path:
                return False
        try:
            pbsensor.save_scene(scene, path)
        except OSError as exc:
            self.show_error(f"{path}: cannot write: {exc.strerror or exc}")
            return False
        self.show_info(f"Saved {path}")
        return True

    @guarded_slot
    def accept(self):
        try:
            self._scene = self.build_scene()
        except (ValueError, PbsensorError) as exc:
            self.show_error(exc)
            return
        super().accept()


def centre_text(scene) -> str:
    """Where the scene centre is at h = 0, from one exact ray (no row table)."""
    m = scene.model
    S, u = m.ray(np.array([scene.n_rows / 2.0]), np.array([scene.n_cols / 2.0]), exact=True)
    X, status = m.earth.intersect(S.T, u.T, 0.0)
    if int(np.asarray(status).ravel()[0]) != 0:
        return "The ray of the scene centre misses the Earth."
    lon, lat = m.earth.surface_lonlat_deg(X, 0.0)
    lon, lat = float(np.ravel(lon)[0]), float(np.ravel(lat)[0])
    return f"Scene centre at h = 0: {lon:.5f}°, {lat:.5f}°."
