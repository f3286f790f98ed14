"""The Phases tab's trials: adding a trial of any phase, and recording a Picking trial in its grid.

:class:`PhaseTrialWidgets` are the widgets (made inside the Phases tab by
:class:`~cepb_annotate.app.phases.PhasesPanel`); :class:`PhaseTrialEditor` is the part of
the shell that wires them to the session (``session.phases``, each edit one undo step of
the phases' history) and shows the chosen trial.

- **Add a trial**: the phase (any of the six) and the subset. A Vision, Picking or
  UnknownPicking trial is added at once (a Picking trial with its whole grid: the
  subset's objects, UnknownPicking the generalization items, x the five positions x each
  object's configurations); a final phase test (Clutter, UnknownClutter, Sequential)
  starts from its photo: the upload adds the trial with its stage and subset.
- **The grid** (:func:`cepb_annotate.view.picking.grid_html`): the keys are handled on the
  page; an outcome key sends ``outcome <trial>:<attempt> <outcome>`` and a focused cell
  ``focus <trial>:<attempt> `` to a hidden channel. Under the grid, the focused attempt's
  outcome, time and note, the trial's subset and elapsed time, the configuration lists,
  and the trial's numbers (formula 5), live.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import viser

from cepb_annotate.app.files import check_upload, looks_like_photo, parse_seconds, photo_image
from cepb_annotate.app.host import AppHost
from cepb_annotate.app.widgets import ShownText, set_options, set_value
from cepb_annotate.core.errors import CepbError, FormatError
from cepb_annotate.core.model import (
    CONFIGURATION_EXAMPLES,
    PHASE_NAME,
    PHASE_TEXT,
    PHASES,
    POSITIONS,
    PhaseTrial,
    PickingTrial,
    STAGES,
)
from cepb_annotate.core.phases import expected_objects, score_phase_trial
from cepb_annotate.core.picking import allowed_outcomes, missing_cells
from cepb_annotate.formats.images import photo_size
from cepb_annotate.view import picking as view
from cepb_annotate.view import text
from cepb_annotate.view.scene import esc, outcome_choice

Event = viser.GuiEvent[Any]

NONE = "(no phase trial yet)"
NO_OUTCOME = outcome_choice(None)


def phase_options() -> tuple[str, ...]:
    """The phases, in the benchmark's order, as the add-trial list names them."""
    return tuple(PHASE_TEXT[p] for p in PHASES)


def phase_from_option(option: str) -> str:
    return next(p for p in PHASES if PHASE_TEXT[p] == option)


def _put(handle: object, name: str, value: object) -> None:
    """Set a widget's property only when it changes (viser sends every assignment to every tab)."""
    if getattr(handle, name) != value:
        setattr(handle, name, value)


class PhaseTrialWidgets:
    """The widgets of the Phases tab's trials, made in the current GUI container."""

    def __init__(self, gui: viser.GuiApi) -> None:
        with gui.add_folder("Add a trial"):
            self.add_phase = gui.add_dropdown("Phase", phase_options(), initial_value=PHASE_TEXT["picking"])
            self.add_subset = gui.add_dropdown("Subset", text.SUBSET_OPTIONS, initial_value="1")
            self.add = gui.add_button("Add the trial", color="teal",
                                      hint="A Picking trial gets its grid: the subset's objects x positions x configurations")
            self.add_photo = gui.add_upload_button("Add a final-test trial: its starting photo", disabled=True,
                                                   color="gray",
                                                   hint="Clutter, UnknownClutter and Sequential start from the photo of the box")
            self.add_note = gui.add_markdown("")
        with gui.add_folder("Vision and Picking trials"):
            self.trial = gui.add_dropdown("Phase trial", (NONE,))
            self.legend = gui.add_markdown("")
            self.grid = gui.add_html("")
            self.all_placed = gui.add_button("Every attempt without an outcome: placed", color="gray",
                                             hint="Then mark the failures in the grid; one undo step")
            self.attempt = gui.add_markdown("")
            self.outcome = gui.add_dropdown("Outcome", (NO_OUTCOME,), hint="The focused attempt's outcome")
            self.time = gui.add_text("Time of the attempt (s)", "", hint="Optional; empty = not measured")
            self.note = gui.add_text("Note", "", hint="Anything worth keeping about the attempt")
            self.numbers = gui.add_html("")
            self.subset = gui.add_dropdown("Subset of the trial", text.SUBSET_OPTIONS)
            self.elapsed = gui.add_text("Elapsed time of the trial (s)", "",
                                        hint="The whole trial's time; empty: the attempts' times add up")
            with gui.add_folder("Configurations", expand_by_default=False):
                gui.add_markdown("<small>The poses each object is tested in (Fig. 2 of the paper), separated by "
                                 "commas, until the benchmark's list is imported. For example: "
                                 + esc("; ".join(f"{k}: {', '.join(v[:4])}" for k, v in CONFIGURATION_EXAMPLES.items()))
                                 + ".</small>")
                self.conf_object = gui.add_dropdown("Object", ("(no object)",))
                self.conf_names = gui.add_text("Its configurations", "", hint="Names separated by commas")
                self.complete = gui.add_button("Complete the grid", color="gray",
                                               hint="Add the attempts the configurations named since call for")
            self.remove = gui.add_button("Remove this phase trial…", color="red",
                                         hint="Asks first; Z brings it back")
            # The grid's cells send "outcome <trial>:<attempt> <outcome>" and "focus <trial>:<attempt> " here.
            self.channel = gui.add_button_group("grid", ("grid",), visible=False)
            self.channel_id: str = self.channel._impl.uuid
            """The widget id the cells' messages are addressed to (viser 1.1.1 keeps it in ``_impl``)."""


