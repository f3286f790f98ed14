"""The edits of a Sequential trial's (Stage 3) pick sequence, placing order and overrides.

:class:`SequenceEdits` is a part of the :class:`~cepb_annotate.session.session.Session`
(``session.sequence``). Each operation edits the current trial (a :class:`~cepb_annotate.core.model.Run`)
and is one named undo step of its history, as every other edit of a trial; a user
mistake raises :class:`~cepb_annotate.core.editing.EditError` and changes nothing. How
the outcomes are checked against the sequence is :func:`cepb_annotate.core.sequence.check_sequence`'s
business: these only record the facts.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.editing import EditError
from cepb_annotate.core.errors import CatalogError
from cepb_annotate.core.model import Run
from cepb_annotate.session.state import EditState


class SequenceEdits:
    """Stage 3's facts of the current trial, each edit one undo step."""

    def __init__(self, state: EditState, catalog: Catalog) -> None:
        self._state = state
        self._catalog = catalog

    def _run(self) -> Run:
        if self._state.vision_trial() is not None:
            raise EditError("a Vision photo is shown: it has no pick sequence; choose a trial in the Run tab first")
        return self._state.run

    def _name(self, run: Run, uid: str) -> str:
        return self._catalog.describe(run.instance(uid))

    def parse_sequence(self, text: str) -> tuple[int, ...] | None:
        """Typed objects (names, aliases or Table I ids, separated by commas, semicolons or
        new lines) as a pick sequence; None for empty text."""
        items = [" ".join(t.split()) for t in text.replace(";", ",").replace("\n", ",").split(",")]
        items = [t for t in items if t]
        if not items:
            return None
        ids: list[int] = []
        for k, item in enumerate(items, 1):
            try:
                obj = self._catalog.resolve(int(item.lstrip("#")) if item.lstrip("#").isdigit() else item)
            except CatalogError as e:
                raise EditError(f"pick sequence, object {k} ({item!r}): {e}") from None
            if obj.equipment:
                raise EditError(f"pick sequence, object {k}: {obj.name} is equipment, not an object of the benchmark")
            if obj.id in ids:
                raise EditError(f"pick sequence, object {k}: {obj.name} is already number {ids.index(obj.id) + 1}")
            ids.append(obj.id)
        return tuple(ids)

    def set_sequence(self, sequence: Sequence[int] | str | None) -> None:
        """The predefined pick sequence (Table I ids, or typed text; None: not recorded)."""
        run = self._run()
        ids = self.parse_sequence(sequence) if isinstance(sequence, str) else (
            None if sequence is None else tuple(sequence))
        if ids is not None:
            for k, object_id in enumerate(ids, 1):
                obj = self._catalog.match(object_id)
                if obj is None or obj.equipment:
                    raise EditError(f"pick sequence, object {k}: no object of the benchmark has Table I id {object_id!r}")
            if len(set(ids)) != len(ids):
                raise EditError("the pick sequence names an object twice")
        self._state.edit("pick sequence", run=dataclasses.replace(run, sequence=ids))

    def place_next(self, uid: str) -> None:
        """The robot placed this object now: its outcome is "placed" and it goes last in the
        placing order (moved there if it was in it already)."""
        run = self._run()
        self._state.instance(uid)
        order = tuple(u for u in (run.placed_order or ()) if u != uid) + (uid,)
        outcomes = {**(run.outcomes or {}), uid: "placed"}
        self._state.edit(f"{self._name(run, uid)} placed, number {len(order)}",
                         run=dataclasses.replace(run, placed_order=order, outcomes=outcomes))

    def unplace(self, uid: str) -> None:
        """Take an object out of the placing order (its outcome stays as recorded)."""
        run = self._run()
        self._state.instance(uid)
        if uid not in (run.placed_order or ()):
            raise EditError(f"{self._name(run, uid)} is not in the placing order")
        order = tuple(u for u in (run.placed_order or ()) if u != uid) or None
        self._state.edit(f"{self._name(run, uid)} out of the placing order", run=dataclasses.replace(run, placed_order=order))

    def order_as_sequence(self) -> None:
        """The placing order of every placed object, in the pick sequence's order (the objects
        not in the sequence after, in depth order): the robot kept to the sequence."""
        run = self._run()
        if run.sequence is None:
            raise EditError("record the pick sequence first")
        rank = {object_id: k for k, object_id in enumerate(run.sequence)}
        placed = [i for i in run.instances if (run.outcomes or {}).get(i.uid) == "placed"]
        if not placed:
            raise EditError("no object is placed yet: record the outcomes first")
        placed.sort(key=lambda i: (rank.get(i.catalog_id, len(rank)) if i.catalog_id is not None else len(rank),
                                   i.depth, i.uid))
        self._state.edit("placing order as the pick sequence",
                         run=dataclasses.replace(run, placed_order=tuple(i.uid for i in placed)))

    def set_override(self, uid: str, reason: str | None) -> None:
        """Keep an object placed out of the sequence's order as placed, for this reason
        (None or empty: no override; the check then counts it as "sequence not respected")."""
        run = self._run()
        self._state.instance(uid)
        overrides = dict(run.sequence_overrides)
        text = " ".join((reason or "").split())
        if text:
            overrides[uid] = text
        else:
            overrides.pop(uid, None)
        self._state.edit(f"sequence override of {self._name(run, uid)}",
                         run=dataclasses.replace(run, sequence_overrides=overrides))
