"""The live numbers of a session: occluded fractions, scores and warnings, cached per version.

:class:`LiveNumbers` reads an :class:`~cepb_annotate.session.state.EditState` and
recomputes only when its version changed: the current trial's fractions come from one
incremental :class:`~cepb_annotate.core.occlusion.OcclusionEngine` per trial (a drag
re-measures the dragged object and what it touches), other trials' reports are kept
until the trial or the convention changes, and outline repairs are remembered per outline.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.checks import run_warnings
from cepb_annotate.core.errors import GeometryError
from cepb_annotate.core.model import Convention, Outline, Run
from cepb_annotate.core.occlusion import OcclusionEngine, clean_outline
from cepb_annotate.core.scoring import RunReport, ScoreSummary, score_run, scored_instances, summarize
from cepb_annotate.session.photos import TrialPhotos
from cepb_annotate.session.state import EditState

REPAIR_CACHE = 4000
"""Outlines whose repair notes are kept (those of past drags are dropped past this; recomputing is cheap)."""


@dataclass(frozen=True)
class Numbers:
    """The current trial's numbers at one version."""

    fractions: Mapping[str, float]
    report: RunReport
    warnings: tuple[str, ...]


class LiveNumbers:
    """The numbers of a session's trials (see the module docstring)."""

    def __init__(self, state: EditState, photos: TrialPhotos, catalog: Catalog) -> None:
        self.state = state
        self.photos = photos
        self.catalog = catalog
        self._engine: tuple[int, OcclusionEngine] | None = None
        self._live: tuple[int, Numbers] | None = None
        self._reports: dict[int, tuple[Run, Convention, RunReport]] = {}
        self._repairs: dict[tuple[str, Outline], tuple[str, ...]] = {}

    def forget(self) -> None:
        """Drop every cached number (another scene file was opened)."""
        self._engine, self._live = None, None
        self._reports.clear()
        self._repairs.clear()

    def current(self) -> Numbers:
        """The current trial's numbers (EditError when there is no trial)."""
        state = self.state
        if self._live is not None and self._live[0] == state.version:
            return self._live[1]
        run = state.run
        convention = state.scene_file.convention
        if self._engine is None or self._engine[0] != run.image.id:
            self._engine = (run.image.id, OcclusionEngine())
        # Equipment (the clear boxes, the timer) is not in the run and covers nothing.
        fractions = self._engine[1].update(scored_instances(run, self.catalog))
        report = score_run(run, self.catalog, convention, fractions=fractions)
        self._reports[run.image.id] = (run, convention, report)
        notes: list[str] = []
        for text in (*report.warnings, *run_warnings(run, self.catalog, fractions), *self._repair_notes(run, fractions),
                     *self.photos.notes_of(run.image.id)):
            if text not in notes:
                notes.append(text)
        numbers = Numbers(fractions, report, tuple(notes))
        self._live = (state.version, numbers)
        return numbers

    def report(self, index: int) -> RunReport:
        """The scores of any trial (cached until it or the convention changes)."""
        if index == self.state.current and self.state.vision is None:
            return self.current().report
        run = self.state.scene_file.runs[index]
        convention = self.state.scene_file.convention
        cached = self._reports.get(run.image.id)
        if cached is not None and cached[0] is run and cached[1] == convention:
            return cached[2]
        report = score_run(run, self.catalog, convention)
        self._reports[run.image.id] = (run, convention, report)
        return report

    def summary(self) -> ScoreSummary:
        """Every trial's report and the means over trials (``score --json`` shape)."""
        reports = tuple(self.report(k) for k in range(len(self.state.scene_file.runs)))
        return summarize(reports, self.state.scene_file.convention)

    def _repair_notes(self, run: Run, fractions: Mapping[str, float]) -> list[str]:
        out: list[str] = []
        if len(self._repairs) > REPAIR_CACHE:
            self._repairs.clear()
        for inst in run.instances:
            if not inst.outline or inst.hidden or inst.uid not in fractions:
                continue
            key = (inst.uid, inst.outline)
            if key not in self._repairs:
                try:
                    _, repairs = clean_outline(inst.outline, uid=inst.uid)
                    texts = tuple(
                        f"{self.catalog.describe(inst)}: outline repaired for scoring: {r.message}"
                        for r in repairs
                        if "repeated point" not in r.message
                    )
                except GeometryError as e:
                    # Measured anyway from its usable rings (an unmeasured one is named by the checks).
                    texts = (f"{self.catalog.describe(inst)}: part of the outline is ignored: {e}",)
                self._repairs[key] = texts
            out.extend(self._repairs[key])
        return out