class PhaseTrialEditor:
    """State and events of the Phases tab's trials (one per app)."""

    def __init__(self, app: AppHost, widgets: PhaseTrialWidgets) -> None:
        self.app = app
        self.w = widgets
        self.index: int | None = None
        """The phase trial shown (an index into ``scene_file.phase_trials``)."""
        self.cursor: tuple[int, int] | None = None
        """The focused cell of the shown trial's grid (row, column)."""
        self._text = ShownText().put
        """What each text field was last given: rewritten only when that changes (never over typing)."""
        self._choices: dict[str, int] = {}
        self._numbers_of: tuple[tuple[object, ...], str] | None = None
        self._grid_of: tuple[PhaseTrial, int, str] | None = None
        """The shown trial's numbers and grid, with what they were made from."""
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="cepb-grid")
        """Applies the grid's messages one after another, in the order they arrived."""

    def wire(self) -> None:
        w, app = self.w, self.app

        def changed(handle: viser.GuiInputHandle[Any], fn: Callable[[Event], object], *, locked: bool = True) -> None:
            def by_user(event: Event) -> None:
                if event.client is not None:  # assigning a widget from Python calls it too: skip
                    fn(event)

            handle.on_update(app.guard(by_user, locked=locked))

        changed(w.add_phase, lambda e: self._phase_chosen())
        w.add.on_click(app.guard(lambda e: self._add(e.client)))
        w.add_photo.on_upload(app.guard(lambda e: self._add_photo(e, w.add_photo.value), locked=False))
        changed(w.trial, lambda e: self._choose(w.trial.value))
        async def arrived(event: Event) -> None:
            # Read the message now, on viser's event loop: the channel holds only the newest
            # one, and a key pressed right after would overwrite it before a worker thread
            # ran. One worker applies them in the order they were sent.
            if event.client is None:
                return  # the value assigned from Python (viser calls the callbacks then too)
            message = w.channel.value
            self._worker.submit(app.guard(lambda e: self._message(message)), event)

        w.channel.on_click(arrived)
        changed(w.outcome, lambda e: self._set_outcome(w.outcome.value))
        changed(w.time, lambda e: self._typed("time", e, w.time.value), locked=False)
        changed(w.note, lambda e: self._typed("note", e, w.note.value), locked=False)
        changed(w.elapsed, lambda e: self._typed("elapsed", e, w.elapsed.value), locked=False)
        changed(w.conf_names, lambda e: self._typed("configurations", e, w.conf_names.value), locked=False)
        changed(w.subset, lambda e: self._set_subset(w.subset.value))
        changed(w.conf_object, lambda e: self.show())
        w.complete.on_click(app.guard(lambda e: self._complete(e.client)))
        w.all_placed.on_click(app.guard(lambda e: self._all_placed()))
        w.remove.on_click(app.guard(lambda e: self._confirm_remove(e.client)))

    # --- adding -------------------------------------------------------------------------

    def _phase_chosen(self) -> None:
        """Stage 2's phases take the generalization items: their subset is 2."""
        if phase_from_option(self.w.add_phase.value) in ("unknown_picking", "unknown_clutter"):
            set_value(self.w.add_subset, "2")
        self._show_add()

    def _show_add(self) -> None:
        phase = phase_from_option(self.w.add_phase.value)
        final = phase in STAGES
        # viser 1.1.1 shows an upload button whatever its ``visible``: both stay, one disabled.
        _put(self.w.add, "disabled", final)
        _put(self.w.add_photo, "disabled", not final)
        _put(self.w.add, "color", "gray" if final else "teal")
        _put(self.w.add_photo, "color", "teal" if final else "gray")
        note = ("A final phase test starts from the photo of the box: upload it, then outline it in the Annotate tab."
                if final else "UnknownPicking tries the generalization items (subset 2)." if phase == "unknown_picking"
                else "")
        _put(self.w.add_note, 'content', note)

    def _add(self, client: viser.ClientHandle | None) -> None:
        phase = phase_from_option(self.w.add_phase.value)
        subset = text.subset_from_option(self.w.add_subset.value)
        s = self.app.session
        self.index = s.phases.add_trial(phase, subset)
        self.cursor = None
        trial = s.phases.trial(self.index)
        size = f"{len(trial.attempts)} attempts" if isinstance(trial, PickingTrial) else "no photo yet"
        self.app.notify(client, f"{s.phases.title(self.index)} added", f"{size}; Z takes it back", seconds=5)

    def _add_photo(self, event: Event, uploaded: viser.UploadedFile) -> None:
        """A final phase test's trial from its photo, with the phase and subset chosen."""
        check_upload(uploaded.name, uploaded.content)
        if not looks_like_photo(uploaded.content):
            raise FormatError(uploaded.name, "", "not a photo (JPEG, PNG, TIFF, BMP or WebP)")
        photo_size(uploaded.content, name=uploaded.name)
        with self.app.lock:
            phase = phase_from_option(self.w.add_phase.value)
            subset = text.subset_from_option(self.w.add_subset.value)
            s = self.app.session
            runs = s.scene_file.runs
            image = photo_image(uploaded.name, uploaded.content, max((r.image.id for r in runs), default=0) + 1,
                                taken={r.image.file_name for r in runs})
            s.add_run(image, uploaded.content)
            s.set_stage(phase)
            if subset is not None:
                s.set_subset(subset)
            self.app.refresh()
        self.app.notify(event.client, f"{PHASE_NAME[phase]} trial added",
                        f"{image.file_name}: outline it in the Annotate tab", seconds=6)

    # --- choosing and the grid's messages ------------------------------------------------

    def _options(self) -> tuple[str, ...]:
        s = self.app.session
        trials = s.phases.trials
        if not trials:
            return (NONE,)
        out = []
        for k, trial in enumerate(trials):
            size = (f"{len(trial.attempts)} attempts" if isinstance(trial, PickingTrial)
                    else f"{len(trial.views)} photos")
            subset = f"subset {trial.subset}" if trial.subset is not None else "no subset"
            out.append(f"{k + 1}: {s.phases.title(k)} · {subset} · {size}")
        return tuple(out)

    def _choose(self, option: str) -> None:
        options = self._options()
        if option in options and option != NONE:
            self.index = options.index(option)
            self.cursor = None

    def _message(self, message: str) -> None:
        """``outcome|delete|focus <trial>:<row>.<column> [<outcome>]`` from a cell of the grid."""
        action, _, rest = message.partition(" ")
        where, _, value = rest.partition(" ")
        trial_text, _, cell_text = where.partition(":")
        row_text, _, col_text = cell_text.partition(".")
        if not all(t.isdigit() for t in (trial_text, row_text, col_text)):
            return
        index, cell = int(trial_text), (int(row_text), int(col_text))
        s = self.app.session
        trials = s.phases.trials
        trial = trials[index] if index < len(trials) else None
        if not isinstance(trial, PickingTrial):
            return  # a cell of a grid already redrawn (the trial went meanwhile)
        rows = view.grid_rows(trial.attempts)
        if cell[0] >= len(rows) or cell[1] >= len(POSITIONS):
            return
        row = rows[cell[0]]
        attempt = row.cells[cell[1]]
        self.index, self.cursor = index, cell
        outcome = None if value.strip() in ("", "none") else value.strip()
        if action == "focus":
            s.phases.focus()
        elif action == "outcome" and attempt is not None:
            s.phases.set_attempt(index, attempt, outcome=outcome)
        elif action == "outcome" and outcome is not None:
            s.phases.add_attempt(index, row.catalog_id, POSITIONS[cell[1]], row.configuration, outcome)
        elif action == "delete" and attempt is not None:
            s.phases.remove_attempt(index, attempt)
        self.show()

    def _attempt_at_cursor(self) -> int | None:
        """The attempt of the focused cell (None: no cell, or an empty one)."""
        if self.index is None or self.cursor is None:
            return None
        trial = self.app.session.phases.trials[self.index]
        if not isinstance(trial, PickingTrial):
            return None
        rows = view.grid_rows(trial.attempts)
        r, c = self.cursor
        return rows[r].cells[c] if r < len(rows) else None

    def _need_attempt(self) -> tuple[int, int]:
        attempt = self._attempt_at_cursor()
        if self.index is None or attempt is None:
            raise CepbError("click an attempt of the grid first")
        return self.index, attempt

    def _set_outcome(self, option: str) -> None:
        index, attempt = self._need_attempt()
        trial = self.app.session.phases.picking(index)
        outcome = next((o for o in allowed_outcomes(trial.phase) if outcome_choice(o) == option), None)
        self.app.session.phases.set_attempt(index, attempt, outcome=outcome)

    def _typed(self, field: str, event: Event, value: str) -> None:
        """A text field: applied once the typing pauses, to the trial (and attempt) it was typed for."""
        with self.app.lock:
            index, attempt = self.index, self._attempt_at_cursor()
            object_id = self._choices.get(self.w.conf_object.value)
        phases = self.app.session.phases

        def apply() -> None:
            if field == "configurations":
                if object_id is None:
                    raise CepbError("choose the object whose configurations you name first")
                phases.set_configurations(object_id, value)
                return
            if index is None:
                raise CepbError("add or choose a phase trial first")
            if field == "elapsed":
                phases.set_elapsed(index, parse_seconds(value))
                return
            if attempt is None:
                raise CepbError("click an attempt of the grid first")
            if field == "time":
                phases.set_attempt(index, attempt, time_s=parse_seconds(value))
            else:
                phases.set_attempt(index, attempt, note=value)

        self.app.after_typing(f"phase {field}", event, apply)

    def _set_subset(self, option: str) -> None:
        if self.index is None:
            raise CepbError("add or choose a phase trial first")
        self.app.session.phases.set_subset(self.index, text.subset_from_option(option))

    def _all_placed(self) -> None:
        if self.index is None:
            raise CepbError("add or choose a Picking trial first")
        trial = self.app.session.phases.picking(self.index)
        todo = {k: "placed" for k, a in enumerate(trial.attempts) if a.outcome is None}
        if todo:
            self.app.session.phases.set_outcomes(self.index, todo, f"{len(todo)} attempts placed")

    def _complete(self, client: viser.ClientHandle | None) -> None:
        if self.index is None:
            raise CepbError("add or choose a Picking trial first")
        added = self.app.session.phases.complete_grid(self.index)
        self.app.notify(client, "Grid completed" if added else "The grid is complete",
                        f"{added} attempt(s) added" if added else "every cell has its attempt", seconds=4)

    def _confirm_remove(self, client: viser.ClientHandle | None) -> None:
        if client is None or self.index is None:
            return
        s = self.app.session
        index, trial = self.index, s.phases.trial(self.index)
        title = s.phases.title(index)
        with client.gui.add_modal(f"Remove {title}?") as modal:
            client.gui.add_markdown(f"{esc(title)} leaves the scene file. Z brings it back.")
            remove = client.gui.add_button("Remove the trial", color="red")
            keep = client.gui.add_button("Keep it", color="gray")

        def do_remove(_: Event) -> None:
            modal.close()
            trials = s.phases.trials
            if index < len(trials) and trials[index] is trial:
                s.phases.remove_trial(index)
                self.cursor = None

        remove.on_click(self.app.guard(do_remove))
        keep.on_click(lambda _: modal.close())

    # --- showing --------------------------------------------------------------------------


    def show(self) -> None:
        """Put the chosen phase trial into the widgets (call with the app's lock held)."""
        w, s, catalog = self.w, self.app.session, self.app.catalog
        self._show_add()
        trials = s.phases.trials
        options = self._options()
        set_options(w.trial, options)
        if not trials:
            self.index = self.cursor = None
        elif self.index is None or self.index >= len(trials):
            self.index = len(trials) - 1
        for handle in (w.outcome, w.time, w.note, w.subset, w.elapsed, w.remove, w.complete, w.conf_names,
                       w.all_placed):
            _put(handle, "disabled", self.index is None)
        if self.index is None:
            for shown in (w.grid, w.numbers, w.legend, w.attempt):
                _put(shown, "content", "")
            return
        index = self.index
        trial = trials[index]
        if w.trial.value != options[index]:
            set_value(w.trial, options[index])
        numbers = self._numbers(trial)
        _put(w.numbers, 'content', numbers)
        if w.subset.value != text.subset_option(trial.subset):
            set_value(w.subset, text.subset_option(trial.subset))
        self._text("elapsed", w.elapsed, "" if trial.elapsed_s is None else f"{trial.elapsed_s:g}", (index, trial))
        picking = isinstance(trial, PickingTrial)
        for handle in (w.outcome, w.time, w.note, w.complete, w.all_placed):
            _put(handle, "visible", picking)
        if not isinstance(trial, PickingTrial):
            self.cursor = None
            legend = ("<small>A Vision trial: its photos, labelled instances and predictions. "
                      "Its numbers are below; the <b>Vision</b> tab shows each photo with its prediction, "
                      "to outline and to load predictions.</small>")
            _put(w.legend, 'content', legend)
            _put(w.grid, "content", "")
            _put(w.attempt, "content", "")
            self._show_configurations(trial.phase, trial.subset)
            return
        legend = view.keys_legend(trial.phase)
        _put(w.legend, 'content', legend)
        if self._grid_of is None or self._grid_of[0] is not trial or self._grid_of[1] != index:
            self._grid_of = (trial, index, view.grid_html(trial, index, catalog, w.channel_id))
        _put(w.grid, "content", self._grid_of[2])
        rows = view.grid_rows(trial.attempts)
        if self.cursor is not None and self.cursor[0] >= len(rows):
            self.cursor = None
        outcomes = (NO_OUTCOME, *(outcome_choice(o) for o in allowed_outcomes(trial.phase)))
        set_options(w.outcome, outcomes)
        missing = missing_cells(trial, catalog, s.scene_file.configurations)
        label = f"Complete the grid ({missing} missing)" if missing else "Complete the grid"
        _put(w.complete, "label", label)
        self._show_configurations(trial.phase, trial.subset)
        attempt = self._attempt_at_cursor()
        if attempt is None:
            line = ("<small>Click a cell of the grid to record its attempt.</small>" if self.cursor is None else
                    "<small>No attempt in this cell: an outcome key records one.</small>")
            _put(w.attempt, 'content', line)
            for handle in (w.outcome, w.time, w.note):
                _put(handle, "disabled", True)
            return
        a = trial.attempts[attempt]
        line = (f"**Attempt {attempt + 1}** of {len(trial.attempts)}: {esc(s.phases.describe(index, attempt))}"
                f" — {esc(view.outcome_words(a.outcome))}")
        _put(w.attempt, 'content', line)
        choice = outcome_choice(a.outcome) if a.outcome is None or a.outcome in allowed_outcomes(trial.phase) else NO_OUTCOME
        if w.outcome.value != choice:
            set_value(w.outcome, choice)
        owner = (index, attempt, a)
        self._text("time", w.time, "" if a.time_s is None else f"{a.time_s:g}", owner)
        self._text("note", w.note, a.note, owner)

    def _numbers(self, trial: PhaseTrial) -> str:
        """The trial's numbers, scored again only when it, the configurations or the convention
        changed (not on every redraw: a drag on a final-test trial redraws ~20 times a second)."""
        scene = self.app.session.scene_file
        key = (trial, scene.configurations, scene.convention)
        if self._numbers_of is None or any(a is not b for a, b in zip(self._numbers_of[0], key)):
            report = score_phase_trial(trial, self.app.catalog, scene.convention, scene.configurations)
            self._numbers_of = (key, view.numbers_html(report))
        return self._numbers_of[1]

    def _show_configurations(self, phase: str, subset: object) -> None:
        """The configuration editor lists the objects the trial's protocol covers."""
        w, s, catalog = self.w, self.app.session, self.app.catalog
        trial = s.phases.trial(self.index) if self.index is not None else None
        objects = expected_objects(trial, catalog) if trial is not None else ()
        self._choices = {f"{o.name} · id {o.id}": o.id for o in objects}
        options = tuple(self._choices) or ("(no object: choose the trial's subset)",)
        set_options(w.conf_object, options)
        object_id = self._choices.get(w.conf_object.value)
        names = ", ".join(s.scene_file.configurations.of(object_id)) if object_id is not None else ""
        self._text("configurations", w.conf_names, names, (object_id, s.scene_file.configurations))

