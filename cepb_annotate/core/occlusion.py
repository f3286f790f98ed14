"""Occluded fractions of outlined objects, from scratch or incrementally.

Pure shapely/numpy: no file access, no viser, no cv2. The validity policy lives in
:mod:`cepb_annotate.core.outlines` and is re-exported here (``clean_outline``,
``outline_to_geometry``, ``outline_area``, ``outline_contains``, ``Repair``).

**Occluded fraction** (``docs/metric.md`` formula 1)::

    x_i = area(P_i ∩ U_i) / area(P_i),   U_i = ∪ { P_j : j ≠ i, rank_j <= rank_i }

computed from scratch by one front-to-back sweep (:mod:`cepb_annotate.core.sweep`), and
kept up to date under edits by :class:`OcclusionEngine`. ``docs/occlusion.md`` gives
the algorithms and their measured speed.

* A *hidden* instance has ``x = 1`` whatever its outline; its outline is ignored and
  occludes nothing (it cannot be seen, so it covers nothing that can be seen).
* An instance that is not hidden and has no usable outline (none drawn, or one whose
  every ring the policy rejects) cannot be measured: it is left out of the result and
  occludes nothing. :mod:`cepb_annotate.core.checks` names it, and
  :mod:`cepb_annotate.core.scoring` computes no clutter factor until it is outlined or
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

from cepb_annotate.core.model import Instance, Outline
from cepb_annotate.core.outlines import (
    AREA_TOLERANCE,
    MIN_RING_AREA,
    Repair,
    clean_outline,
    outline_area,
    outline_contains,
    outline_to_geometry,
    outlines_to_geometries,
)
from cepb_annotate.core.sweep import SweepState, sweep_fractions

__all__ = [
    "AREA_TOLERANCE",
    "MIN_RING_AREA",
    "OcclusionEngine",
    "Repair",
    "clean_outline",
    "covered_fraction",
    "occluded_fractions",
    "outline_area",
    "outline_contains",
    "outline_to_geometry",
    "outlines_to_geometries",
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

    * many changes (a new scene): one front-to-back sweep (:mod:`cepb_annotate.core.sweep`);
    * an object whose only change is one occluder ``k`` (moved, added, removed,
      re-ranked): its visible part without ``k``, ``V_i``, is cached, and
      ``x_i = 1 - area(V_i - P_k) / area(P_i)``, one difference per update;
    * an object moved in two updates in a row (a drag): intersected with the cached
      union of everything level with or in front of it, one intersection per update;
    * any other changed object: ``area(∪_j (P_i ∩ P_j)) / area(P_i)`` over its occluders.

    So each step of a drag costs one overlay per object the dragged one overlaps.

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
        self._sweep: SweepState | None = None
        self._next_version = 0
        self._fractions: dict[str, float] = {}
        self.recomputed: tuple[str, ...] = ()
        """The uids whose fraction the last update recomputed (for tests and benchmarks)."""
        self.update(instances)

    def fractions(self) -> dict[str, float]:
        """The fractions of the last update (a copy)."""
        return dict(self._fractions)

    def _new_shapes(self, instances: Sequence[Instance]) -> dict[str, _Shape]:
        """The shapes of the visible instances, reusing those whose outline did not change."""
        shapes: dict[str, _Shape] = {}
        fresh: list[Instance] = []
        for inst in instances:
            if inst.hidden:
                continue
            old = self._shapes.get(inst.uid)
            if old is not None and (old.outline is inst.outline or old.outline == inst.outline):
                shapes[inst.uid] = old
            else:
                fresh.append(inst)
        if fresh:
            geoms = np.array(outlines_to_geometries([i.outline for i in fresh]), dtype=object)
            areas, bounds = shapely.area(geoms), shapely.bounds(geoms)
            for inst, geom, area, box in zip(fresh, geoms, areas, bounds):
                self._next_version += 1
                if not geom.is_empty:
                    shapes[inst.uid] = _Shape(inst.outline, geom, float(area), tuple(box), self._next_version)
        return shapes

    def update(self, instances: Sequence[Instance]) -> dict[str, float]:
        """Recompute what the change from the previous list requires; returns uid -> fraction."""
        old_shapes = self._shapes
        shapes = self._new_shapes(instances)
        self._shapes = shapes
        live = [i for i in instances if i.uid in shapes]
        front = _front_indices(live, shapes)
        occluder_lists = [[live[j].uid for j in row] for row in front]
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
        # Costs in overlays of two objects; a sweep step costs about 1.5 of them (its
        # union grows), measured with benchmarks/occlusion.py, and a sweep starts again
        # at the front-most changed rank. During a drag the caches are worth building
        # even when this step alone would be cheaper as a sweep.
        cost = sum(self._cost(inst, sig, plan, live) for inst, sig, plan in plans)
        first = min((inst.depth for inst, _ in todo), default=0)
        steps = sum(1 for i in live if i.depth >= first)
        if todo and not dragging and cost > SWEEP_STEP_COST * steps:
            xs, self._sweep = sweep_fractions(
                [i.uid for i in live],
                [i.depth for i in live],
                [shapes[i.uid].geom for i in live],
                [shapes[i.uid].area for i in live],
                np.array([shapes[i.uid].bounds for i in live]),
                front,
                keys=[shapes[i.uid].version for i in live],
                resume=self._sweep,
            )
            for inst, sig in todo:
                results[inst.uid] = _Result(shapes[inst.uid].version, inst.depth, sig, xs[inst.uid])
            plans = []
        for inst, sig, plan in plans:
            me = shapes[inst.uid]
            if plan is None:
                x = _covered_fraction(me, [shapes[u].geom for u in sig])
            elif plan[0] == "dragged":
                x = self._dragged(inst, me, shapes, live)
            else:
                x = self._behind_changed(inst, me, sig, plan[1], shapes)
            results[inst.uid] = _Result(me.version, inst.depth, sig, x)

        # Keep the caches this update used: the next update is likely the same drag.
        used = {inst.uid: plan[0] for inst, _, plan in plans if plan is not None}
        self._front = {u: v for u, v in self._front.items() if used.get(u) == "dragged"}
        self._without = {u: v for u, v in self._without.items() if used.get(u) == "behind"}
        self._results = results
        self._moved = moved
        self.recomputed = tuple(inst.uid for inst, _ in todo)
        fractions = {inst.uid: results[inst.uid].x for inst in live}
        for inst in instances:
            if inst.hidden:
                fractions[inst.uid] = 1.0
        self._fractions = fractions
        return dict(fractions)

    def _plan(
        self, inst: Instance, sig: dict[str, int], shapes: Mapping[str, _Shape], dragging: frozenset[str]
    ) -> tuple[str, ...] | None:
        """``("dragged",)``, ``("behind", uid of the one changed occluder)``, or None (from pieces)."""
        old = self._results.get(inst.uid)
        if old is None:
            return None
        if inst.uid in dragging and old.rank == inst.depth:
            return ("dragged",)
        if old.version == shapes[inst.uid].version:
            changed = {u for u in sig.keys() | old.occluders.keys() if sig.get(u) != old.occluders.get(u)}
            if len(changed) == 1:
                return ("behind", changed.pop())
        return None

    def _cost(self, inst: Instance, sig: dict[str, int], plan: tuple[str, ...] | None, live: list[Instance]) -> int:
        """About how many two-object overlays a plan takes (a cache hit costs one)."""
        if plan is None:
            return len(sig)
        if plan[0] == "dragged":
            return 1 if inst.uid in self._front else sum(1 for i in live if i.depth <= inst.depth)
        cached = self._without.get(inst.uid)
        return 1 if cached is not None and cached[0][1] == plan[1] else len(sig)

    def _dragged(self, inst: Instance, me: _Shape, shapes: Mapping[str, _Shape], live: Sequence[Instance]) -> float:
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

    def _behind_changed(
        self, inst: Instance, me: _Shape, sig: dict[str, int], moving: str, shapes: Mapping[str, _Shape]
    ) -> float:
        """An object with one changed occluder (moved, added, removed or re-ranked): cache
        what the object shows without that occluder, so that moving it again costs one
        difference."""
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
SWEEP_STEP_COST = 1.5
"""A sweep step's cost in two-object overlays; more work than that per object takes the sweep."""


