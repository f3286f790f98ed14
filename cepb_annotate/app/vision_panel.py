"""The Vision tab and overlay of the browser app: Stage 1, phase 1 (Vision) on the canvas.

:class:`VisionWidgets` are the tab's widgets; :class:`VisionMode` shows a Vision trial's
photos one configuration at a time. A click on a configuration's row (or **J** / **K**,
the next / previous one) shows its photo with the labelled instance, which the app's
ordinary outline tools edit (drag, shift-click, alt-click, Delete, undo, the assist; the
session writes the edits back to the trial, :mod:`cepb_annotate.core.vision_photos`),
and the system's prediction drawn over it, dashed
(:data:`~cepb_annotate.view.vision.PREDICTION_COLOR`). The table gives every
configuration's IoU, its kind (mask or box) and the result; it and the score (formula 5),
the maximum and the timed score follow every edit, during a drag too. The numbers are
those of :func:`cepb_annotate.core.phases.score_phase_trial`, as ``cepb-annotate score``
and ``vision`` print them.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, Protocol

import viser

from cepb_annotate.app.canvas import Redrawn
from cepb_annotate.app.files import check_upload, looks_like_photo, photo_image
from cepb_annotate.app.host import AppHost
from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.errors import CepbError, FormatError
from cepb_annotate.core.model import Convention, Configurations, Prediction, VisionTrial
from cepb_annotate.core.phases import PhaseTrialReport, score_phase_trial
from cepb_annotate.core.vision_photos import photo_ids, vision_trial_of
from cepb_annotate.formats.inputs import scene_file_categories
from cepb_annotate.formats.predictions import attach_predictions, read_predictions
from cepb_annotate.view import vision as view
from cepb_annotate.view.scene import esc

Z_PREDICTION = 0.007
"""Height of the prediction's outline: above the fills and outlines (0.003-0.005), under the handles (0.01)."""
PREDICTION_WIDTH = 2.5

INTRO = (
    "Stage 1, phase 1: each object alone, once per configuration. A click on a row shows its photo "
    "(**J** next, **K** previous): the labelled outline is edited with the usual tools, the system's "
    "prediction is drawn dashed in pink. Detected when the IoU is **greater than 0.75** and the class matches."
)


NOT_NAMED = "(not named)"
"""The configuration dropdown's entry for a photo whose configuration is not named."""

PREDICTIONS_HELP = (
    "<small>A COCO results file (a JSON list of `{image_id, category_id, bbox | segmentation, score}`) "
    "replaces this trial's predictions: each photo's best-IoU prediction of its object's class, as "
    "`cepb-annotate vision` matches them. Photos are named by image id or file name, classes by Table I "
    "id or catalog name. Z undoes it.</small>"
)


def _set(widget: Any, value: Any) -> None:
    widget.value = value


@dataclass(frozen=True)
class LoadedPredictions:
    """A predictions file matched to a Vision trial: the trial with its new predictions, and what happened."""

    trial: VisionTrial
    read: int
    """Entries in the file."""
    matched: int
    """Configurations holding a prediction of their own object."""
    other: int
    """Configurations holding only a prediction of another object (a wrong class)."""
    warnings: tuple[str, ...]


def read_min_score(text: str) -> float | None:
    """The "leave out scores below" field: empty for none, else a finite number."""
    text = text.strip()
    if not text:
        return None
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise CepbError(f"the minimum score is a number (a prediction scored below it is left out), got {text!r}")
    return value


def load_predictions(trial: VisionTrial, data: bytes, *, name: str, catalog: Catalog,
                     min_score: float | None = None) -> LoadedPredictions:
    """Read a COCO results file and match it to the trial's labelled photos, as the ``vision``
    command does on a scene file (:func:`~cepb_annotate.formats.predictions.read_predictions`,
    :func:`~cepb_annotate.formats.predictions.attach_predictions`; category ids are Table I
    ids); a located :class:`~cepb_annotate.core.errors.FormatError` for a bad file."""
    records = read_predictions(data, source=name)
    match = attach_predictions([trial], records, catalog=catalog, source=name, min_score=min_score,
                               categories=scene_file_categories(catalog))
    (new,) = match.trials
    own = sum(1 for index in match.matched[0] if index is not None)
    held = sum(1 for v in new.views if v.prediction is not None)
    return LoadedPredictions(trial=new, read=len(records), matched=own, other=held - own, warnings=match.warnings)


