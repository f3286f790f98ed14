"""The control panel: its widgets, and showing the session in them.

:class:`Panels` creates the widgets every open tab shares on ``server.gui`` (a value set
in one tab shows in all) and exposes them as attributes; :class:`TabWidgets` creates,
for one tab, the widgets that show that tab's own state (the status line, the object
chooser, the selected object, its rank, the buttons that depend on them) on the tab's
``client.gui``, placed among the shared ones. :meth:`Panels.show` and
:meth:`TabWidgets.show` put the session's state and numbers into them (the text comes
from :mod:`cepb_annotate.view.scene` and :mod:`cepb_annotate.view.text`, escaped
there). They hold no state and no callbacks: :class:`cepb_annotate.app.shell.AnnotateApp`
and :class:`cepb_annotate.app.tab.Tab` wire each handle to a session operation.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence

import numpy as np
import viser

from cepb_annotate.app import thumbnails
from cepb_annotate.app.widgets import set_options, set_value
from cepb_annotate.app.files import parse_seconds_or_none
from cepb_annotate.app.phases import PhasesPanel
from cepb_annotate.app.sequence_panel import SelectionSequenceWidgets, SequenceWidgets
from cepb_annotate.app.vision_panel import VisionWidgets
from cepb_annotate.app.order_panel import OrderWidgets
from cepb_annotate.view import scene, text
from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.details import TIME_FIELDS, missing_detail_fields
from cepb_annotate.core.errors import CepbError
from cepb_annotate.core.model import STAGE_TEXT, STAGES, SUBMISSION_FIELDS, seconds
from cepb_annotate.formats.resources import web_asset
from cepb_annotate.session.session import Session

NO_STAGE = "(not set)"
"""The stage dropdown's entry for a run whose stage is not recorded."""
DEPTH_MOVES = ("Front", "Forward", "Backward", "Back")

VISION_SHOWN = "(a Vision photo is shown: choose a trial)"
"""The trial dropdown's first entry while a Vision photo is shown (choosing a trial shows it again)."""
VISION_NOTE = ("_A Vision photo is shown: outline its object as usual; the IoU with the prediction and the "
               "result are in the **Vision** tab._")

CHOOSE = "(choose an object)"
FLOOR_LABEL, FLOOR_MARKED = "Box floor corners", "Floor marked ✓"
"""The floor buttons' label, before and once the trial's four corners are kept."""
"""The first entry of the object lists: picking a real entry is then always a change."""


STATUS_LINES, SELECTED_LINES = 4, 2
"""Lines kept for the status line and the selected object's line: text of any length
never moves the controls below them (a click aimed at one lands on it)."""

OUTCOME_KEYS_HELP = (
    "<small>A click on a row selects its object. Its outcome: the row's list, or a key (each entry "
    "shows its own: **P** placed, **1**-**8** the failure causes, **9** not attempted, **0** none); "
    "a key then selects the next row.</small>"
)


def fixed_height(markdown: str, lines: int) -> str:
    """Markdown in a box of ``lines`` lines, whatever its length (longer text is cut)."""
    return (f"<div style='height:{1.55 * lines:.2f}em;overflow:hidden;line-height:1.55em'>\n\n"
            f"{markdown}\n\n</div>")


def stage_options() -> tuple[str, ...]:
    return (NO_STAGE, *(STAGE_TEXT[s] for s in STAGES))


def stage_from_option(option: str) -> str | None:
    for key in STAGES:
        if STAGE_TEXT[key] == option:
            return key
    return None


def detail_label(key: str) -> str:
    """A submission detail's field label: ``robot model``, ``time vision (s)``."""
    return text.field_words(key)



def _same_arrays(a: Sequence[np.ndarray], b: Sequence[np.ndarray]) -> bool:
    """Two charts' data equal, array by array (NaN equal to NaN)."""
    return len(a) == len(b) and all(np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True) for x, y in zip(a, b))


def help_text() -> str:
    """The help panel's Markdown (the packaged ``web_assets/help.md``)."""
    return web_asset("help.md").read_text(encoding="utf-8")


