"""The edits of the intermediate phases: Vision, Picking and UnknownPicking trials, the
configuration lists.

:class:`PhaseEdits` is a part of the :class:`~cepb_annotate.session.session.Session`
(``session.phases``). Every operation checks its arguments (a user mistake raises
:class:`~cepb_annotate.core.editing.EditError` and changes nothing) and is one named undo
step of the phases' history (:meth:`EditState.edit_phases
<cepb_annotate.session.state.EditState.edit_phases>`): Z after an edit here undoes it,
whatever trial the Run tab shows. Trials are addressed by their index in
``scene_file.phase_trials``, attempts by their index in the trial.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Final, cast

from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.editing import EditError
from cepb_annotate.core.errors import InvalidValue
from cepb_annotate.core.model import (
    INTERMEDIATE_PHASES,
    PHASE_DETAIL_FIELDS,
    PHASES,
    OUTCOME_TEXT,
    PHASE_NAME,
    POSITION_TEXT,
    POSITIONS,
    Position,
    Attempt,
    Configurations,
    Outcome,
    PhaseTrial,
    PickingPhase,
    PickingTrial,
    VisionTrial,
    VisionView,
    read_subset,
    seconds,
)
from cepb_annotate.core.picking import check_outcome, completed_grid, grid_attempts, missing_cells
from cepb_annotate.session.history import Snapshot
from cepb_annotate.session.state import EditState


class _Keep:
    """The default of :meth:`PhaseEdits.set_attempt`'s fields: leave as it is."""


KEEP: Final = _Keep()


