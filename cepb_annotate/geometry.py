"""Occluded fractions of outlined objects, from scratch or incrementally.

Pure shapely/numpy: no file access, no viser, no cv2. The validity policy lives in
:mod:`cepb_annotate.outlines` and is re-exported here (``clean_outline``,
``outline_to_geometry``, ``outline_area``, ``outline_contains``, ``Repair``).

**Occluded fraction** (``spec/metric.md`` formula 1)::

    x_i = area(P_i ∩ U_i) / area(P_i),   U_i = ∪ { P_j : j ≠ i, rank_j <= rank_i }

computed as ``area(∪_j (P_i ∩ P_j)) / area(P_i)`` over the occluders ``j`` whose
bounding boxes overlap ``P_i``. Every piece lies inside ``P_i``, so each union is
small, and each overlapping pair is intersected once, then cached.

* A *hidden* instance has ``x = 1`` whatever its outline; its outline is ignored and
  occludes nothing (it cannot be seen, so it covers nothing that can be seen).
* An instance that is not hidden and has no usable outline (none drawn, or one whose
  every ring the policy rejects) cannot be measured: it is left out of the result and
  occludes nothing. :mod:`cepb_annotate.checks` names it, and
  :mod:`cepb_annotate.scoring` computes no clutter factor until it is outlined or
  marked hidden, so no number is silently wrong.
* Objects on the same rank occlude each other. Ranks are numbers, so "i in front of
  j in front of i" cannot be expressed and the result is always well defined.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from cepb_annotate.model import Instance, Outline
from cepb_annotate.outlines import (
    AREA_TOLERANCE,
    MIN_RING_AREA,
    Repair,
    clean_outline,
    outline_area,
    outline_contains,
    outline_to_geometry,
)

__all__ = [
    "AREA_TOLERANCE",
    "MIN_RING_AREA",
    "OcclusionEngine",
    "Repair",
    "clean_outline",
    "occluded_fractions",
    "outline_area",
    "outline_contains",
    "outline_to_geometry",
]


@dataclass(frozen=True)
class _Shape:
    """One instance's geometry; ``version`` changes whenever its outline does."""

    outline: Outline
    geom: BaseGeometry
    area: float
    bounds: tuple[float, float, float, float]
    version: int


@dataclass(frozen=True)
class _Result:
    """A computed fraction and what it was computed from."""

    version: int
    rank: int
    occluders: Mapping[str, int]
    """uid -> outline version of every occluder whose box overlaps this object's box."""
    x: float


