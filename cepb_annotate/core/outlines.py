"""Outlines as shapely geometry, under one stated validity policy.

Pure shapely/numpy: no file access, no viser, no cv2. :mod:`cepb_annotate.core.occlusion`
re-exports everything public here; import it from there.

**Validity policy** (:func:`clean_outline`, the one place that decides):

1. Every coordinate must be a finite number.
2. Repeated consecutive points (and a repeated closing point) are dropped.
3. A ring with fewer than 3 distinct points is rejected, naming the part and ring.
4. A ring that crosses or touches itself is repaired with
   ``shapely.make_valid(method="structure")``. The repair must *keep the area*: the
   repaired region's area must equal, within :data:`AREA_TOLERANCE` (1 %), the area
   the drawn line encloses, i.e. the total area of the faces of the noded ring whose
   winding number is not 0, each counted once. For a simple ring this is the absolute
   shoelace area. For a bow-tie the shoelace area is 0 (its two lobes run in opposite
   directions and cancel), but the line encloses both lobes, so the repair keeps both;
   the repair message then gives the signed area too and asks to check the point order.
   A repair that would change that area by more than 1 % is refused (GeometryError), and
   so is a ring crossing itself more than :data:`MAX_CROSSINGS` (1,000) times: that is
   scribble, not an outline, and repairing it would take minutes.
5. A ring enclosing less than :data:`MIN_RING_AREA` (1 px²) is rejected.
6. Holes: a hole outside its exterior is dropped, a hole crossing it only cuts out its
   inside part, overlapping holes are merged; a part with nothing left is rejected.
7. Parts that overlap or share an edge are merged into one.
8. A repaired outline needs no further repair: every step's result is a valid
   geometry (GEOS's ``make_valid`` can return pieces that share an edge; they are
   merged), and the result is checked by the policy once more; anything that check
   still changes is applied too and reported ("after the repairs: ...").

Every repair is reported as a :class:`Repair` with a precise message. An outline that
needs no repair is returned unchanged (apart from dropped repeated points).
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass
from collections.abc import Iterable
from typing import Sequence, cast

import numpy as np
import shapely
from shapely.geometry import MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry

from cepb_annotate.core.errors import GeometryError
from cepb_annotate.core.model import Outline, Part, Ring

AREA_TOLERANCE = 0.01
"""Relative area change a self-intersection repair may make (see the policy)."""
MIN_RING_AREA = 1.0
"""Rings enclosing less than this many square pixels are rejected."""
MAX_CROSSINGS = 1_000
"""The most places a ring may cross or touch itself and still be repaired (see the policy)."""

_EMPTY = Polygon()


@dataclass(frozen=True)
class Repair:
    """One change the validity policy made to an outline."""

    uid: str
    """The instance whose outline was repaired ("" when not given)."""
    message: str
    """What was changed and where, e.g. ``part 1, ring 1 (exterior): dropped 2 repeated points``."""


def _where(p: int, r: int) -> str:
    return f"part {p + 1}, ring {r + 1} ({'exterior' if r == 0 else 'hole'})"


def _fmt(v: float) -> str:
    return f"{v:.6g}"


class _Policy:
    """Applies the validity policy to one outline; strict raises, lenient skips bad rings."""

    def __init__(self, uid: str, strict: bool):
        self.uid = uid
        self.strict = strict
        self.repairs: list[Repair] = []
        self.changed = False  # True when the geometry differs from the rings as drawn
        self.points: dict[tuple[int, int], np.ndarray] = {}  # (part, ring) -> points, repeats dropped

    def reject(self, where: str, message: str) -> None:
        if self.strict:
            prefix = f"{self.uid}: " if self.uid else ""
            raise GeometryError(f"{prefix}{where}: {message}")

    def repair(self, message: str, *, changed: bool = True) -> None:
        self.repairs.append(Repair(self.uid, message))
        self.changed = self.changed or changed

    # -- rings ---------------------------------------------------------------
    def ring_points(self, ring: Ring, p: int, r: int) -> np.ndarray | None:
        """The ring's points with repeats dropped, or None when the ring is rejected."""
        where = _where(p, r)
        try:
            pts = np.asarray(ring, dtype=float)
        except (TypeError, ValueError):
            self.reject(where, "points must be pairs of numbers")
            return None
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
            self.reject(where, f"points must be (x, y) pairs, got an array of shape {pts.shape}")
            return None
        if not np.isfinite(pts).all():
            bad = int(np.flatnonzero(~np.isfinite(pts).all(axis=1))[0])
            self.reject(where, f"point {bad + 1} is not a finite number (got {tuple(float(v) for v in pts[bad])})")
            return None
        keep = np.any(pts != np.roll(pts, 1, axis=0), axis=1)
        if not keep.any():
            keep[0] = True
        dropped = int(len(pts) - keep.sum())
        if dropped:
            pts = pts[keep]
            self.repair(f"{where}: dropped {dropped} repeated point{'s' if dropped > 1 else ''}", changed=False)
        distinct = len(np.unique(pts, axis=0))
        if distinct < 3:
            self.reject(where, f"a ring needs >= 3 distinct points, got {distinct}")
            return None
        self.points[(p, r)] = pts
        return pts

    def ring_region(self, pts: np.ndarray, p: int, r: int) -> BaseGeometry:
        """The region the ring encloses, repaired if it crosses itself; empty if rejected."""
        where = _where(p, r)
        poly = Polygon(pts)
        region: BaseGeometry | None
        if poly.is_valid:
            region = poly
        else:
            region = self._repair_crossing(poly, pts, where)
            if region is None:
                return _EMPTY
        if region.area < MIN_RING_AREA:
            what = "no area (its points are collinear)" if region.area == 0 else f"only {_fmt(region.area)} px²"
            self.reject(where, f"the ring encloses {what}; a ring must enclose at least {_fmt(MIN_RING_AREA)} px²")
            return _EMPTY
        return region

    def _repair_crossing(self, poly: Polygon, pts: np.ndarray, where: str) -> BaseGeometry | None:
        reason = _reason(poly)
        if _crosses_more_than(pts, MAX_CROSSINGS):
            self.reject(where, f"the ring crosses itself ({reason}) at more than {MAX_CROSSINGS:,} places; "
                        "that is too tangled to repair: redraw it")
            return None
        fixed, specks = _drop_specks(settled(shapely.make_valid(poly, method="structure", keep_collapsed=False)))
        enclosed = _enclosed_area(pts)
        if enclosed == 0:
            self.reject(where, "the ring encloses no area (its points are collinear)")
            return None
        if abs(fixed.area - enclosed) > AREA_TOLERANCE * enclosed:
            self.reject(
                where,
                f"the ring crosses itself ({reason}) and repairing it would change the area it "
                f"encloses from {_fmt(enclosed)} to {_fmt(fixed.area)} px²; redraw it",
            )
            return None
        pieces = len(shapely.get_parts(fixed))
        signed = _shoelace(pts)
        msg = f"{where}: {reason}; repaired into {pieces} piece{'s' if pieces > 1 else ''} of {_fmt(fixed.area)} px²"
        if specks:
            msg += f", dropping {specks} loop{'s' if specks > 1 else ''} under {_fmt(MIN_RING_AREA)} px²"
        if abs(abs(signed) - fixed.area) > AREA_TOLERANCE * fixed.area:
            msg += f" (its signed area was {_fmt(signed)} px²: check the point order)"
        self.repair(msg)
        return fixed

    # -- parts and outline ---------------------------------------------------
    def part_region(self, part: Part, p: int) -> BaseGeometry:
        rings = [self.ring_points(ring, p, r) for r, ring in enumerate(part)]
        if not rings or rings[0] is None:
            if not rings:
                self.reject(f"part {p + 1}", "a part needs an exterior ring")
            return _EMPTY
        holes = [h for h in rings[1:] if h is not None]
        fast = Polygon(rings[0], holes)
        if len(holes) == len(rings) - 1 and fast.is_valid and _ring_areas_ok(rings):
            return fast
        reported = len(self.repairs)
        exterior = self.ring_region(rings[0], p, 0)
        if exterior.is_empty:
            return _EMPTY
        cut: list[tuple[int, BaseGeometry]] = []
        for r, h in enumerate(rings[1:], start=1):
            if h is None:
                continue
            hole = self.ring_region(h, p, r)
            if hole.is_empty:
                continue
            if not exterior.intersects(hole) or exterior.intersection(hole).area == 0:
                self.repair(f"{_where(p, r)}: lies outside the exterior; dropped")
                continue
            if not exterior.contains(hole):
                self.repair(f"{_where(p, r)}: crosses the exterior; only its inside part is cut out")
            for q, other in cut:
                if other.intersects(hole) and not other.touches(hole):
                    self.repair(f"{_where(p, r)}: overlaps ring {q}; merged")
            cut.append((r + 1, hole))
        region = exterior.difference(shapely.union_all([h for _, h in cut])) if cut else exterior
        region = settled(region)
        if region.area < MIN_RING_AREA:
            self.reject(f"part {p + 1}", "nothing is left after cutting out its holes")
            return _EMPTY
        if len(self.repairs) == reported and not fast.is_valid:
            # Holes touching the exterior or each other along an edge, or splitting the part.
            pieces = len(shapely.get_parts(region))
            self.repair(
                f"part {p + 1}: {_reason(fast)}; holes cut out of the exterior, leaving {pieces} "
                f"piece{'s' if pieces > 1 else ''} of {_fmt(region.area)} px²"
            )
        return region

    def outline_region(self, outline: Outline) -> BaseGeometry:
        region = self._merged_parts(outline)
        if not self.changed or region.is_empty:
            return region
        # Repairs and overlays can leave slivers too small to pass the policy again.
        region, specks = _drop_specks(region)
        if specks:
            self.repair(f"dropped {specks} sliver{'s' if specks > 1 else ''} under {_fmt(MIN_RING_AREA)} px² "
                        "left by the repairs")
            if region.is_empty:
                self.reject("all parts", f"nothing of at least {_fmt(MIN_RING_AREA)} px² is left after the repairs")
        return region

    def _merged_parts(self, outline: Outline) -> BaseGeometry:
        regions = [self.part_region(part, p) for p, part in enumerate(outline)]
        kept = [(p, g) for p, g in enumerate(regions) if not g.is_empty]
        if not kept:
            return _EMPTY
        if len(kept) == 1:
            return kept[0][1]
        polys = [poly for _, g in kept for poly in shapely.get_parts(g)]
        multi = MultiPolygon(polys)
        if multi.is_valid:
            return multi
        for a in range(len(kept)):
            for b in range(a + 1, len(kept)):
                pa, ga = kept[a]
                pb, gb = kept[b]
                if ga.intersects(gb) and ga.intersection(gb).length + ga.intersection(gb).area > 0:
                    self.repair(f"parts {pa + 1} and {pb + 1} overlap or share an edge; merged")
        self.changed = True
        return settled(shapely.union_all([g for _, g in kept]))


