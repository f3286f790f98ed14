"""The Phases tab's "Submission, per phase": each leaderboard entry as the bundle writes it.

:class:`PhaseDetailsWidgets` are the widgets (made in the Phases tab by
:class:`~cepb_annotate.app.phases.PhasesPanel`); :class:`PhaseDetails` wires them: a press
on **Check each phase's entry** builds the draft submission
(:func:`cepb_annotate.submission.bundle.build_submission`, the bundle's own rule, never a
copy of it) outside the lock and shows :func:`cepb_annotate.view.phase_details.entries_html`.
Building it scores every trial, so it is done on request, not on every edit; once the
scene file changes the panel says so until it is checked again. The facts an entry
reads are edited where they live: the system details in the Files tab, a trial's subset
and time with the trial (the Run tab, or the Phases tab's trial), and, here, each
phase's own video of its entire test and its own times (:class:`PhaseOwnDetails`):
each typed value is one undo step of the phases' history once the typing pauses, and a
field left empty uses the system's value.
"""

from __future__ import annotations

from typing import Any

import viser

from cepb_annotate.app.host import AppHost
from cepb_annotate.app.widgets import ShownText
from cepb_annotate.core.model import PHASE_DETAIL_FIELDS, PHASE_TEXT, PHASES, SceneFile, filed_photos
from cepb_annotate.view.phase_details import own_details_html
from cepb_annotate.submission import bundle
from cepb_annotate.view.phase_details import entries_html

STALE = "<p><small><b>The scene file changed since this check</b>: press the button again.</small></p>"


class PhaseDetailsWidgets:
    """The widgets of "Submission, per phase", made in the current GUI container."""

    def __init__(self, gui: viser.GuiApi) -> None:
        with gui.add_folder("Submission, per phase", expand_by_default=False):
            gui.add_markdown("<small>Section VIII of the paper, per leaderboard: what the bundle submits for each "
                             "phase and subset, and what that entry still needs.</small>")
            self.check = gui.add_button("Check each phase's entry", color="gray",
                                        hint="Builds the draft submission and shows each phase's entry")
            self.stale = gui.add_html("")
            self.entries = gui.add_html("")
            gui.add_markdown("<small>Each leaderboard entry is a test of its own, with its own video and times: "
                             "give them per phase here. A field left empty uses the system's value "
                             "(Files tab).</small>")
            self.phase = gui.add_dropdown("Phase of the entry", tuple(PHASE_TEXT[p] for p in PHASES),
                                          initial_value=PHASE_TEXT["clutter"],
                                          hint="The phase whose own video and times the fields below hold")
            self.fields: dict[str, viser.GuiTextHandle] = {
                key: gui.add_text(label, "", hint=hint) for key, label, hint in (
                    ("video", "Video of the entire test", "The video of the entire test at normal speed: a file "
                     "name or link (empty: the system's video)"),
                    ("time_vision_s", "Time for vision (s)", "Time spent for vision and decision-making in this "
                     "phase's test (empty: the system's)"),
                    ("time_planning_s", "Time for planning (s)", "Time spent for planning (empty: the system's)"),
                    ("time_execution_s", "Time for execution (s)", "Time spent for execution (empty: the system's)"),
                    ("time_overall_s", "Overall time (s)", "Overall time spent (empty: the system's)"),
                )
            }  # fmt: skip
            self.own = gui.add_html("")


class PhaseDetails:
    """Events and display of "Submission, per phase" (one per app)."""

    def __init__(self, app: AppHost, widgets: PhaseDetailsWidgets) -> None:
        self.app = app
        self.w = widgets
        self.checked: SceneFile | None = None
        """The scene file the entries shown were built from."""
        self._text = ShownText().put
        """What each field was last given, for which phase: rewritten only when that changes (never over typing)."""

    @property
    def chosen(self) -> str:
        """The phase whose own details the fields show."""
        return next((p for p in PHASES if PHASE_TEXT[p] == self.w.phase.value), "clutter")

    def wire(self) -> None:
        self.w.check.on_click(self.app.guard(lambda e: self.build(), locked=False))

        def chosen(event: viser.GuiEvent[Any]) -> None:
            if event.client is not None:
                self.show()

        self.w.phase.on_update(self.app.guard(chosen))
        for key, handle in self.w.fields.items():
            self._wire_field(key, handle)

    def _wire_field(self, key: str, handle: viser.GuiTextHandle) -> None:
        def typed(event: viser.GuiEvent[Any]) -> None:
            if event.client is not None:  # assigning a widget from Python calls it too: skip
                self.typed(key, event, handle.value)

        handle.on_update(self.app.guard(typed, locked=False))

    def typed(self, key: str, event: viser.GuiEvent[Any], value: str) -> None:
        """A field typed: applied once the typing pauses, to the phase it was typed for."""
        with self.app.lock:
            phase = self.chosen

        def apply() -> None:
            # A time may be typed with its unit ("412 s") or as a stopwatch shows it ("6:52"),
            # as every time field takes it (the session reads it).
            self.app.session.phases.set_phase_detail(phase, key, value)

        self.app.after_typing(f"phase detail {key}", event, apply)

    def build(self) -> None:
        """Build the draft submission of the scene file as it is now and show each entry."""
        with self.app.lock:
            s = self.app.session
            scene = s.scene_file
            photos = {r.image.file_name: data for r in filed_photos(scene) if (data := s.photo(r.image.id))}
        submission: dict[str, Any] = bundle.build_submission(scene, self.app.catalog, draft=True, photos=photos)
        html = entries_html(submission)
        with self.app.lock:
            self.checked = scene
            self.w.entries.content = html
            self.show()

    def show(self) -> None:
        """Say when the entries shown are older than the scene file, and put the chosen
        phase's own details in their fields (call with the lock held)."""
        scene = self.app.session.scene_file
        stale = self.checked is not None and self.checked is not scene
        content = STALE if stale else ""
        if self.w.stale.content != content:
            self.w.stale.content = content
        phase = self.chosen
        own = scene.phase_details.of(phase)
        for key in PHASE_DETAIL_FIELDS:
            value = own.get(key)
            text = "" if value is None else value if isinstance(value, str) else f"{value:g}"
            self._text(key, self.w.fields[key], text, phase)
        html = own_details_html(scene, phase)
        if self.w.own.content != html:
            self.w.own.content = html