def loaded_markdown(name: str, loaded: LoadedPredictions, unlabelled: int) -> str:
    """What a load did, for the tab (escaped)."""
    n = len(loaded.trial.views)
    lines = [f"**{esc(name)}**: {loaded.read} prediction{'s' if loaded.read != 1 else ''}; "
             f"{loaded.matched} of {n} configurations have a prediction of their object"
             + (f", {loaded.other} only one of another object" if loaded.other else "")]
    if unlabelled:
        lines.append(f"_{unlabelled} configuration{'s have' if unlabelled > 1 else ' has'} no labelled outline: "
                     "outline it, then load the predictions again._")
    lines += [f"_{esc(w)}_" for w in loaded.warnings]
    return "  \n".join(lines)


class Uploaded(Protocol):
    """What an upload gives: the file's name and bytes (viser's ``UploadedFile``)."""

    @property
    def name(self) -> str: ...

    @property
    def content(self) -> bytes: ...


class VisionWidgets:
    """The widgets of the Vision tab (create it inside the tab)."""

    def __init__(self, gui: viser.GuiApi) -> None:
        gui.add_markdown(INTRO)
        self.trial = gui.add_dropdown("Vision trial", ("(no Vision trial)",))
        self.score = gui.add_markdown("")
        self.nav = gui.add_button_group("Configuration", ("Previous (K)", "Next (J)"))
        self.shown = gui.add_markdown("")
        self.configuration = gui.add_dropdown("Its configuration", (NOT_NAMED,),
                                              hint="The pose this photo shows: a name of its object's list")
        self.new_name = gui.add_text("New configuration", "", hint="A name for the object's list (Fig. 2: "
                                     "upright, lying, flat...), then Name it")
        self.name_it = gui.add_button("Name it: this photo's configuration", color="gray")
        self.table = gui.add_html("")
        self.add_photo = gui.add_upload_button("Add a photo (one more configuration)", color="gray",
                                               mime_type="image/*",
                                               hint="A photo of one object alone in the box, in one configuration")
        with gui.add_folder("Predictions"):
            gui.add_markdown(PREDICTIONS_HELP)
            self.min_score = gui.add_text("Leave out scores below", "",
                                          hint="Your system's operating threshold; empty: every prediction counts")
            self.upload = gui.add_upload_button("Load predictions (COCO results JSON)", mime_type=".json,application/json",
                                                hint="detectron2, MMDetection, Ultralytics or BOP results")
            self.messages = gui.add_markdown("")
        # The rows' channel: a click on a row sends "go <image id> " (see view.scene.send_js).
        self.rows = gui.add_button_group("vision rows", ("go",), visible=False)
        self.rows_channel: str = self.rows._impl.uuid
        """The widget id the rows' messages are addressed to (viser 1.1.1 keeps it in ``_impl``)."""


