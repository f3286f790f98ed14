"""The Phases tab's table: every leaderboard of the open scene file, computed (pure, no viser).

One row per phase and subset, in the benchmark's order (Vision, Picking, Clutter,
UnknownPicking, UnknownClutter, Sequential): the trials, the mean score, the mean
maximum, the mean timed score and the category (with time when every trial has a timed
score), then the warnings of each group. The numbers are those of ``cepb-annotate
score``: the final phase tests' reports are the session's live ones, the intermediate
phases' trials are scored by :func:`cepb_annotate.core.phases.score_phases`, and
:func:`cepb_annotate.core.phases.phase_summaries` groups them, as
:func:`cepb_annotate.core.scoring.score_scene_file` does.
"""

from __future__ import annotations

from cepb_annotate.core.catalog import Catalog
from collections.abc import Sequence

from cepb_annotate.core.phases import PhaseSummary, PhaseTrialReport, phase_summaries, score_phases
from cepb_annotate.session.session import Session
from cepb_annotate.view.scene import esc

EMPTY = "<p>No trial yet: every phase's score shows here once the scene file has trials.</p>"


def phase_groups(session: Session, catalog: Catalog,
                 phase_reports: Sequence[PhaseTrialReport] | None = None) -> tuple[PhaseSummary, ...]:
    """The scene file's trials grouped by phase and subset, with their means (``phase_reports``:
    the intermediate phases' reports when already computed for this scene file)."""
    scene = session.scene_file
    summary = session.summary
    if phase_reports is None:
        phase_reports = score_phases(scene, catalog, scene.convention)
    return phase_summaries(
        [(run.stage, run.subset, report) for run, report in zip(scene.runs, summary.runs)],
        [(trial.phase, trial.subset, report) for trial, report in zip(scene.phase_trials, phase_reports)],
    )


def _num(value: float | None) -> str:
    return "—" if value is None else f"{value:.3f}"


def phases_html(groups: tuple[PhaseSummary, ...]) -> str:
    """The table of :func:`phase_groups` (every string escaped)."""
    if not groups:
        return EMPTY
    rows = "".join(
        f"<tr><td>{esc(g.title)}</td><td style='text-align:right'>{len(g.reports)}</td>"
        f"<td style='text-align:right'>{_num(g.mean_score)}</td><td style='text-align:right'>{_num(g.mean_max_score)}</td>"
        f"<td style='text-align:right'>{_num(g.mean_timed_score)}</td>"
        f"<td>{'with time' if g.category == 'with_time' else 'without time'}</td></tr>"
        for g in groups
    )
    warnings = "".join(f"<li>{esc(g.title)}: {esc(w)}</li>" for g in groups for w in g.warnings)
    return (
        "<table style='width:100%;font-size:0.85em'><tr><th>phase</th><th>trials</th><th>score</th>"
        f"<th>maximum</th><th>timed score</th><th>category</th></tr>{rows}</table>"
        + (f"<ul style='font-size:0.85em'>{warnings}</ul>" if warnings else "")
    )
