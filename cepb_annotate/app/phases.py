"""The Phases tab: each phase's score, maximum and timed score for the open scene file.

Shows :func:`cepb_annotate.view.phases.phases_html`; it is recomputed only when the scene
file changed, and the intermediate phases are scored again only when they (or the
convention) changed; the final phase tests' reports are the session's cached ones.
"""

from __future__ import annotations

import viser

from cepb_annotate.app.phase_details import PhaseDetailsWidgets
from cepb_annotate.app.phase_trials import PhaseTrialWidgets
from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.model import SceneFile
from cepb_annotate.core.phases import PhaseTrialReport, score_phases
from cepb_annotate.session.session import Session
from cepb_annotate.view.phases import phase_groups, phases_html


class PhasesPanel:
    """The widgets of the Phases tab (create it inside the tab)."""

    def __init__(self, gui: viser.GuiApi) -> None:
        gui.add_markdown("Every leaderboard of this scene file: one row per phase and subset, the means over "
                         "its trials (formula 5 for Vision and Picking, the isolated score for the final tests). "
                         "`cepb-annotate score` prints the same numbers.")
        self.table = gui.add_html("")
        self.trials = PhaseTrialWidgets(gui)
        self.details = PhaseDetailsWidgets(gui)
        """Each phase's leaderboard entry as the bundle writes it (wired by :class:`~cepb_annotate.app.phase_details.PhaseDetails`)."""
        """Adding a trial of any phase; the Picking grid (wired by :class:`~cepb_annotate.app.phase_trials.PhaseTrialEditor`)."""
        self._shown: SceneFile | None = None
        self._scored: tuple[tuple[object, ...], tuple[PhaseTrialReport, ...]] | None = None
        """(the phase trials and convention scored, their reports): a drag on a final-test
        trial does not score the Vision and Picking trials again."""

    def show(self, session: Session, catalog: Catalog) -> None:
        """Fill the table (call with the app's lock held)."""
        scene = session.scene_file
        if scene is self._shown:
            return
        self._shown = scene
        key = (scene.phase_trials, scene.configurations, scene.convention)
        if self._scored is None or any(a is not b for a, b in zip(self._scored[0], key)):
            self._scored = (key, score_phases(scene, catalog, scene.convention))
        self.table.content = phases_html(phase_groups(session, catalog, self._scored[1]))