class Panels:
    """Every widget of the control panel, laid out in tabs."""

    def __init__(self, gui: viser.GuiApi, *, subset_options: tuple[str, ...]) -> None:
        gui.configure_theme(show_share_button=False, control_width="large", brand_color=(32, 110, 180))
        gui.main_panel.dock_right()
        gui.set_panel_label("CEPB annotate")
        self.alerts = gui.add_markdown("")
        """What the user must know whatever they do: a failing autosave, a server open to the network."""
        # (each tab's status line goes here: TabWidgets)
        # The row channel: rows of the objects table and the depth list send it
        # "select <uid> " or "outcome <uid> <key>" (see cepb_annotate.view.scene.send_js).
        self.rows = gui.add_button_group("rows", ("select",), visible=False)
        self.rows_channel: str = self.rows._impl.uuid
        """The widget id the rows' messages are addressed to (viser 1.1.1 keeps it in ``_impl``)."""
        tabs = gui.add_tab_group()

        with tabs.add_tab("Annotate", icon=None) as self.annotate_tab:
            # (each tab's object chooser, outline buttons and Assist switch go here: TabWidgets)
            self.floor = gui.add_button_group(FLOOR_LABEL, ("Mark (B)", "Clear"))
            """The clear box's inner floor, four clicks: the assist's scale without a depth image
            (marking is the tab's own; its status line follows: TabWidgets)."""
            with gui.add_folder("Selected object") as self.selected_folder:
                pass  # each tab's own selection: TabWidgets
            self.history = gui.add_button_group("History", ("Undo (Z)", "Redo (Y)"))
            with gui.add_folder("Objects and outcomes"):
                self.all_placed = gui.add_button(
                    "Every object without an outcome: placed", color="teal",
                    hint="Then mark the failures: a row's outcome list, or select the row and press its key")
                gui.add_markdown(OUTCOME_KEYS_HELP)
                self.objects_table = gui.add_html("")
                self.outcomes_text = gui.add_markdown("")
                gui.add_html(scene.occlusion_legend_html())
            with gui.add_folder("Numbers"):
                self.scene_numbers = gui.add_html("")
                self.order_range = gui.add_markdown("")
                """How much the unsure pairs of the depth order change γ (see app.order_panel)."""
                self.chart = gui.add_uplot(
                    data=(np.array([0.0, 1.0]), np.array([0.0, 0.5]), np.array([np.nan, np.nan])),
                    series=(
                        {"label": "occluded fraction x"},
                        {"label": "g(x)", "stroke": "#206eb4", "width": 2, "points": {"show": False}},
                        {"label": "objects", "stroke": "#e8590c", "width": 0,
                         "points": {"show": True, "size": 7, "fill": "#e8590c"}},
                    ),
                    title="Clutter term g(x)",
                    scales={"x": {"time": False, "range": [0, 1]}, "y": {"range": [0, 0.55]}},
                    height=180,
                )
            self.warnings = gui.add_markdown("")
            # (then each tab's Delete button: TabWidgets)

        with tabs.add_tab("Depth", icon=None) as self.depth_tab:
            gui.add_markdown("Rank 1 is on top of the pile (nearest the camera). Equal ranks occlude each other.")
            self.depth_moves = gui.add_button_group("Move selected", DEPTH_MOVES)
            # (each tab's rank of its selected object: TabWidgets)
            self.depth_list = gui.add_html("")
            self.order = OrderWidgets(gui)

        with tabs.add_tab("Run", icon=None):
            self.trial = gui.add_dropdown("Trial", ("(none)",))
            self.trials_table = gui.add_html("")
            self.subset = gui.add_dropdown("Subset", subset_options)
            self.stage = gui.add_dropdown("Stage", stage_options())
            self.elapsed = gui.add_text("Elapsed time (s)", "", hint="The whole task's time, in seconds (95) or as a stopwatch shows it (1:35); empty = not recorded")
            gui.add_markdown("_Outcomes_: in the objects table of the **Annotate** tab.")
            self.scores = gui.add_html("")
            self.sequence = SequenceWidgets(gui)
            """Stage 3: the pick sequence, placing order and overrides (wired by :class:`~cepb_annotate.app.sequence_panel.SequencePanel`)."""
            gui.add_divider()
            # Destructive: last, and confirmed (undo from the trial shown next also brings it back).
            self.remove_trial = gui.add_button("Remove this trial…", color="red",
                                               hint="Asks first; Z on the trial shown next brings it back")

        with tabs.add_tab("Vision", icon=None):
            self.vision = VisionWidgets(gui)

        with tabs.add_tab("Phases", icon=None):
            self.phases = PhasesPanel(gui)

        with tabs.add_tab("Files", icon=None):
            self.upload = gui.add_upload_button(
                "Open photo, scene file or CVAT export",
                hint="A photo starts a new trial; a scene file, CVAT COCO/XML or ZIP adds its trials",
            )
            self.upload_trial = gui.add_upload_button("Add a trial photo", color="gray")
            self.open_example = gui.add_button("Open the outlined example", color="gray",
                                               hint="Adds the sample photo fully outlined as another trial")
            self.download_scene = gui.add_button("Download scene file")
            self.download_coco = gui.add_button("Download CVAT COCO", color="gray")
            self.download_xml = gui.add_button("Download CVAT XML", color="gray")
            # The details come before the bundle buttons: filled in from top to bottom,
            # the download is right under the last field.
            with gui.add_folder("Submission details"):
                self.details = {key: gui.add_text(detail_label(key), "", hint=prompt)
                                for key, prompt in SUBMISSION_FIELDS.items()}
            # The session's value each field was last given: a field is written back only when
            # the session's value changed since (undo, an import), never over what was typed
            # and is still on its way.
            self.details_shown: dict[str, object] = {}
            # What the bundle still needs, right above its button: read before the click.
            self.details_missing = gui.add_markdown("")
            self.download_bundle = gui.add_button("Download submission bundle", color="gray",
                                                  hint="Green when the submission is complete; the line above "
                                                       "the details says what is still needed")
            self.download_draft = gui.add_button("Download draft bundle", color="gray",
                                                 hint="Without checking the submission details")

        with tabs.add_tab("Help", icon=None):
            gui.add_markdown(help_text())

    def show(self, session: Session, catalog: Catalog, *,
             typing: Collection[str] = (), bundle_missing: Sequence[tuple[str, str]] | None = None,
             keep_labels: Collection[str] = ()) -> None:
        """Put the session's shared state and numbers into the widgets (call with the app's
        lock held, the session viewed by no tab: the tables mark no selection).

        ``typing`` names the text fields (submission details, ``elapsed``) whose typed text
        is not yet in the session: they are left as typed. ``bundle_missing`` is what the
        submission bundle still needs (``(field, description)``; None: leave as shown).
        ``keep_labels`` names the fields just typed into, whose label stays as it is for now.
        """
        p, s = self, session
        has_run = s.has_trial
        if s.vision_photo is None:
            set_options(p.trial, text.trial_options(s))
        p.phases.show(s, catalog)
        if bundle_missing is not None:
            self._show_bundle_state(bundle_missing, timed=any(k in TIME_FIELDS for k in missing_detail_fields(s.scene_file)),
                                    keep_labels=keep_labels)
        for key, handle in p.details.items():
            if key in typing:
                continue
            value = s.scene_file.details.get(key)
            if key in p.details_shown and p.details_shown[key] == value:
                continue
            p.details_shown[key] = value
            typed = handle.value.strip() or None
            # Write back only a real difference: rewriting while someone types would eat spaces.
            if typed != (None if value is None else _as_text(value)) and not _same_number(typed, value):
                set_value(handle, "" if value is None else _as_text(value))
        if not has_run:
            for h in (p.scene_numbers, p.objects_table, p.depth_list, p.trials_table, p.scores, p.outcomes_text):
                h.content = ""
            p.warnings.content = ""
            return
        run = s.run
        vision = s.vision_photo is not None
        if vision:
            # A Vision photo: the outline tools edit its labelled instance; its numbers are in the Vision tab.
            for h in (p.scene_numbers, p.objects_table, p.depth_list, p.outcomes_text):
                h.content = ""
            p.warnings.content = VISION_NOTE
        else:
            tables = scene.tables(s, channel=p.rows_channel)
            p.scene_numbers.content = tables.numbers_html
            p.objects_table.content = tables.objects_html
            p.warnings.content = tables.warnings_html
            p.depth_list.content = tables.depth_html
            p.scores.content = tables.numbers_html
            p.outcomes_text.content = text.outcomes_markdown(run)
            # viser resends arrays on every assignment: only a changed chart goes out (a resent
            # chart re-renders the panel while the user types elsewhere in it).
            if not _same_arrays(p.chart.data, tables.chart.data):
                p.chart.data = tables.chart.data
        # The floor's row says when the trial has its corners (the cyan quadrilateral may be
        # hidden under the outlines); its label is only assigned when it changes (a re-render).
        floor_label = FLOOR_MARKED if not vision and run.floor_corners is not None else FLOOR_LABEL
        if p.floor.label != floor_label:
            p.floor.label = floor_label
        trial = s.scene_file.runs[s.current] if s.scene_file.runs else None
        p.subset.disabled = p.stage.disabled = p.elapsed.disabled = p.remove_trial.disabled = vision
        if vision:
            # The Run tab keeps the final-test trials: choosing one leaves the Vision photo.
            set_options(p.trial, (VISION_SHOWN, *text.trial_options(s)) if trial else (VISION_SHOWN,))
            set_value(p.trial, VISION_SHOWN)
        if trial is not None:
            p.trials_table.content = text.trials_html(s.summary, s.current)
            if not vision:
                set_value(p.trial, text.trial_options(s)[s.current])
            set_value(p.subset, text.subset_option(trial.subset))
            set_value(p.stage, STAGE_TEXT[trial.stage] if trial.stage else stage_options()[0])
            if "elapsed" not in typing and parse_seconds_or_none(p.elapsed.value) != trial.elapsed_s:
                set_value(p.elapsed, "" if trial.elapsed_s is None else f"{trial.elapsed_s:g}")
        else:
            p.trials_table.content = p.scores.content = ""
        p.all_placed.disabled = vision or not run.instances or all(i.uid in (run.outcomes or {}) for i in run.instances)

    def _show_bundle_state(self, missing: Sequence[tuple[str, str]], *, timed: bool,
                           keep_labels: Collection[str] = ()) -> None:
        """The bundle's state where the user looks before the click: the line above the
        details, each field still needed marked so, and the button itself."""
        self.details_missing.content = text.bundle_needs_markdown(missing, timed=timed)
        needed = {f.removeprefix("system.") for f, _ in missing if f.startswith("system.")}
        for key, handle in self.details.items():
            label = detail_label(key) + (" (needed)" if key in needed else "")
            if handle.label != label and key not in keep_labels:
                handle.label = label
        label = ("Download submission bundle" if not missing
                 else f"Submission bundle: {len(missing)} thing{'s' if len(missing) > 1 else ''} missing")
        if self.download_bundle.label != label:
            self.download_bundle.label = label
            self.download_bundle.color = "green" if not missing else "gray"


