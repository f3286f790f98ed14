"""Undo and redo: one bounded history per trial, each step a pair of frozen states.

A :class:`Step` holds what one edit changed, *before* and *after*, as
:class:`Snapshot` values: the editing state (selection, the outline being drawn and
its object), and, only for the edits that change them, the trial's
:class:`~cepb_annotate.core.model.Run` (its instances, outcomes, time...), the scene-wide
convention, the submission details, one trial of the intermediate phases (or that
list itself), the configuration lists, each phase's own video and times, or the trial list itself. Undo puts the *before* values back and
redo the *after* ones, so a step never reverts anything it did not change: undoing an
outline edit of trial 2 leaves a convention changed later on trial 3 alone.

The values are frozen, so a step costs two references, not a copy of the scene. A
drag of one vertex (many ``move_vertex`` calls with one drag id) is coalesced into one
step. Each trial keeps its newest :data:`HISTORY_LIMIT` steps.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace
from typing import Hashable

from cepb_annotate.core.model import Configurations, Convention, PhaseTestDetails, PhaseTrial, Point, Run, SubmissionDetails

HISTORY_LIMIT = 500
"""Undo steps kept per trial (the newest ones)."""

Phases = tuple[tuple[PhaseTrial, ...], Configurations]
"""A scene file's intermediate phases: its phase trials and its configuration lists."""

IndexedTrial = tuple[int, PhaseTrial]
"""A trial of the intermediate phases and its index in ``scene_file.phase_trials``."""


@dataclass(frozen=True)
class Snapshot:
    """The state one side of a step restores.

    ``selected``, ``draft`` and ``draft_object`` are always restored (so undo also
    brings back what was selected or being drawn); the other fields only when set.
    """

    selected: str | None = None
    draft: tuple[Point, ...] | None = None
    draft_object: int | None = None
    run: Run | None = None
    """The trial (matched by image id) as it was."""
    convention: Convention | None = None
    details: SubmissionDetails | None = None
    insert_run: tuple[int, Run] | None = None
    """Put this trial back at this index (undoing its removal)."""
    drop_run: int | None = None
    """Remove the trial with this image id (redoing its removal)."""
    phase_trial: IndexedTrial | None = None
    """A trial of the intermediate phases as it was, at its index."""
    insert_phase_trial: IndexedTrial | None = None
    """Put this phase trial in at this index (undoing its removal; redoing its addition)."""
    drop_phase_trial: int | None = None
    """Remove the phase trial at this index."""
    configurations: Configurations | None = None
    """The configuration lists as they were."""
    phase_details: PhaseTestDetails | None = None
    """Each phase's own video and times as they were."""

    @property
    def of_phases(self) -> bool:
        """A side of an edit of the intermediate phases (it leaves the runs' editing state alone)."""
        return (self.phase_trial is not None or self.insert_phase_trial is not None
                or self.drop_phase_trial is not None or self.configurations is not None
                or self.phase_details is not None)


@dataclass(frozen=True)
class Step:
    """One undoable edit."""

    label: str
    """What the edit was, for the app's "Undo <label>" (e.g. ``move vertex``)."""
    before: Snapshot
    after: Snapshot
    drag_id: Hashable | None = None
    """Set for a vertex drag: later moves with the same id extend this step."""


class History:
    """The undo and redo stacks of one trial."""

    def __init__(self, undo: tuple[Step, ...] = (), redo: tuple[Step, ...] = (), limit: int = HISTORY_LIMIT):
        self.limit = limit
        self._undo: deque[Step] = deque(undo, maxlen=limit)
        self._redo: list[Step] = list(redo)[-limit:]

    @property
    def undo_steps(self) -> tuple[Step, ...]:
        """Oldest first."""
        return tuple(self._undo)

    @property
    def redo_steps(self) -> tuple[Step, ...]:
        """The next step to redo last."""
        return tuple(self._redo)

    def record(self, step: Step) -> None:
        """A new edit: it goes on the undo stack (or extends the drag it continues) and clears redo."""
        self._redo.clear()
        last = self._undo[-1] if self._undo else None
        if step.drag_id is not None and last is not None and last.drag_id == step.drag_id:
            self._undo[-1] = replace(last, after=step.after)
        else:
            self._undo.append(step)

    def pop_undo(self) -> Step | None:
        if not self._undo:
            return None
        step = self._undo.pop()
        # The step is finished: a later move with the same drag id must start a new one.
        self._redo.append(replace(step, drag_id=None))
        return step

    def pop_redo(self) -> Step | None:
        if not self._redo:
            return None
        step = self._redo.pop()
        self._undo.append(step)
        return step

    def amend_last(self, step: Step) -> None:
        """Replace the newest undo step (a redo that had to record what it really changed)."""
        self._undo[-1] = step

    def __len__(self) -> int:
        return len(self._undo)

    def describe(self) -> dict[str, str | None]:
        """The labels of the next undo and redo steps, or None (for the app's buttons)."""
        return {
            "undo": self._undo[-1].label if self._undo else None,
            "redo": self._redo[-1].label if self._redo else None,
        }
