"""The state a session edits, and the one way it changes.

:class:`EditState` holds the scene file, the current trial, the undo history of every
trial, the uid and image-id floors, a version number that grows with every change, and
the :class:`Cursor` in use: one editor's own selection, outline being drawn and its
object, the assist's proposal it shows and the box floor it is marking (each browser
tab has its own; the scene file is shared). What a cursor holds of the trial shown is
dropped by one rule, :meth:`Cursor.tidy`. An edit is made by
:meth:`EditState.edit` (one undo step; a change to nothing records none) and undone or
redone by :meth:`EditState.undo` / :meth:`EditState.redo`; changes that are not undo
steps (selecting, switching or adding trials) set the fields and call
:meth:`EditState.bump`. Knows nothing of the catalog, the photos or the numbers.

The intermediate phases (Vision, Picking and UnknownPicking trials and the configuration
lists) have no photo of a final-test trial to key a history by: their edits
(:meth:`EditState.edit_phases`) are steps of one history of their own, kept under
:data:`PHASES_HISTORY`. :attr:`EditState.focus` says which history undo and redo use:
the one the last edit went to (a run edit, or switching trials, gives it back to the runs).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Hashable, Iterable
from typing import Any, Final, Literal

from cepb_annotate.core import editing
from cepb_annotate.core.editing import EditError
from cepb_annotate.core.model import (
    Convention,
    Instance,
    PhaseTrial,
    Point,
    Run,
    SceneFile,
    SubmissionDetails,
    VisionTrial,
    filed_photos,
    max_numeric_uid,
)
from cepb_annotate.core.vision_photos import (
    photo_run,
    replaced_trial,
    vision_trial_of,
    with_photo_run,
    with_trial_fields,
)
from cepb_annotate.session.history import History, Snapshot, Step

PHASES_HISTORY: Final = -1
"""The key of the intermediate phases' history in :attr:`EditState.histories` (image ids are >= 0)."""

Focus = Literal["runs", "phases"]


@dataclasses.dataclass(eq=False)
class Cursor:
    """One editor's own editing state (a browser tab's): what it selected, the outline it
    is drawing and the object it chose, the assist's proposal it shows and the box floor
    corners it is marking. The scene file is shared; these are not."""

    selected: str | None = None
    """The uid of the selected object."""
    draft: tuple[Point, ...] | None = None
    """The points of the outline being drawn (None: none is)."""
    draft_object: int | None = None
    """The catalog id of the object the next outline is of."""
    trial: tuple[int, int] | None = None
    """(opening, image id) of the trial the selection and the outline belong to."""
    proposal: str | None = None
    """The uid of the object this editor shows as the assist's proposal (None: none is).
    The object itself is in the trial like any other; only this editor may keep or discard it."""
    floor: tuple[Point, ...] | None = None
    """The box floor's corners marked so far (None: not marking)."""

    def leave(self) -> None:
        """Another trial is shown: what belonged to the one before goes (the selection,
        the outline, the proposal, the floor marking); the object chosen stays."""
        self.selected = self.draft = self.proposal = self.floor = None

    def tidy(self, here: tuple[int, int] | None, present: Callable[[str], bool]) -> Snapshot | None:
        """The one rule for an editor's state of the trial shown, brought up to date with
        the shared scene: on another trial (``here``) everything of the one before goes
        (:meth:`leave`); otherwise a selected or proposed object that is gone (``present``
        says which uids the trial shown holds) is no longer selected or proposed. Returns
        the editing state dropped with its outline when that outline had points."""
        if self.trial != here:
            left = None
            if self.draft:
                left = Snapshot(selected=self.selected, draft=self.draft, draft_object=self.draft_object)
            self.leave()
            self.trial = here
            return left
        if self.selected is not None and (here is None or not present(self.selected)):
            self.selected = None
        if self.proposal is not None and (here is None or not present(self.proposal)):
            self.proposal = None
        return None


class _Keep:
    """The default of :meth:`EditState.edit`'s editing-state arguments: leave as it is."""


KEEP: Final = _Keep()