class VisionMode:
    """Shows Vision photos and their predictions; one part of the app shell (see the module docstring)."""

    def __init__(self, app: AppHost, widgets: VisionWidgets) -> None:
        self.app = app
        self.widgets = widgets
        self._chosen = 0
        """The Vision trial the tab shows when no photo of one is shown (index among the Vision trials)."""
        self._scored: tuple[VisionTrial, Convention, Configurations, PhaseTrialReport] | None = None
        self._prediction: Redrawn[viser.LineSegmentsHandle] = Redrawn()
        self._label: viser.LabelHandle | None = None
        self._label_state: tuple[str, tuple[float, float, float]] | None = None

    # --- events ---------------------------------------------------------------------------

    def wire(self) -> None:
        w, app = self.widgets, self.app

        def by_user(fn: Any) -> Any:
            def run(event: viser.GuiEvent[Any]) -> None:
                if event.client is not None:  # assigned from Python: not the user's choice
                    fn(event)
            run.__name__ = getattr(fn, "__name__", "vision")
            return run

        w.trial.on_update(app.guard(by_user(lambda e: self.choose_trial(w.trial.value))))
        w.nav.on_click(app.guard(lambda e: self.step(-1 if w.nav.value.startswith("Previous") else 1)))
        w.rows.on_click(app.guard(lambda e: self._row(w.rows.value)))
        # the file is read outside the lock
        w.upload.on_upload(app.guard(lambda e: self.upload(e, w.upload.value), locked=False))
        w.add_photo.on_upload(app.guard(lambda e: self.add_photo(e, w.add_photo.value), locked=False))
        w.configuration.on_update(app.guard(by_user(lambda e: self.set_configuration(w.configuration.value))))
        w.name_it.on_click(app.guard(lambda e: self.name_configuration(w.new_name.value)))
        gui = app.server.gui
        for label, key, delta in (("Next Vision configuration", "J", 1), ("Previous Vision configuration", "K", -1)):
            command = gui.add_command(label, hotkey=key)  # type: ignore[arg-type]
            command.on_trigger(app.guard(functools.partial(self._step_key, delta)))

    def start(self) -> None:
        """A scene file of Vision trials only opens on its first photo (lock held)."""
        s = self.app.session
        if not s.scene_file.runs and s.vision_photo is None:
            for trial in self.trials():
                if trial.views:
                    self.go(trial.views[0].image.id)
                    return

    def upload(self, event: viser.GuiEvent[Any], uploaded: Uploaded) -> None:
        """A predictions file for the Vision trial the tab shows: read and matched (outside
        the lock, on the trial as it was), then put in as one undo step of the phases."""
        w, app = self.widgets, self.app
        name = uploaded.name
        try:
            check_upload(name, uploaded.content)
            min_score = read_min_score(w.min_score.value)
            with app.lock:
                trial, index = self._shown_trial()
            loaded = load_predictions(trial, uploaded.content, name=name, catalog=app.catalog, min_score=min_score)
            with app.lock:
                now, index = self._shown_trial()
                if now is not trial:  # edited meanwhile: match the trial as it is now
                    loaded = load_predictions(now, uploaded.content, name=name, catalog=app.catalog,
                                              min_score=min_score)
                app.session.phases.set_predictions(index, loaded.trial, name)
                unlabelled = sum(1 for v in loaded.trial.views if v.instance is None)
                w.messages.content = loaded_markdown(name, loaded, unlabelled)
                app.refresh()
        except CepbError as e:
            w.messages.content = f"**{esc(name)} was not loaded:** {esc(e)}"
            raise
        app.notify(event.client, f"Predictions from {name}",
                   f"{loaded.matched} of {len(loaded.trial.views)} configurations have a prediction of their "
                   "object; Z undoes it.", color="green", seconds=6)

    def add_photo(self, event: viser.GuiEvent[Any], uploaded: Uploaded) -> None:
        """A photo upload: one more configuration of the Vision trial the tab shows, shown at
        once to be outlined (one undo step of the phases)."""
        check_upload(uploaded.name, uploaded.content)
        if not looks_like_photo(uploaded.content):
            raise FormatError(uploaded.name, "", "not a photo (JPEG, PNG, TIFF, BMP or WebP)")
        with self.app.lock:
            trial, index = self._shown_trial()
        image = photo_image(uploaded.name, uploaded.content, 1, taken={v.image.file_name for v in trial.views})
        with self.app.lock:
            trial, index = self._shown_trial()
            self.app.session.add_vision_photo(index, image, uploaded.content)
            self.app.refresh()
        self.app.notify(event.client, "Photo added", f"{image.file_name} ({image.width} x {image.height} px): "
                        "choose its object and outline it, then name its configuration", seconds=6)

    def _shown_view(self) -> tuple[int, int]:
        """(index among the phase trials, image id) of the Vision photo shown (lock held)."""
        s = self.app.session
        if s.vision_photo is None:
            raise CepbError("show a Vision photo first: click its row")
        _, index = self._shown_trial()
        return index, s.vision_photo

    def set_configuration(self, option: str) -> None:
        index, image_id = self._shown_view()
        self.app.session.phases.set_view_configuration(index, image_id, None if option == NOT_NAMED else option)

    def name_configuration(self, typed: str) -> None:
        """A new name on the shown photo's object's list, and the photo's configuration (two undo steps)."""
        name = " ".join(typed.split())
        if not name:
            raise CepbError("type the configuration's name first (Fig. 2: upright, lying, flat...)")
        index, image_id = self._shown_view()
        s = self.app.session
        inst = s.run.instances[0] if s.run.instances else None
        if inst is None or inst.catalog_id is None:
            raise CepbError("outline the photo's object first: a configuration is one of its object's")
        names = s.scene_file.configurations.names.get(inst.catalog_id, ())
        if name not in names:
            s.phases.set_configurations(inst.catalog_id, (*names, name))
        s.phases.set_view_configuration(index, image_id, name)
        _set(self.widgets.new_name, "")

    def _shown_trial(self) -> tuple[VisionTrial, int]:
        """The Vision trial the tab shows and its index among the phase trials (lock held)."""
        k = self.trial_index()
        if k is None:
            raise CepbError("there is no Vision trial to load predictions for: open a scene file with one, or add "
                            "one in the Phases tab")
        trial = self.trials()[k]
        index = next(n for n, t in enumerate(self.app.session.scene_file.phase_trials) if t is trial)
        return trial, index

    def _step_key(self, delta: int, event: viser.CommandEvent) -> None:
        self.step(delta)

    def _row(self, message: str) -> None:
        action, _, rest = message.partition(" ")
        image_id = rest.strip()
        if action == "go" and image_id.isdigit():
            self.go(int(image_id))

    # --- which photo ----------------------------------------------------------------------

    def trials(self) -> tuple[VisionTrial, ...]:
        return self.app.session.scene_file.vision_trials

    def trial_index(self) -> int | None:
        """The Vision trial shown in the tab (index among the Vision trials), None without one."""
        s = self.app.session
        trials = self.trials()
        if not trials:
            return None
        if s.vision_photo is not None:
            k = vision_trial_of(s.scene_file, s.vision_photo)
            trial = s.scene_file.phase_trials[k] if k is not None else None
            for n, t in enumerate(trials):
                if t is trial:
                    self._chosen = n
        self._chosen = min(self._chosen, len(trials) - 1)
        return self._chosen

    def go(self, image_id: int) -> None:
        """Show a Vision photo; its labelled instance is selected (its handles show at once)."""
        s = self.app.session
        s.show_vision(image_id)
        if s.run.instances and s.selected is None:
            s.select(s.run.instances[0].uid)

    def choose_trial(self, option: str) -> None:
        options = view.trial_options(self.trials())
        if option not in options or not self.trials():
            return
        self._chosen = options.index(option)
        ids = photo_ids(self.trials()[self._chosen])
        if ids:
            self.go(ids[0])

    def step(self, delta: int) -> None:
        """The next (+1) or previous (-1) configuration's photo; the first when none is shown."""
        k = self.trial_index()
        if k is None:
            raise CepbError("there is no Vision trial: open a scene file with one (Files tab)")
        ids = photo_ids(self.trials()[k])
        if not ids:
            raise CepbError("this Vision trial has no photo")
        shown = self.app.session.vision_photo
        if shown not in ids:
            self.go(ids[0] if delta > 0 else ids[-1])
            return
        n = ids.index(shown) + delta
        if not 0 <= n < len(ids):
            raise CepbError(f"this is the {'last' if delta > 0 else 'first'} configuration of the trial "
                            f"({len(ids)} photos)")
        self.go(ids[n])

    # --- the tab --------------------------------------------------------------------------

    def report(self, trial: VisionTrial) -> PhaseTrialReport:
        """The trial scored (kept until it, the convention or the configuration lists change)."""
        scene = self.app.session.scene_file
        known = self._scored
        if (known is not None and known[0] is trial and known[1] == scene.convention
                and known[2] is scene.configurations):
            return known[3]
        report = score_phase_trial(trial, self.app.catalog, scene.convention, scene.configurations)
        self._scored = (trial, scene.convention, scene.configurations, report)
        return report

    def show(self) -> None:
        """Fill the tab (call with the app's lock held)."""
        w, s = self.widgets, self.app.session
        trials = self.trials()
        options = view.trial_options(trials)
        if tuple(w.trial.options) != options:
            w.trial.options = options
        k = self.trial_index()
        if w.trial.value != options[k or 0]:
            _set(w.trial, options[k or 0])
        if k is None:
            w.table.content = ""
            w.score.content = ("No Vision trial in this scene file: add one in the **Phases** tab (**Add a trial**, "
                               "phase Vision), or open a scene file that holds one in the **Files** tab "
                               "(`cepb-annotate vision LABELS --predictions PRED.json -o SCENE` makes one).")
            w.shown.content = ""
            return
        report = self.report(trials[k])
        shown = s.vision_photo
        w.table.content = view.table_html(report, shown, w.rows_channel)
        w.score.content = view.score_markdown(report)
        self._show_configuration(trials[k], shown)
        if shown is None:
            w.shown.content = "_No photo shown: click a row, or press **J**._"
        else:
            name = s.run.image.file_name
            w.shown.content = f"**{esc(name)}**: {esc(view.photo_line(report, shown))}"

    def _show_configuration(self, trial: VisionTrial, shown: int | None) -> None:
        """The shown photo's configuration and the names its object's list offers."""
        w, s = self.widgets, self.app.session
        view = next((v for v in trial.views if v.image.id == shown), None)
        inst = view.instance if view is not None else None
        names = s.scene_file.configurations.names.get(inst.catalog_id, ()) if inst and inst.catalog_id else ()
        current = view.configuration if view is not None else None
        options = (NOT_NAMED, *names, *((current,) if current and current not in names else ()))
        if tuple(w.configuration.options) != options:
            w.configuration.options = options
        value = current if current else NOT_NAMED
        if w.configuration.value != value:
            _set(w.configuration, value)
        w.configuration.disabled = w.name_it.disabled = w.new_name.disabled = inst is None

    # --- the overlay ----------------------------------------------------------------------

    def _predictions(self) -> tuple[Prediction, ...]:
        s = self.app.session
        k = vision_trial_of(s.scene_file, s.vision_photo) if s.vision_photo is not None else None
        if k is None:
            return ()
        trial = s.scene_file.phase_trials[k]
        assert isinstance(trial, VisionTrial)
        found: list[Prediction] = []
        for v in trial.views:
            if v.image.id == s.vision_photo and v.prediction is not None and all(v.prediction is not p for p in found):
                found.append(v.prediction)
        return tuple(found)

    def draw(self) -> None:
        """Draw the shown photo's prediction and its result line (call with the lock held,
        inside the app's ``atomic`` block); remove them when no Vision photo is shown."""
        s = self.app.session
        frame = self.app.drawer.frame
        predictions = self._predictions() if s.vision_photo is not None else ()

        def prediction() -> viser.LineSegmentsHandle | None:
            rings = [r for p in predictions for r in view.prediction_rings(p)]
            segments = view.dashed(rings, view.DASH_FRACTION * max(frame.width, frame.height))
            if not len(segments):
                return None
            points = frame.to_world(segments.reshape(-1, 2)).reshape(-1, 2, 3)
            return self.app.server.scene.add_line_segments(
                "/vision/prediction", points, colors=view.PREDICTION_COLOR, thickness=PREDICTION_WIDTH,
                thickness_units="screen", position=(0.0, 0.0, Z_PREDICTION))

        self._prediction.show((s.vision_photo, _Same(predictions), frame), prediction)
        trial_k = vision_trial_of(s.scene_file, s.vision_photo) if s.vision_photo is not None else None
        if trial_k is None or s.vision_photo is None:
            if self._label is not None:
                self._label.remove()
            self._label, self._label_state = None, None
            return
        trial = s.scene_file.phase_trials[trial_k]
        assert isinstance(trial, VisionTrial)
        line = view.photo_line(self.report(trial), s.vision_photo)
        outline = s.run.instances[0].outline if s.run.instances else ()
        at = view.label_point(predictions[0] if predictions else None, outline, frame.width, frame.height)
        x, y, z = (float(v) for v in frame.to_world([at], Z_PREDICTION)[0])
        position = (x, y, z)
        if self._label_state == (line, position):
            return
        self._label_state = (line, position)
        if self._label is None:
            self._label = self.app.server.scene.add_label(
                "/vision/label", line, position=position, anchor="bottom-center", font_screen_scale=0.95)
        else:
            self._label.text, self._label.position = line, position


class _Same:
    """Predictions in a drawing key, compared by identity (their regions can be large)."""

    def __init__(self, items: tuple[Prediction, ...]) -> None:
        self.items = items

    def __eq__(self, other: object) -> bool:
        return (isinstance(other, _Same) and len(self.items) == len(other.items)
                and all(x is y for x, y in zip(self.items, other.items)))

    __hash__ = None  # type: ignore[assignment]