class TabWidgets:
    """One tab's own widgets (on its ``client.gui``), each placed among the shared widgets
    of :class:`Panels`: what shows and acts on the tab's selection, chosen object and
    outline being drawn, its Assist mode and status, and the Stage 3 folder's parts that
    act on the selected object."""

    def __init__(self, gui: viser.GuiApi, shared: Panels, *, object_options: tuple[str, ...]) -> None:
        self.rows_channel = shared.rows_channel
        # Right under the standing warnings, above the tab group.
        self.status = gui.add_markdown("", order=shared.alerts.order + 0.5)
        at = shared.floor.order - 1.0  # first in the Annotate tab, before the shared floor buttons
        with shared.annotate_tab:
            self.find = gui.add_text("Find object", "", hint="Type part of a name or an id to filter the list",
                                     order=at + 0.1)
            self.object = gui.add_dropdown("Object", (CHOOSE, *object_options), initial_value=CHOOSE, order=at + 0.2)
            # The listed objects as small pictures (a click chooses): a fixed height, nothing below moves.
            self.chooser = gui.add_html("", order=at + 0.3)
            self.new_outline = gui.add_button("New outline (N)", hint="Start outlining the chosen object",
                                              order=at + 0.4)
            self.close_outline = gui.add_button("Close outline (C)", order=at + 0.5)
            self.cancel_outline = gui.add_button("Cancel outline (Esc)", color="gray", order=at + 0.6)
            self.add_hidden = gui.add_button("Add hidden object", color="gray", order=at + 0.7,
                                             hint="The chosen object is in the box but cannot be seen at all")
            # The tab's own Assist mode, and the line saying what its proposal or floor marking is.
            self.assist = gui.add_checkbox("Assist (A): a click outlines the chosen object", False, order=at + 0.8,
                                           hint="One click proposes the object's whole outline (see Help)")
            self.assist_status = gui.add_markdown("", order=shared.floor.order + 0.5)
            # Destructive, and rarely used: last in the tab, away from the frequent controls (Z undoes it).
            self.delete = gui.add_button("Delete the selected object (Del)", color="red",
                                         hint="Removes the object and its outcome; Z undoes it",
                                         order=shared.warnings.order + 0.5)
        with shared.selected_folder:
            self.selected = gui.add_markdown("Nothing selected: click inside an outline.", order=1.0)
            self.hidden = gui.add_checkbox("Hidden (cannot be seen at all)", False, order=2.0)
            self.set_object = gui.add_dropdown("Is", (CHOOSE, *object_options), initial_value=CHOOSE, order=3.0,
                                               hint="Which catalog object the selected outline is")
            # The selected object's rows in the shared objects table and depth list, marked for this tab.
            self.marker = gui.add_html("", order=4.0)
        with shared.sequence.folder:
            self.sequence = SelectionSequenceWidgets(gui, shared.sequence)
        with shared.depth_tab:
            self.rank = gui.add_number("Rank", 1, min=1, step=1, order=shared.depth_moves.order + 0.3)
            self.set_rank = gui.add_button("Set rank of the selected object", color="gray",
                                           order=shared.depth_moves.order + 0.6)

    def show(self, session: Session, catalog: Catalog, choices: Mapping[str, int], *,
             photo_problem: str | None = None, assist_status: str = "") -> None:
        """Put the tab's own state into its widgets (lock held, the session viewed by this
        tab); ``assist_status`` is its Assist line (:meth:`~cepb_annotate.app.assist.AssistMode.status`)."""
        p, s = self, session
        p.status.content = fixed_height(text.status_markdown(s, catalog, photo_problem=photo_problem,
                                                             assist=bool(p.assist.value)), STATUS_LINES)
        if p.assist_status.content != assist_status:
            p.assist_status.content = assist_status
        p.sequence.show(s)
        p.selected.content = fixed_height(text.selected_markdown(s), SELECTED_LINES)
        inst = s.selected_instance if s.has_trial else None
        marker = scene.selection_style(inst.uid) if inst is not None else ""
        if p.marker.content != marker:
            p.marker.content = marker
        set_value(p.hidden, bool(inst and inst.hidden))
        # The list shows the object being outlined, and otherwise asks for one: choosing
        # the same object again (a second outline) is then still a change.
        chosen = text.choice_label(choices, s.draft_object) if s.draft is not None else None
        set_value(p.object, chosen if chosen in p.object.options else p.object.options[0])
        p.show_chooser(choices, catalog, s.draft_object if s.draft is not None else None)
        own = text.choice_label(choices, inst.catalog_id) if inst is not None else None
        set_options(p.set_object, (CHOOSE, *choices))
        set_value(p.set_object, own if own is not None else CHOOSE)
        set_value(p.rank, inst.depth if inst is not None else p.rank.value)
        for widget in (p.set_rank, p.delete, p.set_object, p.hidden):
            widget.disabled = inst is None
        p.close_outline.disabled = p.cancel_outline.disabled = s.draft is None

    def show_chooser(self, choices: Mapping[str, int], catalog: Catalog, chosen: int | None) -> None:
        """The pictures of the objects the Object list shows now (typing in Find narrows both)."""
        listed = {o: choices[o] for o in self.object.options if o in choices}
        chooser = thumbnails.chooser_html(listed, catalog, self.rows_channel, chosen)
        if self.chooser.content != chooser:
            self.chooser.content = chooser


def _same_number(typed: str | None, value: object) -> bool:
    """A typed number or time equal to the stored one (``"12"``, ``"12 s"`` and ``12.0``;
    ``"6:52"`` and ``412.0``), read as every time field reads it."""
    if typed is None or not isinstance(value, (int, float)):
        return False
    try:
        return seconds(typed, "the field") == float(value)
    except CepbError:
        return False


def _as_text(value: object) -> str:
    """A stored detail as its field shows it (a whole number of seconds without ``.0``)."""
    return str(int(value)) if isinstance(value, float) and value.is_integer() else str(value)