class OcclusionEngine:
    """Occluded fractions that follow a changing list of instances.

    ``update(instances)`` compares the new list with the previous one by uid, outline,
    depth rank and hidden flag, and recomputes only the objects whose own outline or
    rank changed or whose occluders (or one of their outlines) changed:

    * many changes (a new scene): one front-to-back sweep over the ranks, keeping the
      union ``U`` of everything in front, so that ``visible_i = area(U ∪ P_i) - area(U)``;
    * a few changed objects: ``area(∪_j (P_i ∩ P_j)) / area(P_i)`` over the occluders;
    * while one object is being dragged (changed in two updates in a row), each step
      costs one overlay per affected object: the moved object is intersected with the
      cached union of everything in front of it, and every object behind it has its
      visible part without the moved object cached, so only ``area(V_i - P_k)`` is new.

    >>> sq = lambda x0: (((x0, 0.0), (x0 + 2, 0.0), (x0 + 2, 2.0), (x0, 2.0)),)
    >>> engine = OcclusionEngine([Instance("a", "A", (sq(0),), depth=1), Instance("b", "B", (sq(1),), depth=2)])
    >>> engine.fractions()
    {'a': 0.0, 'b': 0.5}
    >>> engine.update([Instance("a", "A", (sq(0),), depth=1), Instance("b", "B", (sq(1.5),), depth=2)])
    {'a': 0.0, 'b': 0.25}
    >>> engine.recomputed
    ('b',)
    """

    def __init__(self, instances: Sequence[Instance] = ()):
        self._shapes: dict[str, _Shape] = {}
        self._results: dict[str, _Result] = {}
        self._moved: frozenset[str] = frozenset()
        # Drag caches, one entry per object: key -> geometry.
        self._front: dict[str, tuple[tuple, BaseGeometry]] = {}
        self._without: dict[str, tuple[tuple, BaseGeometry]] = {}
        self._next_version = 0
        self._fractions: dict[str, float] = {}
        self.recomputed: tuple[str, ...] = ()
        """The uids whose fraction the last update recomputed (for tests and benchmarks)."""
        self.update(instances)

    def fractions(self) -> dict[str, float]:
        """The fractions of the last update (a copy)."""
        return dict(self._fractions)

    def _shape(self, inst: Instance) -> _Shape | None:
        old = self._shapes.get(inst.uid)
        if old is not None and (old.outline is inst.outline or old.outline == inst.outline):
            return old
        geom = outline_to_geometry(inst.outline)
        self._next_version += 1
        if geom.is_empty:
            return None
        return _Shape(inst.outline, geom, float(geom.area), tuple(geom.bounds), self._next_version)

    def update(self, instances: Sequence[Instance]) -> dict[str, float]:
        """Recompute what the change from the previous list requires; returns uid -> fraction."""
        old_shapes = self._shapes
        shapes: dict[str, _Shape] = {}
        for inst in instances:
            if not inst.hidden:
                shape = self._shape(inst)
                if shape is not None:
                    shapes[inst.uid] = shape
        self._shapes = shapes
        live = [i for i in instances if i.uid in shapes]
        occluder_lists = _occluder_lists(live, shapes)
        moved = frozenset(u for u, s in shapes.items() if u not in old_shapes or old_shapes[u].version != s.version)

        results: dict[str, _Result] = {}
        todo: list[tuple[Instance, dict[str, int]]] = []
        for inst, occ in zip(live, occluder_lists):
            sig = {u: shapes[u].version for u in occ}
            old = self._results.get(inst.uid)
            if old is not None and old.version == shapes[inst.uid].version and old.occluders == sig:
                results[inst.uid] = old
            else:
                todo.append((inst, sig))

        dragging = moved & self._moved  # changed in this update and in the previous one
        plans = [(inst, sig, self._plan(inst, sig, shapes, dragging)) for inst, sig in todo]
        # Recomputing an object from its pieces costs about as much as a few steps of the
        # sweep; past a handful of them, one sweep over everything is cheaper.
        if sum(1 for *_, plan in plans if plan is None) > max(3, len(live) // 6):
            xs = _sweep(live, shapes, occluder_lists)
            for inst, sig in todo:
                results[inst.uid] = _Result(shapes[inst.uid].version, inst.depth, sig, xs[inst.uid])
        else:
            for inst, sig, plan in plans:
                me = shapes[inst.uid]
                if plan is None:
                    x = _covered_fraction(me, [shapes[u].geom for u in sig])
                elif plan[0] == "dragged":
                    x = self._dragged(inst, me, shapes, live)
                else:
                    x = self._behind_dragged(inst, me, sig, plan[1], shapes)
                results[inst.uid] = _Result(me.version, inst.depth, sig, x)

        self._results = results
        self._moved = moved
        self._front = {u: v for u, v in self._front.items() if u in moved}
        self._without = {u: v for u, v in self._without.items() if u in results and v[0][1] in moved}
        self.recomputed = tuple(inst.uid for inst, _ in todo)
        fractions = {inst.uid: results[inst.uid].x for inst in live}
        for inst in instances:
            if inst.hidden:
                fractions[inst.uid] = 1.0
        self._fractions = fractions
        return dict(fractions)

    def _plan(self, inst: Instance, sig: dict[str, int], shapes, dragging: frozenset[str]) -> tuple | None:
        """``("dragged",)``, ``("behind", uid of the dragged occluder)``, or None (from pieces)."""
        old = self._results.get(inst.uid)
        if old is None:
            return None
        if inst.uid in dragging and old.rank == inst.depth:
            return ("dragged",)
        if old.version == shapes[inst.uid].version:
            changed = {u for u in sig.keys() | old.occluders.keys() if sig.get(u) != old.occluders.get(u)}
            if len(changed) == 1 and changed <= dragging:
                return ("behind", changed.pop())
        return None

    def _dragged(self, inst: Instance, me: _Shape, shapes, live) -> float:
        """The moved object itself: intersect it with the cached union of all in front."""
        front = [(i.uid, shapes[i.uid].version) for i in live if i.uid != inst.uid and i.depth <= inst.depth]
        key = (inst.depth, tuple(front))
        cached = self._front.get(inst.uid)
        if cached is None or cached[0] != key:
            union = shapely.union_all([shapes[u].geom for u, _ in front]) if front else _EMPTY_POLYGON
            shapely.prepare(union)
            cached = (key, union)
            self._front[inst.uid] = cached
        union = cached[1]
        if union.is_empty or not union.intersects(me.geom):
            return 0.0
        return _clamp(shapely.intersection(me.geom, union).area / me.area)

    def _behind_dragged(self, inst: Instance, me: _Shape, sig: dict[str, int], moving: str, shapes) -> float:
        """An object whose only changed occluder is being dragged: cache what it shows without it."""
        others = tuple(sorted((u, v) for u, v in sig.items() if u != moving))
        key = (me.version, moving, others)
        cached = self._without.get(inst.uid)
        if cached is None or cached[0] != key:
            visible = me.geom
            if others:
                visible = shapely.difference(me.geom, shapely.union_all([shapes[u].geom for u, _ in others]))
            shapely.prepare(visible)
            cached = (key, visible)
            self._without[inst.uid] = cached
        visible = cached[1]
        if moving in sig and visible.intersects(shapes[moving].geom):
            visible = shapely.difference(visible, shapes[moving].geom)
        return _clamp(1.0 - visible.area / me.area)


_EMPTY_POLYGON = shapely.Polygon()


def _clamp(x: float) -> float:
    return min(1.0, max(0.0, float(x)))


def _covered_fraction(me: _Shape, occluders: list[BaseGeometry]) -> float:
    """area(∪_j (P ∩ P_j)) / area(P): each piece lies inside P, so the union stays small."""
    if not occluders:
        return 0.0
    pieces = shapely.intersection(me.geom, np.array(occluders, dtype=object))
    pieces = [p for p in pieces if not p.is_empty]
    if not pieces:
        return 0.0
    covered = pieces[0].area if len(pieces) == 1 else shapely.union_all(pieces).area
    return _clamp(covered / me.area)


def _sweep(live: list[Instance], shapes: dict[str, _Shape], occluder_lists: list[list[str]]) -> dict[str, float]:
    """All fractions in one pass from the front rank to the back, keeping the union in front."""
    rank_of = {inst.uid: inst.depth for inst in live}
    by_rank: dict[int, list[int]] = {}
    for k, inst in enumerate(live):
        by_rank.setdefault(inst.depth, []).append(k)
    union: BaseGeometry = _EMPTY_POLYGON
    union_area = 0.0
    xs: dict[str, float] = {}
    for rank in sorted(by_rank):
        group = by_rank[rank]
        if len(group) == 1:
            inst = live[group[0]]
            me = shapes[inst.uid]
            if not occluder_lists[group[0]]:
                xs[inst.uid] = 0.0
                union = shapely.union(union, me.geom)
                union_area = float(union.area)
                continue
            grown = shapely.union(union, me.geom)
            grown_area = float(grown.area)
            # visible = area(U ∪ P) - area(U); covered = area(P) - visible
            xs[inst.uid] = _clamp((me.area + union_area - grown_area) / me.area)
            union, union_area = grown, grown_area
            continue
        # Tied objects occlude each other as well as being occluded by the union in front.
        for k in group:
            inst = live[k]
            me = shapes[inst.uid]
            tied = [shapes[u].geom for u in occluder_lists[k] if rank_of[u] == rank]
            xs[inst.uid] = _covered_fraction(me, ([union] if not union.is_empty else []) + tied)
        union = shapely.union_all([union] + [shapes[live[k].uid].geom for k in group])
        union_area = float(union.area)
    return xs


def _occluder_lists(live: list[Instance], shapes: dict[str, _Shape]) -> list[list[str]]:
    """For each instance, the uids level with or in front of it whose boxes overlap its box."""
    if not live:
        return []
    boxes = np.array([shapes[i.uid].bounds for i in live])
    ranks = np.array([i.depth for i in live])
    overlap = (
        (boxes[:, None, 0] < boxes[None, :, 2])
        & (boxes[None, :, 0] < boxes[:, None, 2])
        & (boxes[:, None, 1] < boxes[None, :, 3])
        & (boxes[None, :, 1] < boxes[:, None, 3])
    )
    mask = overlap & (ranks[None, :] <= ranks[:, None])
    np.fill_diagonal(mask, False)
    uids = [i.uid for i in live]
    return [[uids[j] for j in np.flatnonzero(row)] for row in mask]


def occluded_fractions(instances: Sequence[Instance]) -> dict[str, float]:
    """Occluded fraction per uid, in [0, 1]; hidden instances get 1, unmeasurable ones are left out.

    >>> sq = lambda x0: (((x0, 0.0), (x0 + 2, 0.0), (x0 + 2, 2.0), (x0, 2.0)),)
    >>> occluded_fractions([Instance("a", "A", (sq(0),)), Instance("b", "B", (sq(1),))])  # a tie
    {'a': 0.5, 'b': 0.5}
    >>> occluded_fractions([Instance("a", "A", hidden=True), Instance("b", "B")])  # b: not measurable
    {'a': 1.0}
    """
    return OcclusionEngine(instances).fractions()
