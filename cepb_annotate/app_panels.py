"""The control panel's widgets: layout only.

:class:`Panels` creates every GUI handle of the browser app on a shared ``server.gui``
(so every open tab sees the same panel) and exposes them as attributes. It holds no
state and no callbacks: :class:`cepb_annotate.app.AnnotateApp` wires each handle to a
session operation and fills the read-only widgets from :mod:`cepb_annotate.view`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cepb_annotate.model import OUTCOME_TEXT, OUTCOMES, STAGE_TEXT, STAGES, SUBMISSION_FIELDS
from cepb_annotate.resources import web_asset

NO_STAGE = "(not set)"
"""The stage dropdown's entry for a run whose stage is not recorded."""
NOT_RECORDED = "(not recorded)"
"""The outcome dropdown's entry for a run whose outcomes are not recorded yet."""
DEPTH_MOVES = ("Front", "Forward", "Backward", "Back")
CHOOSE = "(choose an object)"
"""The first entry of the object lists: picking a real entry is then always a change."""


def outcome_options() -> tuple[str, ...]:
    """The outcome dropdown's entries: "not recorded" first, then the spec's outcomes in words."""
    return (NOT_RECORDED, *(OUTCOME_TEXT[o] for o in OUTCOMES))


def outcome_from_option(option: str) -> str | None:
    """The model's outcome for a dropdown entry (None for "not recorded")."""
    for key in OUTCOMES:
        if OUTCOME_TEXT[key] == option:
            return key
    return None


def stage_options() -> tuple[str, ...]:
    return (NO_STAGE, *(STAGE_TEXT[s] for s in STAGES))


def stage_from_option(option: str) -> str | None:
    for key in STAGES:
        if STAGE_TEXT[key] == option:
            return key
    return None


def help_text() -> str:
    """The help panel's Markdown (the packaged ``web_assets/help.md``)."""
    return web_asset("help.md").read_text(encoding="utf-8")


class Panels:
    """Every widget of the control panel, laid out in tabs."""

    def __init__(self, gui: Any, *, object_options: tuple[str, ...], subset_options: tuple[str, ...]) -> None:
        gui.configure_theme(show_share_button=False, control_width="large", brand_color=(32, 110, 180))
        gui.main_panel.dock_right()
        gui.set_panel_label("CEPB annotate")
        self.status = gui.add_markdown("")
        tabs = gui.add_tab_group()

        with tabs.add_tab("Annotate", icon=None):
            self.find = gui.add_text("Find object", "", hint="Type part of a name or an id to filter the list")
            self.object = gui.add_dropdown("Object", (CHOOSE, *object_options), initial_value=CHOOSE)
            self.new_outline = gui.add_button("New outline (N)", hint="Start outlining the chosen object")
            self.close_outline = gui.add_button("Close outline (C)")
            self.cancel_outline = gui.add_button("Cancel outline (Esc)", color="gray")
            self.add_hidden = gui.add_button("Add hidden object", color="gray",
                                             hint="The chosen object is in the box but cannot be seen at all")
            with gui.add_folder("Selected object"):
                self.selected = gui.add_markdown("Nothing selected: click inside an outline.")
                self.hidden = gui.add_checkbox("Hidden (cannot be seen at all)", False)
                self.set_object = gui.add_dropdown("Is", (CHOOSE, *object_options), initial_value=CHOOSE,
                                                   hint="Which catalog object the selected outline is")
                self.delete = gui.add_button("Delete object", color="red")
            self.history = gui.add_button_group("History", ("Undo (Z)", "Redo (Y)"))
            with gui.add_folder("Numbers"):
                self.objects_table = gui.add_html("")
                self.scene_numbers = gui.add_html("")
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

        with tabs.add_tab("Depth", icon=None):
            gui.add_markdown("Rank 1 is on top of the pile (nearest the camera). Equal ranks occlude each other.")
            self.depth_moves = gui.add_button_group("Move selected", DEPTH_MOVES)
            self.rank = gui.add_number("Rank", 1, min=1, step=1)
            self.set_rank = gui.add_button("Set rank of the selected object", color="gray")
            self.depth_list = gui.add_html("")

        with tabs.add_tab("Run", icon=None):
            self.trial = gui.add_dropdown("Trial", ("(none)",))
            self.trials_table = gui.add_html("")
            self.subset = gui.add_dropdown("Subset", subset_options)
            self.stage = gui.add_dropdown("Stage", stage_options())
            self.elapsed = gui.add_text("Elapsed time (s)", "", hint="The whole task's time; empty = not recorded")
            self.outcome = gui.add_dropdown("Outcome of selected", outcome_options())
            self.remove_trial = gui.add_button("Remove this trial", color="red")
            self.scores = gui.add_html("")

        with tabs.add_tab("Files", icon=None):
            self.upload = gui.add_upload_button(
                "Open photo, scene file or CVAT export",
                hint="A photo starts a new trial; a scene file, CVAT COCO/XML or ZIP replaces the session",
            )
            self.upload_trial = gui.add_upload_button("Add a trial photo", color="gray")
            self.download_scene = gui.add_button("Download scene file")
            self.download_coco = gui.add_button("Download CVAT COCO", color="gray")
            self.download_xml = gui.add_button("Download CVAT XML", color="gray")
            self.download_bundle = gui.add_button("Download submission bundle", color="green")
            self.download_draft = gui.add_button("Download draft bundle", color="gray",
                                                 hint="Without checking the submission details")
            with gui.add_folder("Submission details", expand_by_default=False):
                self.details_missing = gui.add_markdown("")
                self.details = {key: gui.add_text(key.replace("_", " "), "", hint=prompt)
                                for key, prompt in SUBMISSION_FIELDS.items()}

        with tabs.add_tab("Help", icon=None):
            gui.add_markdown(help_text())