class PhaseEdits:
    """Edits of the intermediate phases, each one undo step (see the module docstring)."""

    def __init__(self, state: EditState, catalog: Catalog) -> None:
        self._state = state
        self._catalog = catalog

    # --- reading ------------------------------------------------------------------------

    @property
    def trials(self) -> tuple[PhaseTrial, ...]:
        return self._state.scene_file.phase_trials

    @property
    def configurations(self) -> Configurations:
        return self._state.scene_file.configurations

    def trial(self, index: int) -> PhaseTrial:
        trials = self.trials
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(trials):
            raise EditError(f"there are {len(trials)} phase trial(s), no phase trial number {index!r}")
        return trials[index]

    def picking(self, index: int) -> PickingTrial:
        trial = self.trial(index)
        if not isinstance(trial, PickingTrial):
            raise EditError(f"phase trial {index + 1} is a Vision trial: it has photos, not attempts")
        return trial

    def title(self, index: int) -> str:
        """``Picking trial 2``: the trial numbered within its phase, as the bundle numbers it."""
        trial = self.trial(index)
        n = sum(1 for t in self.trials[: index + 1] if t.phase == trial.phase)
        return f"{PHASE_NAME[trial.phase]} trial {n}"

    def focus(self) -> None:
        """The user works on the phases: undo and redo now use their history. Not an undo step."""
        if self._state.focus != "phases":
            self._state.focus = "phases"
            self._state.bump()

    # --- trials ---------------------------------------------------------------------------

    def _replace(self, label: str, index: int, trial: PhaseTrial) -> None:
        old = self.trial(index)
        self._state.edit_phases(f"{label} ({self.title(index)})", Snapshot(phase_trial=(index, old)),
                                Snapshot(phase_trial=(index, trial)))

    def add_trial(self, phase: str, subset: int | str | None = None) -> int:
        """A new Vision, Picking or UnknownPicking trial, after the others; returns its index.

        A Picking trial gets its grid at once: every object of the subset (UnknownPicking:
        the generalization items, subset 2 when none is given) in the five positions and
        each configuration named so far. A Vision trial starts without photos.
        """
        if phase not in INTERMEDIATE_PHASES:
            raise EditError(f"an intermediate phase is one of {', '.join(INTERMEDIATE_PHASES)}, got {phase!r}")
        value = read_subset(subset, error=EditError)
        trial: PhaseTrial
        if phase == "vision":
            trial = VisionTrial(subset=value)
        else:
            if phase == "unknown_picking" and value is None:
                value = 2
            if phase == "unknown_picking" and value != 2:
                raise EditError(f"UnknownPicking tries Table I's generalization items, subset 2 (got subset {value})")
            if phase == "picking" and value is None:
                raise EditError("choose the Picking trial's subset first: its grid is the subset's objects")
            empty = PickingTrial(phase=cast(PickingPhase, phase), subset=value)
            trial = dataclasses.replace(empty, attempts=grid_attempts(empty, self._catalog, self.configurations))
        index = len(self.trials)
        n = 1 + sum(1 for t in self.trials if t.phase == phase)
        self._state.edit_phases(f"add {PHASE_NAME[phase]} trial {n}", Snapshot(drop_phase_trial=index),
                                Snapshot(insert_phase_trial=(index, trial)))
        return index

    def vision(self, index: int) -> VisionTrial:
        trial = self.trial(index)
        if not isinstance(trial, VisionTrial):
            raise EditError(f"phase trial {index + 1} is a {PHASE_NAME[trial.phase]} trial: it has attempts, not photos")
        return trial

    def set_predictions(self, index: int, trial: VisionTrial, source: str) -> None:
        """A Vision trial's predictions (and the photos' times) replaced by those of ``trial``,
        the same trial matched to a predictions file (``source``: its name, for the undo label)."""
        now = self.vision(index)
        if [v.image.id for v in trial.views] != [v.image.id for v in now.views]:
            raise EditError("the predictions were matched to other photos than the trial's: load them again")
        self._replace(f"predictions from {source}", index, trial)

    def add_photo(self, index: int, view: VisionView) -> None:
        """One more configuration of a Vision trial: its photo (unlabelled until outlined)."""
        trial = self.vision(index)
        if any(v.image.id == view.image.id for v in trial.views):
            raise EditError(f"the trial has a photo with image id {view.image.id} already")
        if any(v.image.file_name == view.image.file_name for v in trial.views):
            raise EditError(f"the trial has a photo named {view.image.file_name!r} already")
        self._replace(f"add the photo {view.image.file_name}", index,
                      dataclasses.replace(trial, views=(*trial.views, view)))

    def set_view_configuration(self, index: int, image_id: int, name: str | None) -> None:
        """The configuration a Vision photo shows (a name of its object's list; None: not named)."""
        trial = self.vision(index)
        views = list(trial.views)
        k = next((n for n, v in enumerate(views) if v.image.id == image_id), None)
        if k is None:
            raise EditError(f"the trial has no photo with image id {image_id!r}")
        view = views[k]
        if name is not None:
            name = " ".join(name.split())
            inst = view.instance
            names = self.configurations.names.get(inst.catalog_id, ()) if inst and inst.catalog_id is not None else ()
            if inst is None or inst.catalog_id is None:
                raise EditError("outline the photo's object first: a configuration is one of its object's")
            if name not in names:
                obj = self._catalog.get(inst.catalog_id)
                listed = ", ".join(names) if names else "none named yet"
                raise EditError(f"{name!r} is not a configuration of {obj.name} ({listed}): name it first")
        if view.configuration == name:
            return
        views[k] = dataclasses.replace(view, configuration=name)
        self._replace(f"configuration of {view.image.file_name}", index, dataclasses.replace(trial, views=tuple(views)))

    def remove_trial(self, index: int) -> None:
        """Remove a phase trial (Z brings it back)."""
        title, trial = self.title(index), self.trial(index)
        self._state.edit_phases(f"remove {title}", Snapshot(insert_phase_trial=(index, trial)),
                                Snapshot(drop_phase_trial=index))

    def set_subset(self, index: int, subset: int | str | None) -> None:
        """The trial's subset (1-4 or full). A Picking trial's grid is not changed:
        :meth:`complete_grid` adds the new subset's cells."""
        value = read_subset(subset, error=EditError)
        self._replace("subset", index, dataclasses.replace(self.trial(index), subset=value))

    def set_elapsed(self, index: int, value: float | str | None) -> None:
        """The whole trial's time in seconds (None: not measured; then the attempts' times add up)."""
        elapsed = None if value is None else seconds(value, "the elapsed time", error=EditError)
        self._replace("elapsed time", index, dataclasses.replace(self.trial(index), elapsed_s=elapsed))

    def complete_grid(self, index: int) -> int:
        """Add the grid's cells the trial has no attempt for (the subset's objects x positions
        x configurations named since; an object's unrecorded attempts without configuration
        give way to its named ones); returns how many cells were added."""
        trial = self.picking(index)
        attempts = completed_grid(trial, self._catalog, self.configurations)
        added = missing_cells(trial, self._catalog, self.configurations)
        if attempts != trial.attempts:
            self._replace("complete the grid", index, dataclasses.replace(trial, attempts=attempts))
        return added

    # --- attempts -------------------------------------------------------------------------

    def describe(self, index: int, attempt: int) -> str:
        """``Mug at the front-left corner, upright``."""
        return self._words(self._attempt(self.picking(index), attempt))

    def _words(self, a: Attempt) -> str:
        obj = self._catalog.match(a.catalog_id)
        name = obj.name if obj is not None else f"Table I id {a.catalog_id}"
        where = POSITION_TEXT[a.position]
        where = f"in the {where}" if a.position == "middle" else f"at the {where}"
        return f"{name} {where}" + (f", {a.configuration}" if a.configuration else "")

    @staticmethod
    def _attempt(trial: PickingTrial, attempt: int) -> Attempt:
        if isinstance(attempt, bool) or not isinstance(attempt, int) or not 0 <= attempt < len(trial.attempts):
            raise EditError(f"the trial has {len(trial.attempts)} attempt(s), no attempt number {attempt!r}")
        return trial.attempts[attempt]

    def set_attempt(
        self,
        index: int,
        attempt: int,
        *,
        outcome: str | _Keep | None = KEEP,
        time_s: float | str | _Keep | None = KEEP,
        note: str | _Keep = KEEP,
    ) -> None:
        """Record one attempt's outcome (None clears it), time in seconds (None: not
        measured) or note; each call is one undo step."""
        trial = self.picking(index)
        a = self._attempt(trial, attempt)
        changes: dict[str, object] = {}
        what = []
        if not isinstance(outcome, _Keep):
            if outcome is not None:
                self._check(trial, outcome)
            changes["outcome"] = outcome
            what.append("outcome")
        if not isinstance(time_s, _Keep):
            changes["time_s"] = None if time_s is None or time_s == "" else seconds(time_s, "the attempt's time",
                                                                                   error=EditError)
            what.append("time")
        if not isinstance(note, _Keep):
            if not isinstance(note, str):
                raise EditError(f"a note is text, got {note!r}")
            changes["note"] = note.strip()
            what.append("note")
        if not changes:
            return
        attempts = list(trial.attempts)
        attempts[attempt] = dataclasses.replace(a, **changes)  # type: ignore[arg-type]
        label = f"{' and '.join(what)} of {self.describe(index, attempt)}"
        self._replace(label, index, dataclasses.replace(trial, attempts=tuple(attempts)))

    def add_attempt(self, index: int, catalog_id: int, position: str, configuration: str | None,
                    outcome: str | None = None) -> int:
        """One more attempt (a cell of the grid that had none), placed among its object's
        and configuration's attempts in the positions' order; returns its index."""
        trial = self.picking(index)
        if outcome is not None:
            self._check(trial, outcome)
        try:
            new = Attempt(catalog_id, cast(Position, position), configuration, cast(Outcome | None, outcome))
        except InvalidValue as e:
            raise EditError(str(e)) from None
        same = [k for k, a in enumerate(trial.attempts) if (a.catalog_id, a.configuration) == (catalog_id, configuration)]
        later = [k for k in same if POSITIONS.index(trial.attempts[k].position) > POSITIONS.index(position)]
        at = later[0] if later else (same[-1] + 1 if same else len(trial.attempts))
        attempts = (*trial.attempts[:at], new, *trial.attempts[at:])
        label = f"add an attempt: {self._words(new)}" + (f", {OUTCOME_TEXT[outcome]}" if outcome else "")
        self._replace(label, index, dataclasses.replace(trial, attempts=attempts))
        return at

    def remove_attempt(self, index: int, attempt: int) -> None:
        """Take an attempt out of the trial (its cell of the grid is then empty; Z brings it back)."""
        trial = self.picking(index)
        gone = self._attempt(trial, attempt)
        attempts = (*trial.attempts[:attempt], *trial.attempts[attempt + 1:])
        self._replace(f"remove the attempt {self._words(gone)}", index, dataclasses.replace(trial, attempts=attempts))

    def _check(self, trial: PickingTrial, outcome: str) -> None:
        try:
            check_outcome(trial.phase, outcome)
        except InvalidValue as e:
            raise EditError(str(e)) from None

    def set_outcomes(self, index: int, changes: Mapping[int, str | None], label: str) -> None:
        """Several attempts' outcomes as one undo step (None clears one)."""
        trial = self.picking(index)
        attempts = list(trial.attempts)
        for k, outcome in changes.items():
            a = self._attempt(trial, k)
            if outcome is not None:
                self._check(trial, outcome)
            attempts[k] = dataclasses.replace(a, outcome=cast(Outcome | None, outcome))
        self._replace(label, index, dataclasses.replace(trial, attempts=tuple(attempts)))

    # --- configurations -------------------------------------------------------------------

    def set_configurations(self, object_id: int | str, names: tuple[str, ...] | list[str] | str) -> None:
        """Name an object's configurations (a list, or text separated by commas or
        semicolons; empty: none). Attempts already made keep theirs."""
        obj = self._catalog.resolve(object_id)
        if obj.equipment:
            raise EditError(f"{obj.name} is equipment: it has no configurations to test")
        if isinstance(names, str):
            names = [n for part in names.replace(";", ",").split(",") if (n := " ".join(part.split()))]
        clean = tuple(" ".join(n.split()) for n in names)
        if any(not n for n in clean):
            raise EditError("a configuration needs a name")
        dup = sorted({n for n in clean if clean.count(n) > 1})
        if dup:
            raise EditError(f"{obj.name}: the configuration {', '.join(map(repr, dup))} is named twice")
        lists = dict(self.configurations.names)
        if clean:
            lists[obj.id] = clean
        else:
            lists.pop(obj.id, None)
        new = Configurations(names=lists, imported_from=self.configurations.imported_from)
        self._state.edit_phases(f"configurations of {obj.name}", Snapshot(configurations=self.configurations),
                                Snapshot(configurations=new))

    # --- each phase's own submission details ------------------------------------------------

    def set_phase_detail(self, phase: str, key: str, value: float | str | None) -> None:
        """One phase's own video or time (:data:`PHASE_DETAIL_FIELDS`); empty text or None
        clears it, so the phase's leaderboard entry uses the system's value again."""
        if phase not in PHASES:
            raise EditError(f"a phase is one of {', '.join(PHASES)}, got {phase!r}")
        if key not in PHASE_DETAIL_FIELDS:
            raise EditError(f"a detail of one phase is one of {', '.join(PHASE_DETAIL_FIELDS)}, got {key!r}")
        if isinstance(value, str):
            value = value.strip() or None
        if value is not None and key != "video":
            value = seconds(value, f"the {key.removesuffix('_s').replace('_', ' ')} of the {PHASE_NAME[phase]} test",
                            error=EditError)
        if value is not None and key == "video" and not isinstance(value, str):
            raise EditError(f"{PHASE_NAME[phase]}'s video is a file name or link, got {value!r}")
        old = self._state.scene_file.phase_details
        new = old.with_value(phase, key, value)
        what = "video" if key == "video" else key.removesuffix("_s").replace("_", " ")
        self._state.edit_phases(f"{PHASE_NAME[phase]} {what}" + (" cleared" if value is None else ""),
                                Snapshot(phase_details=old), Snapshot(phase_details=new))