def _reason(poly: Polygon) -> str:
    """GEOS's validity reason in words: ``Self-intersection[5 20]`` -> ``self-intersection at (5, 20)``."""
    text = shapely.is_valid_reason(poly)
    m = re.fullmatch(r"(.*)\[(\S+) (\S+)\]", text)
    if not m:
        return text.lower()
    return f"{m.group(1).lower()} at ({_fmt(float(m.group(2)))}, {_fmt(float(m.group(3)))})"


def _ring_areas_ok(rings: list[np.ndarray | None]) -> bool:
    return all(r is not None and abs(_shoelace(r)) >= MIN_RING_AREA for r in rings)


def _shoelace(pts: np.ndarray) -> float:
    """Signed area of a ring (positive counter-clockwise in x-right, y-up axes)."""
    x, y = pts[:, 0], pts[:, 1]
    return float(0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def _winding(pts: np.ndarray, px: float, py: float) -> int:
    """Winding number of the closed ring ``pts`` around the point (px, py)."""
    x0, y0 = pts[:, 0], pts[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    side = (x1 - x0) * (py - y0) - (px - x0) * (y1 - y0)
    up = (y0 <= py) & (y1 > py) & (side > 0)
    down = (y0 > py) & (y1 <= py) & (side < 0)
    return int(up.sum() - down.sum())


def _enclosed_area(pts: np.ndarray) -> float:
    """Area of the faces of the noded ring with a non-zero winding number, each once."""
    closed = np.vstack([pts, pts[:1]])
    faces = shapely.get_parts(shapely.polygonize(shapely.get_parts(shapely.node(shapely.linestrings(closed)))))
    if len(faces) == 0:
        return 0.0
    inside = shapely.get_coordinates(shapely.point_on_surface(faces))
    winding = _windings(pts, inside)
    return float(shapely.area(faces)[winding != 0].sum())


def _windings(pts: np.ndarray, probes: np.ndarray) -> np.ndarray:
    """:func:`_winding` of the ring around each probe point, vectorised in bounded chunks."""
    x0, y0 = pts[:, 0], pts[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    out = np.empty(len(probes), dtype=np.int64)
    step = max(1, 2_000_000 // len(pts))
    for k in range(0, len(probes), step):
        px, py = probes[k : k + step, 0:1], probes[k : k + step, 1:2]
        side = (x1 - x0) * (py - y0) - (px - x0) * (y1 - y0)
        up = (y0 <= py) & (y1 > py) & (side > 0)
        down = (y0 > py) & (y1 <= py) & (side < 0)
        out[k : k + step] = up.sum(axis=1) - down.sum(axis=1)
    return out


def _crosses_more_than(pts: np.ndarray, limit: int) -> bool:
    """Whether the ring's edges meet (cross or touch, apart from neighbours at their shared
    vertex) at more than ``limit`` pairs; stops counting as soon as they do."""
    n = len(pts)
    if n * (n - 3) // 2 <= limit:
        return False
    closed = np.vstack([pts, pts[:1]])
    edges = cast(np.ndarray, shapely.linestrings(np.stack([closed[:-1], closed[1:]], axis=1)))
    tree = shapely.STRtree(edges)
    found, start, step = 0, 0, 8  # small steps first: a tangled ring shows it in its first edges
    while start < n:
        own, other = tree.query(edges[start : start + step], predicate="intersects")
        own = own + start
        gap = np.abs(own - other)
        found += int(((other > own) & (gap > 1) & (gap < n - 1)).sum())
        if found > limit:
            return True
        start += step
        step = min(2 * step, 1024)
    return False


def _drop_specks(geom: BaseGeometry) -> tuple[BaseGeometry, int]:
    """Without pieces and holes under MIN_RING_AREA (so that the result passes the policy again)."""
    kept, dropped = [], 0
    for poly in shapely.get_parts(geom):
        if poly.area < MIN_RING_AREA:
            dropped += 1
            continue
        holes = [h for h in poly.interiors if Polygon(h).area >= MIN_RING_AREA]
        dropped += len(poly.interiors) - len(holes)
        kept.append(Polygon(poly.exterior, holes) if len(holes) != len(poly.interiors) else poly)
    if not dropped:
        return geom, 0
    if not kept:
        return _EMPTY, dropped
    return (kept[0] if len(kept) == 1 else MultiPolygon(kept)), dropped


def polygonal(geom: BaseGeometry) -> BaseGeometry:
    """Only the areal pieces of a geometry (make_valid and overlays may add lines or points)."""
    if isinstance(geom, (Polygon, MultiPolygon)):
        return geom
    # A collection may hold a MultiPolygon (make_valid of a ring touching itself): its
    # polygons count too.
    polys = [g for g in shapely.get_parts(shapely.get_parts(geom)) if isinstance(g, Polygon) and not g.is_empty]
    if not polys:
        return _EMPTY
    return polys[0] if len(polys) == 1 else MultiPolygon(polys)


def settled(geom: BaseGeometry) -> BaseGeometry:
    """The areal pieces of ``geom`` as one *valid* (Multi)Polygon: pieces that overlap or
    share an edge (``make_valid`` returns such pieces for some rings that cross themselves
    at a repeated vertex) are merged."""
    geom = polygonal(geom)
    if geom.is_empty or geom.is_valid:
        return geom
    pieces = [p if p.is_valid else polygonal(shapely.make_valid(p)) for p in shapely.get_parts(geom)]
    return polygonal(shapely.union_all(pieces))


def geometry_to_outline(geom: BaseGeometry, *, digits: int | None = None) -> Outline:
    """A shapely (Multi)Polygon as an :data:`Outline` (other pieces of a collection are
    ignored), vertices rounded to ``digits`` decimals when given."""

    def ring(coords: Iterable[Sequence[float]]) -> Ring:
        pts = list(coords)[:-1]
        if digits is None:
            return tuple((float(x), float(y)) for x, y in pts)
        return tuple((round(float(x), digits), round(float(y), digits)) for x, y in pts)

    polys = [p for p in shapely.get_parts(geom) if isinstance(p, Polygon) and not p.is_empty]
    return tuple((ring(p.exterior.coords), *(ring(h.coords) for h in p.interiors)) for p in polys)


def clean_outline(outline: Outline, *, uid: str = "") -> tuple[Outline, tuple[Repair, ...]]:
    """Apply the validity policy: the repaired outline and the repairs made.

    Raises:
        GeometryError: a ring or part that the policy rejects, naming uid, part and ring.
    """
    if not outline:
        return (), ()
    cleaned, repairs = _clean_once(outline, uid)
    for _ in range(_SETTLE_PASSES):
        if not repairs:
            break
        # The policy's promise: what it returns needs no repair. Checked, not assumed.
        again, more = _clean_once(cleaned, uid)
        if not more:
            break
        repairs += tuple(Repair(uid, f"after the repairs: {r.message}") for r in more)
        cleaned = again
    else:
        if repairs and _clean_once(cleaned, uid)[1]:
            prefix = f"{uid}: " if uid else ""
            raise GeometryError(f"{prefix}all parts: the repairs do not settle on a valid outline; redraw it")
    return cleaned, repairs


_SETTLE_PASSES = 3
"""How often :func:`clean_outline` re-checks a repaired outline (once is enough in practice)."""


def _clean_once(outline: Outline, uid: str) -> tuple[Outline, tuple[Repair, ...]]:
    policy = _Policy(uid, strict=True)
    geom = policy.outline_region(outline)
    if policy.changed:
        return geometry_to_outline(geom), tuple(policy.repairs)
    deduped = tuple(
        tuple(tuple((float(x), float(y)) for x, y in policy.points[(p, r)]) for r in range(len(part)))
        for p, part in enumerate(outline)
    )
    return deduped, tuple(policy.repairs)


def _ring_array(ring: Ring) -> np.ndarray:
    # fromiter over the flattened pairs is ~2x faster than np.asarray on tuples of tuples,
    # and converting outlines is a large share of a full occlusion recompute.
    return np.fromiter(itertools.chain.from_iterable(ring), float, 2 * len(ring)).reshape(-1, 2)


def outline_to_geometry(outline: Outline) -> BaseGeometry:
    """The outline as a valid (Multi)Polygon under the validity policy; empty if nothing is usable.

    Unlike :func:`clean_outline` this never raises: rejected rings contribute nothing.
    """
    if not outline:
        return _EMPTY
    if len(outline) == 1 and len(outline[0]) == 1:
        try:
            fast = cast(Polygon, shapely.polygons(_ring_array(outline[0][0])))  # one ring: one polygon
        except (ValueError, TypeError, shapely.errors.GEOSException):
            fast = None
        if fast is not None and fast.is_valid and math.isfinite(fast.area) and fast.area >= MIN_RING_AREA:
            return fast
    return _Policy("", strict=False).outline_region(outline)


def outlines_to_geometries(outlines: Sequence[Outline]) -> list[BaseGeometry]:
    """:func:`outline_to_geometry` of many outlines at once (the same results, faster).

    Outlines of one simple ring, the usual case, are built and checked in single
    vectorised shapely calls; the others, and any ring that fails the check, take the
    policy path one by one.
    """
    out: list[BaseGeometry | None] = [None] * len(outlines)
    simple = [k for k, o in enumerate(outlines) if len(o) == 1 and len(o[0]) == 1 and len(o[0][0]) >= 3]
    if simple:
        rings = [outlines[k][0][0] for k in simple]
        lengths = np.fromiter(map(len, rings), int, len(rings))
        try:
            flat = np.fromiter(
                itertools.chain.from_iterable(itertools.chain.from_iterable(rings)), float, 2 * int(lengths.sum())
            ).reshape(-1, 2)
            polys = np.asarray(shapely.polygons(shapely.linearrings(flat, indices=np.repeat(np.arange(len(rings)), lengths))))
        except (ValueError, TypeError, shapely.errors.GEOSException):
            polys = None  # a malformed point somewhere: every outline takes the policy path
        if polys is not None:
            areas = shapely.area(polys)
            good = shapely.is_valid(polys) & np.isfinite(areas) & (areas >= MIN_RING_AREA)
            for k, poly, ok in zip(simple, polys, good):
                if ok:
                    out[k] = poly
    return [g if g is not None else outline_to_geometry(o) for g, o in zip(out, outlines)]


def outline_area(outline: Outline) -> float:
    """Area in square pixels of the outline's valid geometry."""
    return float(outline_to_geometry(outline).area)


def outline_contains(outline: Outline, x: float, y: float) -> bool:
    """Whether the point (x, y) is inside the outline (its boundary counts as inside)."""
    return bool(outline_to_geometry(outline).covers(shapely.Point(x, y)))