def _clamp(x: float) -> float:
    return min(1.0, max(0.0, float(x)))


def _covered_fraction(me: _Shape, occluders: list[BaseGeometry]) -> float:
    return covered_fraction(me.geom, occluders, me.area)


def covered_fraction(geom: BaseGeometry, occluders: Sequence[BaseGeometry], area: float | None = None) -> float:
    """The occluded fraction of one outline under the given occluders (formula 1 with the
    occluders named instead of read from ranks): area(∪_j (P ∩ P_j)) / area(P); each
    piece lies inside P, so the union stays small. ``area`` is P's, when known."""
    if not occluders:
        return 0.0
    cut = shapely.intersection(geom, np.array(list(occluders), dtype=object))
    pieces = [p for p in cut if not p.is_empty]
    if not pieces:
        return 0.0
    covered = pieces[0].area if len(pieces) == 1 else shapely.union_all(pieces).area
    return _clamp(covered / (geom.area if area is None else area))


def _front_indices(live: list[Instance], shapes: dict[str, _Shape]) -> list[np.ndarray]:
    """For each instance, the indices of those level with or in front of it whose boxes overlap its box."""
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
    return [np.flatnonzero(row) for row in mask]


def occluded_fractions(instances: Sequence[Instance]) -> dict[str, float]:
    """Occluded fraction per uid, in [0, 1]; hidden instances get 1, unmeasurable ones are left out.

    >>> sq = lambda x0: (((x0, 0.0), (x0 + 2, 0.0), (x0 + 2, 2.0), (x0, 2.0)),)
    >>> occluded_fractions([Instance("a", "A", (sq(0),)), Instance("b", "B", (sq(1),))])  # a tie
    {'a': 0.5, 'b': 0.5}
    >>> occluded_fractions([Instance("a", "A", hidden=True), Instance("b", "B")])  # b: not measurable
    {'a': 1.0}
    """
    return OcclusionEngine(instances).fractions()
