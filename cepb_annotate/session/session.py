"""The browser app's editing state: every edit, undo/redo, live numbers, autosave.

GUI-free and thread-agnostic: the app holds one lock around every call and redraws
from :mod:`cepb_annotate.view.scene` when :attr:`Session.version` changes. A user mistake
raises a :class:`~cepb_annotate.core.errors.CepbError` (mostly
:class:`~cepb_annotate.core.editing.EditError`) and changes nothing.

Editing model (``docs/editing.md`` says the same for users):

* **Trials.** The session edits one :class:`~cepb_annotate.core.model.SceneFile`; ``current``
  indexes its runs. Every edit applies to the current trial.
* **Editors.** The selection, the outline being drawn and the object chosen for it, the
  assist's proposal shown (``propose_outline``, ``keep_proposal``, ``withdraw_proposal``)
  and the box floor corners being marked (``mark_floor``, ``add_floor_corner``) belong
  to one editor, a :class:`~cepb_annotate.session.state.Cursor` (each browser tab has
  its own): :meth:`Session.use` says whose edits come next, :meth:`Session.viewing`
  reads the state as one editor sees it. The scene file, the current trial and the undo
  histories are shared. An undo puts the editing state it recorded into the editor
  that undoes. A selection and an outline of a trial another editor left are dropped;
  an outline with points is recorded as cancelled in that trial's history (Z there
  brings it back).
* **Outlines.** ``begin_outline(id)`` starts a draft for a catalog object, points are
  added and removed, ``close_draft()`` checks the ring with the validity policy
  (:func:`~cepb_annotate.core.occlusion.clean_outline`), stores the repaired outline and
  selects the new object. A new object goes *behind* everything already outlined
  (annotators outline the top of the pile first). An object may be outlined twice;
  the checks warn about the duplicate. ``propose_outline`` puts a whole outline in at
  once (the assist's proposal; its refinements merge into the same undo step).
* **Vertex edits** keep the points as placed (vertex numbers stay stable while you
  drag); an outline that crosses itself is measured as the policy repairs it and the
  repair is listed in :attr:`Session.warnings`.
* **Depth** ranks are dense 1..K after every depth edit; see :mod:`cepb_annotate.core.editing`.
* **Undo** (:mod:`cepb_annotate.session.history`): every edit is one step, a vertex drag (many
  ``move_vertex`` calls with one ``drag_id``) included; draft points too, so undoing
  right after closing an outline reopens the draft. Starting an outline, and cancelling
  one without points, are not steps (they show nothing to undo). Each trial has its own history
  (500 steps). Selecting, choosing the next object and switching trials are not edits.
  The intermediate phases' edits (``session.phases``, :mod:`cepb_annotate.session.phase_edits`)
  are steps of one history of their own; undo and redo use the history the last edit
  went to (:attr:`Session.undo_focus`).
  Removing a trial is undone from the trial shown afterwards; adding or importing
  trials is undone by removing them; opening a scene file starts afresh.
* **Uids** of new objects are numbers, one more than any in the scene file and any
  handed out before in this session: unique across the file (the scene file keeps them
  as annotation ids) and never reused, even after an undo.
* **Image ids** are never reused within a session (a removed trial may come back by
  undo); imported trials keep their uids, and new ones are numbered above every uid seen.

Beyond the agreed API: ``summary`` (every trial's report and the means),
``run_report(i)``, ``history_labels``, ``dirty``, ``draft_closes_at``,
``selected_instance``, ``set_outcomes``, ``photo_notes``, ``set_photo``, ``import_result(replace=True)``;
``inputs`` lists files the session file must never overwrite; :meth:`Session.snapshot`
and :meth:`Session.from_state` are the frozen state autosave writes and restores.

The session is composed of parts, each with its own module: the scene being edited
and its undo machinery (:class:`~cepb_annotate.session.state.EditState`), the photos
and notes (:class:`~cepb_annotate.session.photos.TrialPhotos`), the live numbers
(:class:`~cepb_annotate.session.numbers.LiveNumbers`) and the session file's writer
(:class:`~cepb_annotate.session.autosave.SessionWriter`). The operations below check
their arguments, compute the new values with :mod:`cepb_annotate.core.editing` and hand
them to :meth:`EditState.edit <cepb_annotate.session.state.EditState.edit>`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Hashable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import cast

from cepb_annotate.core import editing
from cepb_annotate.core.catalog import Catalog, CatalogObject
from cepb_annotate.core.editing import EditError, Hit
from cepb_annotate.core.model import (
    OUTCOMES,
    STAGES,
    SUBMISSION_FIELDS,
    Configurations,
    Convention,
    Image,
    Instance,
    Outcome,
    Outline,
    Point,
    Run,
    SceneFile,
    Stage,
    PhaseTestDetails,
    SubmissionDetails,
    VisionTrial,
    VisionView,
    filed_photos,
    read_subset,
    seconds,
)
from cepb_annotate.core.occlusion import clean_outline
from cepb_annotate.core.vision_photos import vision_trial_of
from cepb_annotate.core.scoring import RunReport, ScoreSummary
from cepb_annotate.formats.shapes import ImportResult
from cepb_annotate.session import autosave
from cepb_annotate.session.file import SessionState
from cepb_annotate.session.history import History, Snapshot, Step
from cepb_annotate.session.numbers import LiveNumbers
from cepb_annotate.session.photos import TrialPhotos, photos_by_id
from cepb_annotate.session.phase_edits import PhaseEdits
from cepb_annotate.session.sequence_edits import SequenceEdits
from cepb_annotate.session.state import Cursor, EditState, Focus

__all__ = ["Cursor", "EditError", "Hit", "Session"]


class Session:
    """Editing state of one scene file (see the module docstring for the semantics)."""

    def __init__(
        self,
        scene_file: SceneFile,
        *,
        catalog: Catalog,
        photos: Mapping[int, bytes] | Mapping[str, bytes] | None = None,
        path: Path | str | None = None,
        inputs: Sequence[Path | str] = (),
    ) -> None:
        self.catalog = catalog
        self.writer = autosave.SessionWriter(Path(path), inputs) if path is not None else None
        """Writes the session file (None: no autosave)."""
        self._state = EditState(scene_file)
        self._photos = TrialPhotos(photos_by_id(scene_file, photos or {}))
        self._numbers = LiveNumbers(self._state, self._photos, catalog)
        self._phase_edits = PhaseEdits(self._state, catalog)
        self._sequence_edits = SequenceEdits(self._state, catalog)

    # --- whose edits --------------------------------------------------------------------

    @property
    def cursor(self) -> Cursor:
        """The editor whose edits come now (the session's own until :meth:`use` names another)."""
        return self._state.cursor

    def use(self, cursor: Cursor) -> None:
        """Make the next calls ``cursor``'s (a tab's event): selecting, drawing and undoing
        act on its state. Brings it up to date with the shared scene first (see the module
        docstring)."""
        left = self._state.use(cursor)
        if left is not None:
            image_id, before = left
            name = self.catalog.get(before.draft_object).name if before.draft_object is not None else "new"
            after = Snapshot(draft_object=before.draft_object)
            self._state.history(image_id).record(
                Step(f"cancel the {name} outline ({len(before.draft or ())} points)", before, after))
            self._state.bump()

    @contextmanager
    def viewing(self, cursor: Cursor) -> Iterator[Session]:
        """Read (and draw) the session as ``cursor``'s editor sees it; the editor in use is
        the same afterwards."""
        before = self._state.cursor
        self.use(cursor)
        try:
            yield self
        finally:
            self._state.cursor = before

    # --- read-only state --------------------------------------------------------------

    @property
    def scene_file(self) -> SceneFile:
        return self._state.scene_file

    @property
    def current(self) -> int:
        """The index of the current trial."""
        return self._state.current

    @property
    def selected(self) -> str | None:
        """The uid of the selected object."""
        return self._state.selected

    @property
    def draft(self) -> tuple[Point, ...] | None:
        """The points of the outline being drawn (None: none is)."""
        return self._state.draft

    @property
    def draft_object(self) -> int | None:
        """The catalog id of the object being (or to be) outlined."""
        return self._state.draft_object

    @property
    def proposal(self) -> str | None:
        """The uid of the assist's proposal the editor in use shows (None: none)."""
        return self._state.cursor.proposal

    @property
    def floor_marking(self) -> tuple[Point, ...] | None:
        """The floor corners the editor in use has marked so far (None: not marking)."""
        return self._state.cursor.floor

    @property
    def version(self) -> int:
        """Grows with every change."""
        return self._state.version

    @property
    def run(self) -> Run:
        """The current trial, or the Vision photo shown as one (EditError when there is neither)."""
        return self._state.run

    @property
    def has_trial(self) -> bool:
        """Whether there is a current trial to show and edit: a final-test trial, or a Vision photo."""
        return self._state.has_run

    @property
    def vision_photo(self) -> int | None:
        """The image id of the Vision photo shown instead of the current trial (None: none is).

        While one is shown, :attr:`run` is its labelled instances as a run and the outline
        edits (draft, vertices, delete, the assist's proposal, undo) apply to it; the run's
        own fields (outcomes, stage, subset, elapsed time) are refused."""
        return self._state.vision if self._state.vision_trial() is not None else None

    @property
    def selected_instance(self) -> Instance | None:
        s = self._state
        return s.find(s.selected) if s.selected is not None and s.has_run else None

    @property
    def can_undo(self) -> bool:
        """Whether undo has a step (in the history in focus: the current trial's, or the phases')."""
        return len(self._state.active_history) > 0

    @property
    def can_redo(self) -> bool:
        return bool(self._state.active_history.redo_steps)

    @property
    def history_labels(self) -> dict[str, str | None]:
        """``{"undo": label, "redo": label}`` of the next steps (None when there is none)."""
        return self._state.active_history.describe()

    @property
    def undo_focus(self) -> Focus:
        """Which history undo and redo use: ``runs`` (the current trial's) or ``phases``
        (the intermediate phases', after an edit of them; see :mod:`cepb_annotate.session.state`)."""
        return "phases" if self._state.focus == "phases" or not self._state.has_run else "runs"

    @property
    def sequence(self) -> SequenceEdits:
        """Stage 3's pick sequence, placing order and overrides of the current trial
        (:class:`~cepb_annotate.session.sequence_edits.SequenceEdits`)."""
        return self._sequence_edits

    @property
    def phases(self) -> PhaseEdits:
        """The edits of the intermediate phases (:class:`~cepb_annotate.session.phase_edits.PhaseEdits`)."""
        return self._phase_edits

    @property
    def path(self) -> Path | None:
        """The session file autosave writes (None: no autosave)."""
        return self.writer.path if self.writer is not None else None

    @property
    def inputs(self) -> tuple[Path, ...]:
        """Files the session file must never overwrite."""
        return self.writer.inputs if self.writer is not None else ()

    @property
    def dirty(self) -> bool:
        """Changed since the session file was last written."""
        return self.writer is None or self.version != self.writer.saved_version

    def photo(self, image_id: int) -> bytes | None:
        return self._photos.get(image_id)

    @property
    def photos(self) -> Mapping[int, bytes]:
        return dict(self._photos.by_id)

    @property
    def photo_notes(self) -> Mapping[int, tuple[str, ...]]:
        """Per image id, notes about the trial (import notes, a photo missing on restore)."""
        return self._photos.all_notes()

    def set_photo(self, image_id: int, data: bytes) -> None:
        """Give a trial its photo (e.g. one missing after a restore). Not an undo step."""
        if not any(r.image.id == image_id for r in self.scene_file.runs):
            raise EditError(f"no trial has image id {image_id!r}")
        self._photos.put(image_id, data)
        self._state.bump()

    # --- live numbers ----------------------------------------------------------------------

    @property
    def fractions(self) -> Mapping[str, float]:
        """Occluded fraction per uid of the current trial (unmeasurable objects left out)."""
        return dict(self._numbers.current().fractions) if self._state.has_run else {}

    @property
    def report(self) -> RunReport | None:
        """The current trial's scores (None when there is no trial)."""
        return self._numbers.current().report if self._state.has_run else None

    @property
    def warnings(self) -> tuple[str, ...]:
        """Checks, scoring warnings, outline repairs and import notes of the current trial."""
        return self._numbers.current().warnings if self._state.has_run else ()

    def run_report(self, index: int) -> RunReport:
        """The scores of any trial (cached until it or the convention changes)."""
        return self._numbers.report(index)

    @property
    def summary(self) -> ScoreSummary:
        """Every trial's report and the means over trials (``score --json`` shape)."""
        return self._numbers.summary()

    # --- undo -----------------------------------------------------------------------------

    def undo(self) -> bool:
        """Undo the current trial's last edit; False when there is none."""
        return self._state.undo()

    def redo(self) -> bool:
        """Redo the last undone edit of the current trial; False when there is none."""
        return self._state.redo()

    # --- which object ----------------------------------------------------------------

    def _catalog_object(self, catalog_id: int | str) -> CatalogObject:
        obj = self.catalog.resolve(catalog_id) if isinstance(catalog_id, str) else self.catalog.get(catalog_id)
        if obj.equipment:
            raise EditError(f"catalog object {obj.id} ({obj.name}) is equipment and is never part of a trial")
        return obj

    def choose_object(self, catalog_id: int | str | None) -> None:
        """The catalog object the next outline is of (None clears it). Not an undo step."""
        self._state.draft_object = None if catalog_id is None else self._catalog_object(catalog_id).id
        self._state.bump()

    # --- drafting an outline ---------------------------------------------------------------

    def begin_outline(self, catalog_id: int | str | None = None) -> None:
        """Start drawing an outline of ``catalog_id`` (default: the chosen object).

        While a draft without points is open this only changes its object. Not an undo
        step: an outline without points shows nothing to take back (its points are steps).
        """
        s = self._state
        s.run  # noqa: B018 - raises when there is no trial
        if catalog_id is None and s.draft_object is None:
            raise EditError("choose the object you are outlining first")
        object_id = s.draft_object if catalog_id is None else self._catalog_object(catalog_id).id
        if s.draft:
            raise EditError(f"an outline with {len(s.draft)} point(s) is being drawn: close or cancel it first")
        if (s.draft, s.draft_object, s.selected) != ((), object_id, None):
            s.draft, s.draft_object, s.selected = (), object_id, None
            s.bump()

    def _draft_name(self) -> str:
        """The name of the object being outlined (for the undo labels)."""
        object_id = self._state.draft_object
        return self.catalog.get(object_id).name if object_id is not None else "new"

    def _need_draft(self) -> tuple[Point, ...]:
        if self._state.draft is None:
            raise EditError("no outline is being drawn: start one first")
        return self._state.draft

    def add_draft_point(self, x: float, y: float) -> None:
        """Add a point to the draft (the same point twice in a row is ignored)."""
        draft = self._need_draft()
        p = editing.finite_point(x, y)
        if draft and draft[-1] == p:
            return
        if not draft:
            # The outline begins with its first point: undoing it leaves no outline open.
            self._state.draft = None
        self._state.edit(f"point {len(draft) + 1} of the {self._draft_name()} outline", draft=(*draft, p))

    def remove_last_draft_point(self) -> None:
        draft = self._need_draft()
        if not draft:
            raise EditError("the outline being drawn has no point to remove")
        self._state.edit(f"remove point {len(draft)} of the {self._draft_name()} outline", draft=draft[:-1])

    def draft_closes_at(self, x: float, y: float, *, tolerance: float) -> bool:
        """Whether a click here would close the draft: near its first point, with >= 3 points."""
        draft = self._state.draft
        if not draft or len(draft) < 3:
            return False
        fx, fy = draft[0]
        return math.hypot(float(x) - fx, float(y) - fy) <= tolerance

    def close_draft(self) -> str:
        """Finish the draft: a new object behind all others, selected; returns its uid.

        The ring is checked by the validity policy and stored as repaired; an unusable
        ring raises and the draft stays open.
        """
        s = self._state
        draft = self._need_draft()
        if len(draft) < 3:
            raise EditError(f"an outline needs at least 3 points, the draft has {len(draft)}")
        if s.draft_object is None:
            raise EditError("choose the object you are outlining first")
        obj = self._catalog_object(s.draft_object)
        outline, _ = clean_outline(((tuple(draft),),), uid=f"new outline of {obj.name}")
        uid = s.new_uid()
        inst = Instance(uid, obj.name, outline, depth=editing.back_rank(s.run), catalog_id=obj.id)
        run = dataclasses.replace(s.run, instances=(*s.run.instances, inst))
        s.edit(f"outline {obj.name}", run=run, draft=None, selected=uid)
        return uid

    def propose_outline(self, catalog_id: int | str, outline: Outline, *, uid: str | None, step: Hashable) -> str:
        """Put a proposed outline (the assist's) into the trial: a new object behind all
        others when ``uid`` is None, else that object's outline replaced; calls sharing
        ``step`` make one undo step. Any draft is closed. Returns the uid."""
        s = self._state
        obj = self._catalog_object(catalog_id)
        cleaned, _ = clean_outline(outline, uid=f"proposed outline of {obj.name}")
        if not cleaned:
            raise EditError(f"the proposed outline of {obj.name} is empty")
        if uid is None:
            uid = s.new_uid()
            inst = Instance(uid, obj.name, cleaned, depth=editing.back_rank(s.run), catalog_id=obj.id)
            run = dataclasses.replace(s.run, instances=(*s.run.instances, inst))
        else:
            run = s.with_instance(s.instance(uid), outline=cleaned)
        s.edit(f"assisted outline of {obj.name}", run=run, draft=None, selected=uid, drag_id=step)
        s.cursor.proposal = uid
        return uid

    def keep_proposal(self) -> bool:
        """The proposal on show becomes an ordinary outline (its undo step stays as it is),
        and the object list asks for the next object. False when none is on show."""
        s = self._state
        if s.cursor.proposal is None:
            return False
        s.cursor.proposal = None
        s.draft_object = None
        s.bump()
        return True

    def withdraw_proposal(self, step: Hashable) -> bool:
        """Remove the proposal on show (``step``: the step id its edits were made with):
        its own step is undone when it is still the trial's last edit, leaving nothing
        behind; otherwise (another tab edited since) the object is deleted, one undo step.
        False when none is on show."""
        s = self._state
        uid = s.cursor.proposal
        if uid is None:
            return False
        s.cursor.proposal = None
        steps = s.history().undo_steps
        if s.focus == "runs" and steps and steps[-1].drag_id == step:
            s.undo()
        else:
            self.delete_instance(uid)
        return True

    def cancel_draft(self) -> None:
        """Stop drawing: an undo step when the outline had points (undo brings them back)."""
        draft = self._need_draft()
        s = self._state
        if draft:
            s.edit(f"cancel the {self._draft_name()} outline ({len(draft)} points)", draft=None)
        else:
            s.draft = None
            s.bump()

    # --- the box floor being marked ----------------------------------------------------------

    def mark_floor(self) -> None:
        """Start marking the box floor's corners on the trial's photo (this editor's, not an edit)."""
        self._need_final_trial("box floor")
        s = self._state
        if not s.has_run:
            raise EditError("open a photo first: the floor's corners are marked on it")
        s.cursor.floor = ()
        s.bump()

    def add_floor_corner(self, x: float, y: float) -> tuple[Point, ...]:
        """One more corner of the floor being marked; returns the corners so far."""
        s = self._state
        if s.cursor.floor is None:
            raise EditError("the floor is not being marked: press B first")
        s.cursor.floor = (*s.cursor.floor, (float(x), float(y)))
        s.bump()
        return s.cursor.floor

    def stop_marking_floor(self) -> bool:
        """Stop marking the floor, keeping nothing; False when it was not being marked."""
        s = self._state
        if s.cursor.floor is None:
            return False
        s.cursor.floor = None
        s.bump()
        return True

    # --- selection and hits ------------------------------------------------------------------

    def hit_test(self, x: float, y: float, *, tolerance: float) -> Hit:
        """What a click at photo pixel (x, y) touches (see :func:`cepb_annotate.core.editing.hit_test`)."""
        return editing.hit_test(self.run, x, y, tolerance=tolerance, selected=self.selected)

    def select(self, uid: str | None) -> None:
        """Select an object (None: nothing). Not an undo step."""
        if uid is not None:
            self._state.instance(uid)
        if uid != self._state.selected:
            self._state.selected = uid
            self._state.bump()

    def select_at(self, x: float, y: float, *, tolerance: float, again: bool = False) -> Hit:
        """Select what a plain click picks (:func:`cepb_annotate.core.editing.pick`: the
        front-most outline containing the point; ``again``, a repeated click at the same
        place, the next one there); nothing when it touches nothing. Returns the hit."""
        hit = editing.pick(self.run, x, y, tolerance=tolerance, selected=self.selected, again=again)
        self.select(hit.uid)
        return hit

    # --- vertices ------------------------------------------------------------------------

    def move_vertex(
        self, uid: str, part: int, ring: int, index: int, x: float, y: float, *, drag_id: Hashable | None = None
    ) -> None:
        """Move one vertex; calls sharing a ``drag_id`` make one undo step."""
        s = self._state
        inst = s.instance(uid)
        outline = editing.moved_vertex(inst, part, ring, index, x, y)
        s.edit(f"move a point of {inst.label}", run=s.with_instance(inst, outline=outline), selected=uid,
               drag_id=drag_id)

    def insert_vertex(self, uid: str, part: int, ring: int, after_index: int, x: float, y: float) -> None:
        s = self._state
        inst = s.instance(uid)
        outline = editing.inserted_vertex(inst, part, ring, after_index, x, y)
        s.edit(f"add a point to {inst.label}", run=s.with_instance(inst, outline=outline), selected=uid)

    def delete_vertex(self, uid: str, part: int, ring: int, index: int) -> None:
        """Delete a vertex (a triangle's is refused; see :func:`cepb_annotate.core.editing.deleted_vertex`)."""
        s = self._state
        inst = s.instance(uid)
        outline = editing.deleted_vertex(inst, part, ring, index)
        s.edit(f"delete a point of {inst.label}", run=s.with_instance(inst, outline=outline), selected=uid)

    # --- objects --------------------------------------------------------------------------

    def delete_instance(self, uid: str) -> None:
        """Remove an object (and its recorded outcome); ranks close the gap."""
        s = self._state
        inst = s.instance(uid)
        run = s.run
        outcomes = None
        if run.outcomes is not None:
            outcomes = {k: v for k, v in run.outcomes.items() if k != uid} or None
        rest = editing.dense_ranks([i for i in run.instances if i is not inst])
        new_run = dataclasses.replace(run, instances=rest, outcomes=outcomes)
        s.edit(f"delete {inst.label}", run=new_run, selected=None if s.selected == uid else s.selected)

    def set_object(self, uid: str, catalog_id: int | str) -> None:
        """Say which catalog object an instance is (its label becomes the catalog name)."""
        s = self._state
        inst = s.instance(uid)
        obj = self._catalog_object(catalog_id)
        s.edit(f"{inst.label} is {obj.name}", run=s.with_instance(inst, label=obj.name, catalog_id=obj.id))

    def set_hidden(self, uid: str, hidden: bool) -> None:
        """Mark an object as not visible at all (occluded fraction 1); its outline is kept."""
        if not isinstance(hidden, bool):
            raise EditError(f"hidden is true or false, got {hidden!r}")
        s = self._state
        inst = s.instance(uid)
        s.edit(f"mark {inst.label} {'hidden' if hidden else 'visible'}", run=s.with_instance(inst, hidden=hidden))

    def add_hidden(self, catalog_id: int | str) -> str:
        """Add an object that is in the box but cannot be seen (no outline); returns its uid.

        An outline being drawn without points is closed by the same step; one with points
        must be closed or cancelled first."""
        s = self._state
        s.run  # noqa: B018 - raises when there is no trial
        obj = self._catalog_object(catalog_id)
        if s.draft:
            raise EditError("an outline is being drawn: close or cancel it first")
        uid = s.new_uid()
        inst = Instance(uid, obj.name, (), depth=editing.back_rank(s.run), hidden=True, catalog_id=obj.id)
        run = dataclasses.replace(s.run, instances=(*s.run.instances, inst))
        s.edit(f"add hidden object {obj.name}", run=run, selected=uid, draft=None)
        return uid

    # --- depth -------------------------------------------------------------------------------

    def move_depth(self, uid: str, how: str) -> None:
        """``forward``/``backward`` one step or to the ``front``/``back`` (ties: see editing)."""
        s = self._state
        s.instance(uid)
        instances = editing.moved_depth(s.run.instances, uid, how)
        if instances == s.run.instances:
            return  # already there: no step
        where = {"front": "to the front", "back": "to the back", "forward": "one rank forward",
                 "backward": "one rank backward"}.get(how, how)
        s.edit(f"move {s.instance(uid).label} {where}", run=dataclasses.replace(s.run, instances=instances),
               selected=uid)

    def set_depth(self, uid: str, rank: int) -> None:
        """Put an object on a rank, tied with the objects there; ranks then 1..K."""
        s = self._state
        s.instance(uid)
        instances = editing.with_depth(s.run.instances, uid, rank)
        if instances == s.run.instances:
            return
        s.edit(f"{s.instance(uid).label} to rank {rank}", run=dataclasses.replace(s.run, instances=instances), selected=uid)

    def set_ranks(self, ranks: Mapping[str, int], label: str) -> None:
        """Give several objects their ranks as one undo step (an applied or flipped order);
        the objects not named keep theirs; ranks then 1..K."""
        s = self._state
        for uid in ranks:
            s.instance(uid)
        moved = tuple(dataclasses.replace(i, depth=ranks[i.uid]) if i.uid in ranks and ranks[i.uid] != i.depth else i
                      for i in s.run.instances)
        instances = editing.dense_ranks(moved)
        if instances == s.run.instances:
            return
        s.edit(label, run=dataclasses.replace(s.run, instances=instances))

    # --- the trial's own fields and the scene-wide ones -----------------------------------

    def _need_final_trial(self, what: str) -> None:
        if self.vision_photo is not None:
            raise EditError(f"a Vision photo is shown: it has no {what} (its result is the IoU with the prediction, "
                            "in the Vision tab); choose a trial in the Run tab first")

    def set_outcome(self, uid: str, outcome: str | None) -> None:
        """Record what the robot did with one object (None clears it).

        Clearing the last recorded outcome returns the trial to "not recorded" (no score).
        """
        self._need_final_trial("outcomes")
        s = self._state
        inst = s.instance(uid)
        if outcome is not None and outcome not in OUTCOMES:
            raise EditError(f"an outcome is one of {', '.join(OUTCOMES)}, got {outcome!r}")
        outcomes = dict(s.run.outcomes or {})
        if outcome is None:
            outcomes.pop(uid, None)
        else:
            outcomes[uid] = cast(Outcome, outcome)  # one of OUTCOMES, checked above
        s.edit(f"outcome of {inst.label}", run=dataclasses.replace(s.run, outcomes=outcomes or None))

    def set_outcomes(self, changes: Mapping[str, str | None], label: str = "outcomes") -> None:
        """Record several outcomes as one undo step (None clears one): "all placed", then
        the failures one by one."""
        self._need_final_trial("outcomes")
        s = self._state
        outcomes = dict(s.run.outcomes or {})
        for uid, outcome in changes.items():
            s.instance(uid)
            if outcome is not None and outcome not in OUTCOMES:
                raise EditError(f"an outcome is one of {', '.join(OUTCOMES)}, got {outcome!r}")
            if outcome is None:
                outcomes.pop(uid, None)
            else:
                outcomes[uid] = cast(Outcome, outcome)  # one of OUTCOMES, checked above
        s.edit(label, run=dataclasses.replace(s.run, outcomes=outcomes or None))

    def set_elapsed(self, value: float | str | None) -> None:
        """The whole task's elapsed time in seconds (None: not timed)."""
        self._need_final_trial("elapsed time of its own")
        elapsed = None if value is None else seconds(value, "the elapsed time", error=EditError)
        self._state.edit("elapsed time", run=dataclasses.replace(self.run, elapsed_s=elapsed))

    def set_stage(self, stage: str | None) -> None:
        self._need_final_trial("stage")
        if stage is not None and stage not in STAGES:
            raise EditError(f"a stage is one of {', '.join(STAGES)}, got {stage!r}")
        self._state.edit("stage", run=dataclasses.replace(self.run, stage=cast(Stage | None, stage)))

    def set_floor_corners(self, corners: Sequence[tuple[float, float]] | None) -> None:
        """The clear box's inner floor on this trial's photo: its four corners (photo
        pixels), or None to clear them; one undo step."""
        self._need_final_trial("box floor")
        if corners is not None:
            w, h = self.run.image.width, self.run.image.height
            if len(corners) != 4:
                raise EditError(f"the floor needs four corners, got {len(corners)}")
            for x, y in corners:
                if not (0 <= x <= w and 0 <= y <= h):
                    raise EditError(f"the floor corner {x:g},{y:g} is outside the {w}x{h} photo")
        value = None if corners is None else tuple((float(x), float(y)) for x, y in corners)
        self._state.edit("floor corners" if value is not None else "floor corners cleared",
                         run=dataclasses.replace(self.run, floor_corners=value))

    def set_subset(self, subset: int | str | None) -> None:
        """The subset of Table II (1-4 or ``"full"``; ``"2"`` is read as 2), or None."""
        self._need_final_trial("subset of its own")
        value = read_subset(subset, error=EditError)
        self._state.edit("subset", run=dataclasses.replace(self.run, subset=value))

    def set_detail(self, key: str, value: str | float | None) -> None:
        """One submission detail; empty text clears it, ``time_*_s`` fields are durations (:func:`~cepb_annotate.core.model.seconds`)."""
        if key not in SUBMISSION_FIELDS:
            raise EditError(f"a submission detail is one of {', '.join(SUBMISSION_FIELDS)}, got {key!r}")
        if isinstance(value, str):
            value = value.strip() or None
        if value is not None and key.startswith("time_"):
            value = seconds(value, f"the {key.removesuffix('_s').replace('_', ' ')}", error=EditError)
        values = dict(self.scene_file.details.values)
        if value is None:
            values.pop(key, None)
        else:
            values[key] = value
        self._state.edit(f"submission detail {key.removesuffix('_s').replace('_', ' ')}",
                         details=SubmissionDetails(values))

    def set_convention(self, convention: Convention) -> None:
        if not isinstance(convention, Convention):
            raise EditError(f"a convention is a Convention value, got {convention!r}")
        self._state.edit("convention", convention=convention)

    # --- trials ----------------------------------------------------------------------------

    def _leave_trial(self) -> None:
        """Before showing another trial: an outline being drawn is cancelled (undoably)."""
        s = self._state
        if s.has_run and s.draft is not None:
            self.cancel_draft()
        s.cursor.leave()

    def _show_trial(self, index: int) -> None:
        self._state.current = index
        self._state.vision = None
        self._state.draft = None
        self._state.bump()

    def show_vision(self, image_id: int) -> None:
        """Show a Vision photo (its image id) instead of the current trial: the outline
        tools then edit its labelled instance. Not an undo step."""
        s = self._state
        if vision_trial_of(s.scene_file, image_id) is None:
            raise EditError(f"no Vision trial has a photo with image id {image_id!r}")
        if s.vision == image_id:
            return
        self._leave_trial()
        s.vision = image_id
        s.draft = None
        s.bump()

    def add_vision_photo(self, index: int, image: Image, photo: bytes) -> int:
        """A photo for the Vision trial ``index`` (of the phase trials): one more configuration,
        unlabelled, shown at once; one undo step of the phases. Returns its image id (the
        image's, or the next free one when the session has used it)."""
        self.phases.vision(index)
        s = self._state
        image = dataclasses.replace(image, id=s.new_image_id(image.id))
        self.phases.add_photo(index, VisionView(image))
        self._photos.put(image.id, photo)
        self.show_vision(image.id)
        return image.id

    def leave_vision(self) -> None:
        """Show the current trial again instead of a Vision photo. Not an undo step."""
        if self._state.vision is None:
            return
        self._leave_trial()
        self._state.vision = None
        self._state.draft = None
        self._state.bump()

    def _check_trial(self, index: int) -> None:
        runs = self.scene_file.runs
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(runs):
            raise EditError(f"there are {len(runs)} trial(s), no trial number {index!r}")

    def add_run(self, image: Image, photo: bytes | None = None) -> int:
        """A new trial for a photo; it becomes current. Returns its index.

        An image id the session has used (even by a removed trial) is replaced by the next one.
        """
        s = self._state
        image = dataclasses.replace(image, id=s.new_image_id(image.id))
        self._leave_trial()
        s.scene_file = dataclasses.replace(s.scene_file, runs=(*s.scene_file.runs, Run(image)))
        if photo is not None:
            self._photos.put(image.id, photo)
        self._show_trial(len(s.scene_file.runs) - 1)
        return s.current

    def switch_run(self, index: int) -> None:
        self._check_trial(index)
        self._state.focus = "runs"  # undo is then this trial's
        if index == self.current and self._state.vision is None:
            return
        self._leave_trial()
        self._show_trial(index)

    def remove_run(self, index: int) -> None:
        """Remove a trial; undo (from the trial shown next) puts it back."""
        self._check_trial(index)
        s = self._state
        if len(s.scene_file.runs) == 1:
            raise EditError("a scene file keeps at least one trial; add another before removing this one")
        gone = s.scene_file.runs[index]
        if s.vision is not None:
            self.leave_vision()  # the removal is a step of the trials' history, not the photo's
        if index == s.current:
            self._leave_trial()
            s.current = index - 1 if index > 0 else 1
        s.record(f"remove trial {gone.image.file_name}", Snapshot(insert_run=(index, gone)),
                 Snapshot(drop_run=gone.image.id))

    def import_result(
        self, result: ImportResult, photos: Mapping[str, bytes] | None = None, *, replace: bool = False
    ) -> int:
        """Add the trials of an :class:`~cepb_annotate.formats.shapes.ImportResult`; the first becomes current.

        An image id the session has used (even by a removed trial) is renumbered. The session's convention is kept and
        only empty submission details (and phases' own video and times) are filled in; the import's notes show in the
        trials' warnings. Photos come from the result (a ZIP's ``images/``) and from
        ``photos`` (keyed by file name). ``replace=True`` opens the import instead (convention and
        details included), like :meth:`replace_scene_file`. Returns the first new index.
        """
        s = self._state
        imported = result.scene_file
        notes = {r.image.id: (*result.file_notes, *result.notes.get(r.image.id, ())) for r in imported.runs}
        all_photos = {**result.photos, **(photos or {})}
        if replace:
            self.replace_scene_file(imported, all_photos)
            self._photos.notes.update({k: v for k, v in notes.items() if v})
            return 0
        by_id = photos_by_id(imported, all_photos)
        new_runs = []
        for run in imported.runs:
            original = run.image.id
            image_id = s.new_image_id(original)
            if image_id != original:
                run = dataclasses.replace(run, image=dataclasses.replace(run.image, id=image_id))
            if original in by_id:
                self._photos.put(image_id, by_id[original])
            if notes[original]:
                self._photos.notes[image_id] = notes[original]
            new_runs.append(run)
        new_trials = []
        for trial in imported.phase_trials:
            if isinstance(trial, VisionTrial):
                views = []
                for view in trial.views:
                    image_id = s.new_image_id(view.image.id)
                    if view.image.id in by_id:
                        self._photos.put(image_id, by_id[view.image.id])
                    views.append(dataclasses.replace(view, image=dataclasses.replace(view.image, id=image_id)))
                trial = dataclasses.replace(trial, views=tuple(views))
            new_trials.append(trial)
        s.saw_uids(filed_photos(imported))
        if not new_runs and not new_trials:
            raise EditError("the file holds no trial to import")
        if new_runs:
            self._leave_trial()
        details = dict(imported.details.values)
        details.update({k: v for k, v in s.scene_file.details.values.items() if v not in (None, "")})
        own = {p: dict(v) for p, v in imported.phase_details.values.items()}  # a phase's own, likewise
        for phase, values in s.scene_file.phase_details.values.items():
            own.setdefault(phase, {}).update(values)
        first = len(s.scene_file.runs)
        s.scene_file = dataclasses.replace(
            s.scene_file, runs=(*s.scene_file.runs, *new_runs), details=SubmissionDetails(details),
            phase_details=PhaseTestDetails(own),
            phase_trials=(*s.scene_file.phase_trials, *new_trials),
            configurations=merged_configurations(s.scene_file.configurations, imported.configurations),
        )
        if new_runs:
            self._show_trial(first)
        else:
            s.bump()
        return first

    def replace_scene_file(
        self, scene_file: SceneFile, photos: Mapping[int, bytes] | Mapping[str, bytes] | None = None
    ) -> None:
        """Open another scene file: trials, histories and notes start afresh (not undoable)."""
        self._state.open(scene_file)
        self._photos.by_id = photos_by_id(scene_file, photos or {})
        self._photos.notes.clear()
        self._photos.missing.clear()
        self._numbers.forget()
        if self.writer is not None:
            self.writer.forget_photos()
        self._state.bump()

    # --- the session file -------------------------------------------------------------------

    def snapshot(self) -> SessionState:
        """The whole editing state as frozen values, undo histories included.

        Cheap (it copies references, not the scene): call it under the app's lock and
        encode it outside. ``photo_files`` is left empty: which file of the photos folder
        holds which photo is the session file writer's business.
        """
        s = self._state
        return SessionState(
            scene_file=s.scene_file, current=s.current, selected=s.selected, draft=s.draft,
            draft_object=s.draft_object, uid_floor=s.uid_floor, image_floor=s.image_floor,
            notes=dict(self._photos.notes), vision=self.vision_photo,
            histories={k: (h.undo_steps, h.redo_steps) for k, h in s.histories.items()},
        )  # fmt: skip

    @classmethod
    def from_state(
        cls,
        state: SessionState,
        *,
        catalog: Catalog,
        photos: Mapping[int, bytes] | None = None,
        missing_photos: Mapping[int, str] | None = None,
        writer: autosave.SessionWriter | None = None,
    ) -> Session:
        """A session in the state :meth:`snapshot` took (the inverse: ``from_state(s.snapshot())``
        edits on as ``s`` would). ``missing_photos`` are notes for photos that could not be read."""
        session = cls(state.scene_file, catalog=catalog, photos=photos)
        s = session._state
        if state.scene_file.runs:
            s.current = min(max(state.current, 0), len(state.scene_file.runs) - 1)
        s.histories = {k: History(undo, redo) for k, (undo, redo) in state.histories.items()}
        s.uid_floor = max(s.uid_floor, state.uid_floor)
        s.image_floor = max(s.image_floor, state.image_floor)
        if state.vision is not None and vision_trial_of(state.scene_file, state.vision) is not None:
            s.vision = state.vision  # the Vision photo shown when the file was written
        s.selected, s.draft, s.draft_object = state.selected, state.draft, state.draft_object
        if s.selected is not None and (not s.has_run or s.find(s.selected) is None):
            s.selected = None
        session._photos.notes = dict(state.notes)
        session._photos.missing = dict(missing_photos or {})
        session.writer = writer
        if writer is not None:
            writer.saved_version = session.version
        return session

    def save(self) -> Path | None:
        """Write the session file now (atomically); None when the session has no path."""
        if self.writer is None:
            return None
        return self.writer.write(self.writer.capture(self.snapshot(), self._photos.by_id, self.version))

    @classmethod
    def restore(cls, path: Path | str, *, catalog: Catalog, inputs: Sequence[Path | str] = ()) -> Session:
        """Open a session file: scene, current trial, selection, draft and undo histories.

        Photos are read from the folder beside it; a missing one leaves its trial
        without a photo and a warning. Raises :class:`~cepb_annotate.core.errors.FormatError`
        for a file that is not a readable session file (the file is left untouched).
        """
        path = Path(path)
        state = autosave.read_session(path)
        photos, missing = autosave.load_photos(path, state)
        writer = autosave.SessionWriter(path, inputs, photo_files=state.photo_files, written=photos)
        return cls.from_state(state, catalog=catalog, photos=photos, missing_photos=missing, writer=writer)


def merged_configurations(ours: Configurations, theirs: Configurations) -> Configurations:
    """Configuration lists after an import: each object's names, ours first, then the
    imported names we do not have yet; the list's origin is ours when we have one."""
    names = dict(ours.names)
    for object_id, extra in theirs.names.items():
        have = names.get(object_id, ())
        names[object_id] = (*have, *(n for n in extra if n not in have))
    return Configurations(names=names, imported_from=ours.imported_from or theirs.imported_from)
