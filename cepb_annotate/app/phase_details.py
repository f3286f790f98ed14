"""The Phases tab's "Submission, per phase": each leaderboard entry as the bundle writes it.

:class:`PhaseDetailsWidgets` are the widgets (made in the Phases tab by
:class:`~cepb_annotate.app.phases.PhasesPanel`); :class:`PhaseDetails` wires them: a press
on **Check each phase's entry** builds the draft submission
(:func:`cepb_annotate.submission.bundle.build_submission`, the bundle's own rule, never a
copy of it) outside the lock and shows :func:`cepb_annotate.view.phase_details.entries_html`.
Building it scores every trial, so it is done on request, not on every edit; once the
scene file changes the panel says so until it is checked again. The facts an entry
reads are edited where they live: the system details in the Files tab, a trial's subset
and time with the trial (the Run tab, or the Phases tab's trial).
"""

from __future__ import annotations

from typing import Any

import viser

from cepb_annotate.app.host import AppHost
from cepb_annotate.core.model import SceneFile, filed_photos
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


class PhaseDetails:
    """Events and display of "Submission, per phase" (one per app)."""

    def __init__(self, app: AppHost, widgets: PhaseDetailsWidgets) -> None:
        self.app = app
        self.w = widgets
        self.checked: SceneFile | None = None
        """The scene file the entries shown were built from."""

    def wire(self) -> None:
        self.w.check.on_click(self.app.guard(lambda e: self.build(), locked=False))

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
        """Say when the entries shown are older than the scene file (call with the lock held)."""
        stale = self.checked is not None and self.checked is not self.app.session.scene_file
        content = STALE if stale else ""
        if self.w.stale.content != content:
            self.w.stale.content = content