class EditState:
    """One scene file being edited (see the module docstring)."""

    def __init__(self, scene_file: SceneFile) -> None:
        self.version = 0
        """Grows with every change (the app redraws and autosave writes when it changed)."""
        self.cursor = Cursor()
        """The editor the edits come from now (see :meth:`use`)."""
        self.openings = 0
        """How many scene files were opened (a cursor of an earlier one is out of date)."""
        self._current = 0
        self._vision: int | None = None
        self.open(scene_file)

    def open(self, scene_file: SceneFile) -> None:
        """Start afresh on a scene file: first trial, nothing selected, no history."""
        self.scene_file = scene_file
        self.openings += 1
        self.cursor.leave()
        self.draft_object = None
        self._vision = None
        self.current = 0
        self._vision_run: tuple[VisionTrial, int, Run] | None = None
        self.histories: dict[int, History] = {}
        """The undo history of each trial, by image id; the intermediate phases' under :data:`PHASES_HISTORY`."""
        self.focus: Focus = "runs"
        """Which history undo and redo use: the current trial's, or the intermediate phases'."""
        self.uid_floor = max_numeric_uid(filed_photos(scene_file))
        """The largest uid the session has seen or handed out: new uids are above it."""
        self.image_floor = max((r.image.id for r in filed_photos(scene_file)), default=0)
        """The largest image id the session has used: a new trial never takes the id of a
        removed one (whose removal may still be undone)."""

    # --- the current trial and the cursor in use ---------------------------------------------

    @property
    def current(self) -> int:
        """The index of the trial every edit applies to (shared by every cursor)."""
        return self._current

    @current.setter
    def current(self, index: int) -> None:
        self._current = index
        self.cursor.trial = self.here()

    @property
    def vision(self) -> int | None:
        """The image id of the Vision photo shown instead of the current trial (None: none
        is; shared by every cursor); while it is set, :attr:`run` is that photo's labelled
        instances as a run (:func:`~cepb_annotate.core.vision_photos.photo_run`) and every
        edit goes to it."""
        return self._vision

    @vision.setter
    def vision(self, image_id: int | None) -> None:
        self._vision = image_id
        self.cursor.trial = self.here()

    def here(self) -> tuple[int, int] | None:
        """(opening, image id) of the trial (or Vision photo) shown (None: there is none)."""
        return (self.openings, self.run.image.id) if self.has_run else None

    @property
    def selected(self) -> str | None:
        return self.cursor.selected

    @selected.setter
    def selected(self, uid: str | None) -> None:
        self.cursor.selected = uid

    @property
    def draft(self) -> tuple[Point, ...] | None:
        return self.cursor.draft

    @draft.setter
    def draft(self, points: tuple[Point, ...] | None) -> None:
        self.cursor.draft = points

    @property
    def draft_object(self) -> int | None:
        return self.cursor.draft_object

    @draft_object.setter
    def draft_object(self, object_id: int | None) -> None:
        self.cursor.draft_object = object_id

    def use(self, cursor: Cursor) -> tuple[int, Snapshot] | None:
        """Edit as ``cursor`` from now on, bringing it up to date with the shared scene: a
        selected object that is gone is unselected; a selection and outline of a trial
        that is no longer the current one are dropped. Returns the image id of that trial
        and the editing state that was dropped when it held an outline with points (the
        caller records its cancelling there, so that an undo on that trial brings it back)."""
        self.cursor = cursor
        old = cursor.trial
        left = cursor.tidy(self.here(), lambda uid: self.find(uid) is not None)
        if left is not None and old is not None and old[0] == self.openings:
            return old[1], left
        return None

    # --- reading ------------------------------------------------------------------------

    @property
    def has_run(self) -> bool:
        """Whether there is a current trial (a final-test trial, or a Vision photo shown)."""
        return bool(self.scene_file.runs) or self.vision_trial() is not None

    def vision_trial(self) -> int | None:
        """The index in the phase trials of the Vision trial whose photo is shown (None: none is)."""
        return None if self.vision is None else vision_trial_of(self.scene_file, self.vision)

    @property
    def run(self) -> Run:
        """The current trial, or the Vision photo shown as one (EditError when there is neither)."""
        if self.vision is not None:
            k = self.vision_trial()
            if k is not None:
                trial = self.scene_file.phase_trials[k]
                assert isinstance(trial, VisionTrial)
                cached = self._vision_run
                if cached is None or cached[0] is not trial or cached[1] != self.vision:
                    cached = self._vision_run = (trial, self.vision, photo_run(trial, self.vision))
                return cached[2]
        if not self.scene_file.runs:
            raise EditError("there is no trial yet: open a photo or a scene file first")
        return self.scene_file.runs[self.current]

    def find(self, uid: str | None) -> Instance | None:
        """The current trial's object with this uid (None: there is none)."""
        return next((i for i in self.run.instances if i.uid == uid), None)

    def instance(self, uid: str) -> Instance:
        """The current trial's object with this uid (EditError: there is none)."""
        inst = self.find(uid)
        if inst is None:
            raise EditError(f"no object with uid {uid!r} in trial {self.run.image.file_name!r}")
        return inst

    def with_instance(self, inst: Instance, **changes: Any) -> Run:
        """The current trial with one object changed."""
        new = dataclasses.replace(inst, **changes)
        return dataclasses.replace(self.run, instances=tuple(new if i is inst else i for i in self.run.instances))

    def history(self, image_id: int | None = None) -> History:
        """The undo history of a trial (default: the current one)."""
        key = self.run.image.id if image_id is None else image_id
        return self.histories.setdefault(key, History())

    @property
    def active_history(self) -> History:
        """The history undo and redo use (:attr:`focus`; the phases' when there is no run)."""
        if self.focus == "phases" or not self.has_run:
            return self.history(PHASES_HISTORY)
        return self.history()

    # --- numbering --------------------------------------------------------------------------

    def new_uid(self) -> str:
        """A uid for a new object, never handed out before in this session."""
        uid = editing.next_uid(self.scene_file.runs, self.uid_floor)
        self.uid_floor = int(uid)
        return uid

    def new_image_id(self, wanted: int) -> int:
        """``wanted``, or the next free id when the session has used it (even by a removed trial)."""
        image_id = wanted if wanted > self.image_floor else self.image_floor + 1
        self.image_floor = image_id
        return image_id

    def saw_uids(self, runs: Iterable[Run]) -> None:
        """Trials came in: new uids go above theirs too."""
        self.uid_floor = max(self.uid_floor, max_numeric_uid(runs))

    # --- changing ---------------------------------------------------------------------------

    def bump(self) -> None:
        """Something changed that is not an undo step (the app redraws, autosave writes)."""
        self.version += 1

    def _ui(self) -> Snapshot:
        return Snapshot(selected=self.selected, draft=self.draft, draft_object=self.draft_object)

    def edit(
        self,
        label: str,
        *,
        run: Run | None = None,
        convention: Convention | None = None,
        details: SubmissionDetails | None = None,
        selected: str | _Keep | None = KEEP,
        draft: tuple[Point, ...] | _Keep | None = KEEP,
        draft_object: int | _Keep | None = KEEP,
        drag_id: Hashable | None = None,
    ) -> None:
        """Apply one edit of the current trial and record it as one undo step.

        ``run``, ``convention`` and ``details`` are the new values of what the edit
        changes (None: unchanged); the editing state arguments likewise (default: kept).
        Edits sharing a ``drag_id`` make one step. An edit that changes nothing records
        no step. A run that cannot be written back to its Vision photo raises and changes nothing.
        """
        if run is not None:
            self._written(self.scene_file, run)
        before = dataclasses.replace(
            self._ui(),
            run=self.run if run is not None else None,
            convention=self.scene_file.convention if convention is not None else None,
            details=self.scene_file.details if details is not None else None,
        )
        if not isinstance(selected, _Keep):
            self.selected = selected
        if not isinstance(draft, _Keep):
            self.draft = draft
        if not isinstance(draft_object, _Keep):
            self.draft_object = draft_object
        after = dataclasses.replace(self._ui(), run=run, convention=convention, details=details)
        if after == before:
            return  # nothing changed (the same value typed again): no undo step
        self.history().record(Step(label, before, after, drag_id))
        self.focus = "runs"
        self.apply(after)

    def edit_phases(self, label: str, before: Snapshot, after: Snapshot) -> None:
        """Record an edit of the intermediate phases (``before`` and ``after`` hold a phase
        trial, its insertion or removal, or the configuration lists) as one step of their
        history, and apply it. A step that changes nothing records none."""
        self.focus = "phases"
        if before == after:
            return
        step = Step(label, before, after)
        self.history(PHASES_HISTORY).record(step)
        self.apply(step.after)

    def record(self, label: str, before: Snapshot, after: Snapshot) -> None:
        """Record a step whose trial-list values the caller built (removing a trial), with the
        editing state as it is now on both sides, and apply it."""
        now = self._ui()

        def with_ui(snap: Snapshot) -> Snapshot:
            return dataclasses.replace(snap, selected=now.selected, draft=now.draft, draft_object=now.draft_object)

        step = Step(label, with_ui(before), with_ui(after))
        self.history().record(step)
        self.apply(step.after)

    @staticmethod
    def _written(scene: SceneFile, run: Run) -> tuple[PhaseTrial, ...] | None:
        """The phase trials with ``run`` written back to its Vision photo; None when it is no Vision photo."""
        k = vision_trial_of(scene, run.image.id)
        if k is None:
            return None
        trial = scene.phase_trials[k]
        assert isinstance(trial, VisionTrial)
        return replaced_trial(scene.phase_trials, k, with_photo_run(trial, run))

    def apply(self, snap: Snapshot) -> None:
        """Put one side of a step in place (the current trial stays current)."""
        scene = self.scene_file
        runs = list(scene.runs)
        here = runs[self.current].image.id if runs else None
        written = self._written(scene, snap.run) if snap.run is not None else None
        phase_trials = written if written is not None else scene.phase_trials
        if written is None and snap.run is not None:
            runs = [snap.run if r.image.id == snap.run.image.id else r for r in runs]
        if snap.insert_run is not None:
            index, run = snap.insert_run
            runs.insert(min(index, len(runs)), run)
        if snap.drop_run is not None:
            runs = [r for r in runs if r.image.id != snap.drop_run]
        if snap.of_phases:
            phase_trials = self._phases_applied(phase_trials, snap)
        configurations = snap.configurations if snap.configurations is not None else scene.configurations
        self.scene_file = dataclasses.replace(
            scene,
            runs=tuple(runs),
            phase_trials=phase_trials,
            convention=snap.convention if snap.convention is not None else scene.convention,
            details=snap.details if snap.details is not None else scene.details,
            configurations=configurations,
            phase_details=snap.phase_details if snap.phase_details is not None else scene.phase_details,
        )
        self.current = next((k for k, r in enumerate(runs) if r.image.id == here), 0)
        if not snap.of_phases:  # a step of the phases leaves the runs' selection and outline alone
            self.selected, self.draft, self.draft_object = snap.selected, snap.draft, snap.draft_object
        self.cursor.tidy(self.here(), lambda uid: self.find(uid) is not None)
        self.bump()

    @staticmethod
    def _phases_applied(trials: tuple[PhaseTrial, ...], snap: Snapshot) -> tuple[PhaseTrial, ...]:
        """The phase trials with one side of a phases' step in place. A Vision trial's own
        fields (subset, time) and its photos' configurations and predictions come back, its
        outlines stay as they are: they are edited, and undone, in each photo's history
        (:func:`~cepb_annotate.core.vision_photos.with_trial_fields`)."""
        out = list(trials)
        if snap.phase_trial is not None:
            k, trial = snap.phase_trial
            now = out[k]
            if isinstance(trial, VisionTrial) and isinstance(now, VisionTrial):
                trial = with_trial_fields(now, trial)
            out[k] = trial
        if snap.insert_phase_trial is not None:
            out.insert(min(snap.insert_phase_trial[0], len(out)), snap.insert_phase_trial[1])
        if snap.drop_phase_trial is not None:
            del out[snap.drop_phase_trial]
        return tuple(out)

    def undo(self) -> bool:
        """Undo the last edit of the history in focus; False when there is none."""
        step = self.active_history.pop_undo()
        if step is None:
            return False
        self.apply(step.before)
        return True

    def redo(self) -> bool:
        """Redo the last undone edit of the history in focus; False when there is none."""
        history = self.active_history
        step = history.pop_redo()
        if step is None:
            return False
        if step.after.drop_run is not None:
            # The trial may have been edited since its removal was undone: undoing this
            # redo must bring it back as it is now, not as it was first removed.
            live = [(k, r) for k, r in enumerate(self.scene_file.runs) if r.image.id == step.after.drop_run]
            if live:
                history.amend_last(dataclasses.replace(step, before=dataclasses.replace(step.before, insert_run=live[0])))
        self.apply(step.after)
        return True
