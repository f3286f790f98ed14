"""Pure edits of one run: vertices, depth ranks, new uids, and what a click hits.

Every function takes frozen values and returns new ones; :mod:`cepb_annotate.session.session`
strings them into undoable operations. A user mistake (an index that does not exist,
a triangle losing a vertex, a coordinate that is not a number) raises :class:`EditError`
with the object and the bad value in the message.

Depth ranks (1 = front-most) are kept *dense* by every depth edit: after it the ranks
are 1..K without gaps, objects on one rank stay tied (they occlude each other), and the
front-to-back order is never changed except for the object being moved.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal, Sequence, get_args

from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.errors import CepbError
from cepb_annotate.core.model import Instance, Outline, Point, Run, max_numeric_uid

DepthMove = Literal["forward", "backward", "front", "back"]
DEPTH_MOVES: tuple[str, ...] = get_args(DepthMove)

HitKind = Literal["vertex", "edge", "inside"]


class EditError(CepbError):
    """An edit that cannot be made (wrong index, too few points, a bad value)."""


def describe(inst: Instance) -> str:
    """How messages name an instance (:func:`cepb_annotate.core.catalog.describe`, by the packaged catalog)."""
    return load_catalog().describe(inst)


def finite_point(x: float, y: float) -> Point:
    """``(x, y)`` as floats, refusing NaN, infinities and non-numbers."""
    try:
        fx, fy = float(x), float(y)
    except (TypeError, ValueError):
        raise EditError(f"a point needs two numbers, got ({x!r}, {y!r})") from None
    if not (math.isfinite(fx) and math.isfinite(fy)):
        raise EditError(f"a point needs finite coordinates, got ({fx}, {fy})")
    return (fx, fy)


# --- vertices -------------------------------------------------------------------------


def _ring_of(inst: Instance, part: int, ring: int) -> tuple[Point, ...]:
    if not inst.outline:
        raise EditError(f"{describe(inst)} has no outline to edit")
    if not 0 <= part < len(inst.outline):
        raise EditError(f"{describe(inst)} has {len(inst.outline)} part(s), no part {part}")
    rings = inst.outline[part]
    if not 0 <= ring < len(rings):
        raise EditError(f"{describe(inst)} part {part} has {len(rings)} ring(s), no ring {ring}")
    return rings[ring]


def _with_ring(outline: Outline, part: int, ring: int, points: tuple[Point, ...] | None) -> Outline:
    """The outline with one ring replaced (``None`` drops the ring; dropping an exterior drops its part)."""
    rings = list(outline[part])
    if points is None:
        if ring == 0:
            return outline[:part] + outline[part + 1 :]
        del rings[ring]
    else:
        rings[ring] = points
    return outline[:part] + (tuple(rings),) + outline[part + 1 :]


def _check_index(inst: Instance, pts: Sequence[Point], index: int, what: str = "vertex") -> None:
    if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(pts):
        raise EditError(f"{describe(inst)}: the ring has {len(pts)} vertices, no {what} {index!r}")


def moved_vertex(inst: Instance, part: int, ring: int, index: int, x: float, y: float) -> Outline:
    """The outline with one vertex moved to ``(x, y)``."""
    pts = _ring_of(inst, part, ring)
    _check_index(inst, pts, index)
    p = finite_point(x, y)
    return _with_ring(inst.outline, part, ring, pts[:index] + (p,) + pts[index + 1 :])


def inserted_vertex(inst: Instance, part: int, ring: int, after_index: int, x: float, y: float) -> Outline:
    """The outline with a new vertex between ``after_index`` and the next one (wrapping)."""
    pts = _ring_of(inst, part, ring)
    _check_index(inst, pts, after_index)
    p = finite_point(x, y)
    return _with_ring(inst.outline, part, ring, pts[: after_index + 1] + (p,) + pts[after_index + 1 :])


def deleted_vertex(inst: Instance, part: int, ring: int, index: int) -> Outline:
    """The outline without one vertex.

    A ring keeps at least 3 points. Deleting a vertex of a 3-point *hole* removes the
    hole, and of a 3-point part when the object has other parts removes that part;
    the only part of an object is never removed this way (delete the object instead).
    """
    pts = _ring_of(inst, part, ring)
    _check_index(inst, pts, index)
    if len(pts) > 3:
        return _with_ring(inst.outline, part, ring, pts[:index] + pts[index + 1 :])
    if ring > 0 or len(inst.outline) > 1:
        return _with_ring(inst.outline, part, ring, None)
    raise EditError(
        f"{describe(inst)}: the outline is a triangle and cannot lose a vertex; "
        "delete the object instead, or move the vertex"
    )


# --- depth ranks ----------------------------------------------------------------------


def _levels(instances: Sequence[Instance]) -> list[list[str]]:
    """Uids grouped by rank, front to back (the file's order within a rank)."""
    by_rank: dict[int, list[str]] = {}
    for inst in instances:
        by_rank.setdefault(inst.depth, []).append(inst.uid)
    return [by_rank[r] for r in sorted(by_rank)]


def _apply_levels(instances: Sequence[Instance], levels: list[list[str]]) -> tuple[Instance, ...]:
    rank = {uid: i + 1 for i, level in enumerate(levels) for uid in level}
    return tuple(i if i.depth == rank[i.uid] else dataclasses.replace(i, depth=rank[i.uid]) for i in instances)


def dense_ranks(instances: Sequence[Instance]) -> tuple[Instance, ...]:
    """Ranks renumbered 1..K in the same order, ties kept."""
    return _apply_levels(instances, _levels(instances))


def moved_depth(instances: Sequence[Instance], uid: str, how: str) -> tuple[Instance, ...]:
    """One object moved one step (or to the end) in depth; the others keep their order.

    ``forward``: an object tied with others leaves the tie to stand just in front of
    them; an object alone on its rank passes the rank in front of it (the whole rank,
    ties included). ``backward`` mirrors it. ``front``/``back``: alone in front of /
    behind everything. Moving the front-most object forward changes nothing.
    """
    if how not in DEPTH_MOVES:
        raise EditError(f"a depth move is one of {', '.join(DEPTH_MOVES)}, got {how!r}")
    levels = _levels(instances)
    at = next((k for k, level in enumerate(levels) if uid in level), None)
    if at is None:
        raise EditError(f"no object with uid {uid!r} in this trial")
    tied = len(levels[at]) > 1
    levels[at] = [u for u in levels[at] if u != uid]
    if how == "front":
        new = 0
    elif how == "back":
        new = len(levels)
    elif how == "forward":
        # A new level is inserted at index `new` of the list (the emptied one still counts).
        new = at if tied else max(at - 1, 0)
    else:  # backward
        new = at + 1 if tied else min(at + 2, len(levels))
    levels.insert(new, [uid])
    return _apply_levels(instances, [level for level in levels if level])


def with_depth(instances: Sequence[Instance], uid: str, rank: int) -> tuple[Instance, ...]:
    """The object put on ``rank`` (tied with whatever is there), then ranks made dense.

    Ranks past the back place the object alone behind everything.
    """
    if isinstance(rank, bool) or not isinstance(rank, int) or rank < 1:
        raise EditError(f"a depth rank is a whole number >= 1, got {rank!r}")
    if not any(i.uid == uid for i in instances):
        raise EditError(f"no object with uid {uid!r} in this trial")
    # Rank the others densely first, so "rank 3" means the third level the user sees.
    others = dense_ranks([i for i in instances if i.uid != uid])
    dense = {i.uid: i.depth for i in others}
    moved = [
        dataclasses.replace(i, depth=dense[i.uid]) if i.uid != uid else dataclasses.replace(i, depth=rank)
        for i in instances
    ]
    return dense_ranks(moved)


def back_rank(run: Run) -> int:
    """The rank of a new object: alone behind everything already there."""
    return max((i.depth for i in run.instances), default=0) + 1


def next_uid(runs: Sequence[Run], floor: int = 0) -> str:
    """A uid for a new instance: one more than every numeric uid of the trials and ``floor``.

    Unique across the scene file, so the scene file keeps it as the annotation id.
    """
    return str(max(max_numeric_uid(runs), floor) + 1)


# --- hit testing ----------------------------------------------------------------------


@dataclass(frozen=True)
class Hit:
    """What a click at a photo pixel touches.

    ``kind`` is None when it touches nothing. For ``edge`` the edge runs from vertex
    ``index`` to the next one (so a vertex inserted there goes *after* ``index``) and
    ``point`` is the nearest point on it; for ``vertex`` it is the vertex itself.
    """

    kind: HitKind | None = None
    uid: str | None = None
    part: int | None = None
    ring: int | None = None
    index: int | None = None
    point: Point | None = None

    @property
    def at(self) -> tuple[str, int, int, int] | None:
        """(uid, part, ring, index) of the vertex or edge touched; None for nothing or an inside."""
        if self.uid is None or self.part is None or self.ring is None or self.index is None:
            return None
        return (self.uid, self.part, self.ring, self.index)


NO_HIT = Hit()


def _nearest_on_segment(p: Point, a: Point, b: Point) -> tuple[float, Point]:
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0 else max(0.0, min(1.0, ((p[0] - ax) * dx + (p[1] - ay) * dy) / length2))
    q = (ax + t * dx, ay + t * dy)
    return math.hypot(p[0] - q[0], p[1] - q[1]), q


def _ring_contains(pts: Sequence[Point], x: float, y: float) -> bool:
    """Even-odd rule, so a self-intersecting ring still answers sensibly while dragged."""
    inside = False
    n = len(pts)
    for k in range(n):
        (x1, y1), (x2, y2) = pts[k], pts[(k + 1) % n]
        if (y1 > y) != (y2 > y) and x < x1 + (y - y1) * (x2 - x1) / (y2 - y1):
            inside = not inside
    return inside


def _contains(outline: Outline, x: float, y: float) -> bool:
    return any(
        _ring_contains(part[0], x, y) and not any(_ring_contains(h, x, y) for h in part[1:])
        for part in outline
    )


def _ring_area(pts: Sequence[Point]) -> float:
    return abs(sum(a[0] * b[1] - b[0] * a[1] for a, b in zip(pts, (*pts[1:], *pts[:1])))) / 2


def _area(outline: Outline) -> float:
    return sum(_ring_area(part[0]) - sum(_ring_area(h) for h in part[1:]) for part in outline)


def objects_at(run: Run, x: float, y: float) -> tuple[str, ...]:
    """The uids of the objects whose outline contains photo pixel ``(x, y)``, front-most
    first (among tied ones the smallest first, so a small object on a large one comes
    before it): what a click there picks, and what repeated clicks cycle through."""
    p = finite_point(x, y)
    inside = [i for i in run.instances if i.outline and _contains(i.outline, *p)]
    return tuple(i.uid for i in sorted(inside, key=lambda i: (i.depth, _area(i.outline))))


def pick(run: Run, x: float, y: float, *, tolerance: float, selected: str | None = None, again: bool = False) -> Hit:
    """What a plain click at photo pixel ``(x, y)`` selects.

    In this order: a vertex of the selected object within ``tolerance`` (to drag or
    delete it); then the front-most object whose outline contains the point
    (:func:`objects_at`), or, with ``again`` (the click repeats the previous one at
    the same place), the one after the selected object in that list, cycling; then
    an outline passing within ``tolerance`` (a thin object clicked on its edge). An
    edge of an object in front never takes a click that lands inside another object.
    """
    p = finite_point(x, y)
    if selected is not None:
        hit = hit_test(run, *p, tolerance=tolerance, selected=selected)
        if hit.kind == "vertex" and hit.uid == selected:
            return hit
    under = objects_at(run, *p)
    if under:
        if again and selected in under:
            return Hit("inside", under[(under.index(selected) + 1) % len(under)])
        return Hit("inside", under[0])
    hit = hit_test(run, *p, tolerance=tolerance, selected=selected)
    return hit if hit.kind in ("vertex", "edge") else NO_HIT


def hit_test(run: Run, x: float, y: float, *, tolerance: float, selected: str | None = None) -> Hit:
    """What a click at photo pixel ``(x, y)`` touches, ``tolerance`` photo pixels around it.

    In this order: a vertex, then an edge, of the selected object first and then of the
    others front to back; then the front-most object whose outline contains the point
    (among tied ones the smallest, so a small object on a large one can be picked).
    Hidden objects are hit only through an outline they may still carry.
    """
    p = finite_point(x, y)
    tol = max(float(tolerance), 0.0)
    order = sorted(run.instances, key=lambda i: (i.uid != selected, i.depth))
    for kind in ("vertex", "edge"):
        for inst in order:
            best: tuple[float, Hit] | None = None
            for pi, part in enumerate(inst.outline):
                for ri, ring in enumerate(part):
                    for k, a in enumerate(ring):
                        if kind == "vertex":
                            d, q = math.hypot(p[0] - a[0], p[1] - a[1]), a
                        else:
                            d, q = _nearest_on_segment(p, a, ring[(k + 1) % len(ring)])
                        if d <= tol and (best is None or d < best[0]):
                            best = (d, Hit(kind, inst.uid, pi, ri, k, q))
            if best is not None:
                return best[1]
    inside = [i for i in run.instances if i.outline and _contains(i.outline, *p)]
    if not inside:
        return NO_HIT
    front = min(inside, key=lambda i: (i.depth, _area(i.outline)))
    return Hit("inside", front.uid)
