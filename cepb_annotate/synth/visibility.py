"""What the camera sees of a synthetic scene: the nearest surface per pixel, and the depth
ranks that follow from it.

One rule in one place, used by both paths: the renderer (:mod:`cepb_annotate.synth.render`)
paints the photo, the depth image and the label image from :func:`object_depth`, and the
geometry-only path (:attr:`cepb_annotate.synth.generator.SynthScene.ranks`, the difficulty
study) computes the same z-buffer on the pixels where silhouettes overlap only. Both read
the silhouettes' pixels by the rule of :func:`raster_mask` and the per-pixel depths of the
same compiled kernel (:mod:`cepb_annotate.synth.zbuffer`; this module packs the surfaces
into its tables, :func:`surfaces`), so they give the same ranks, pixel for pixel. The
geometry-only path computes a depth only where bounds cannot tell who shows: an object's
depth lies between those of its top and its base, and on a tile of 8 x 8 pixels within
bounds that follow from its faces' values at the tile's corners
(:meth:`ObjectSurface.tile_bounds`); a pixel where one object is nearer than every
other's bound is that object's without a depth computed.

**Surfaces.** A part of an object (:class:`~cepb_annotate.core.shape_table.Part`) is the
convex hull of its layers. Its half-space form follows from the layers: for every edge
direction ``m`` of any layer, a point ``(x, z)`` of the hull satisfies
``m . x <= env_m(z)``, the upper concave envelope of the layers' support values
``(z_k, h_k(m))`` (exact when the layers are scaled copies of one footprint, a close outer
bound otherwise). The camera ray of a pixel centre enters the part at the largest of its
lower bounds (:func:`object_depth`); the object's surface is the nearest of its parts. A
container standing open side up shows its inside, near its bottom, through the inner
86 % of its rim. A pixel of the silhouette the ray misses by rounding reads the object's
base.

**Ranks from what shows.** Where two silhouettes overlap, the pixels where one of them is
the nearest surface vote for it being in front (:func:`scene_visibility`). A is in front
of B when more of their overlap shows A than B; these pairs form a directed graph.
Cycles (possible with tall and tilted objects) are broken by removing the edge with the
fewest pixels, and the ranks are a topological order of what remains; objects the graph
leaves free keep the order of their tops (highest first, the later drop first). What
the single-rank model cannot show (minority pixels of a pair, broken cycles) is
reported: the pixels of the overlaps where the front-most object by rank is not the
object seen.
"""

from __future__ import annotations

import heapq
from itertools import pairwise
import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from cepb_annotate.core.raster import geometry_mask, geometry_masks
from cepb_annotate.core.shape_table import Part, Pose

if TYPE_CHECKING:  # the generator imports this module
    from cepb_annotate.synth.generator import Camera, PlacedObject

OPEN_TOP_INSIDE = 0.86
"""The share of a cup's or bowl's rim (in the photo) through which its inside shows."""
OPEN_TOP_FLOOR_MM = 6.0
"""How far above its base the inside of an open container reads."""

Window = tuple[int, int, int, int]
"""Pixel rows ``r0 .. r1 - 1`` and columns ``c0 .. c1 - 1``."""


def raster_mask(geom: BaseGeometry, shape: tuple[int, int], window: Window | None = None) -> np.ndarray:
    """A shapely (Multi)Polygon rasterised exactly: pixel ``(row, col)`` is in when its
    centre ``(col + 0.5, row + 0.5)`` is inside (:func:`cepb_annotate.core.raster.geometry_mask`,
    the one rule). ``window`` is ``(r0, r1, c0, c1)``: only those rows and columns are
    computed (the same values as the whole photo's mask there, bit for bit)."""
    if window is None:
        return geometry_mask(geom, shape)
    r0, r1, c0, c1 = window
    return geometry_mask(geom, shape, (c0, r0, max(c1 - c0, 0), max(r1 - r0, 0)))


def raster_masks(geoms: Sequence[BaseGeometry], windows: Sequence[Window]) -> tuple[np.ndarray, ...]:
    """:func:`raster_mask` of several geometries, each in its window, in one pass
    (:func:`cepb_annotate.core.raster.geometry_masks`: the same masks, bit for bit)."""
    return tuple(geometry_masks(geoms, [(c0, r0, max(c1 - c0, 0), max(r1 - r0, 0)) for r0, r1, c0, c1 in windows]))


def geometry_windows(geoms: Sequence[BaseGeometry], shape: tuple[int, int]) -> tuple[Window, ...]:
    """:func:`geometry_window` of several geometries, in one call."""
    h, w = shape
    if not len(geoms):
        return ()
    bounds = shapely.bounds(np.asarray(geoms, dtype=object))  # NaN for an empty geometry
    empty = np.isnan(bounds).any(axis=1)
    bounds[empty] = 0.0
    lo, hi = np.floor(bounds[:, :2]), np.ceil(bounds[:, 2:]) + 1
    r0, r1 = np.clip(lo[:, 1], 0, h), np.clip(hi[:, 1], 0, h)
    c0, c1 = np.clip(lo[:, 0], 0, w), np.clip(hi[:, 0], 0, w)
    out = np.column_stack((r0, r1, c0, c1)).astype(np.int64)
    out[empty] = 0
    return tuple((a, b, c, d) for a, b, c, d in out.tolist())


def geometry_window(geom: BaseGeometry, shape: tuple[int, int]) -> Window:
    """The rows and columns whose pixel centres can lie inside ``geom`` (clipped to the photo):
    from the floor of its least to the ceiling of its largest coordinate, one more."""
    return geometry_windows([geom], shape)[0]


# --- surfaces --------------------------------------------------------------------------


@dataclass(frozen=True)
class HalfSpaces:
    """A part in its object's frame as ``m . (x, y) <= alpha + beta * z`` rows, within
    ``z_lo <= z <= z_hi``."""

    mx: np.ndarray
    my: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    z_lo: float
    z_hi: float


def _upper_envelope(z: np.ndarray, h: np.ndarray) -> list[tuple[int, int]]:
    """Index pairs of the segments of the upper concave envelope of points (z sorted)."""
    hull: list[int] = []
    for k in range(len(z)):
        while len(hull) >= 2:
            a, b = hull[-2], hull[-1]
            # drop b when it lies on or below the segment a-k
            if (h[b] - h[a]) * (z[k] - z[a]) <= (h[k] - h[a]) * (z[b] - z[a]):
                hull.pop()
            else:
                break
        hull.append(k)
    return list(pairwise(hull))


_HALF_SPACES: dict[int, tuple[Part, HalfSpaces]] = {}


def part_half_spaces(part: Part) -> HalfSpaces:
    """The half-space form of a part, computed once per part (parts are the shape
    table's, which lives as long as the process; looked up by identity, as comparing
    two parts field by field costs more than a z-buffer tile)."""
    known = _HALF_SPACES.get(id(part))
    if known is not None and known[0] is part:
        return known[1]
    hs = _half_spaces(part)
    _HALF_SPACES[id(part)] = (part, hs)
    return hs


@dataclass(frozen=True)
class PoseSpaces:
    """The half-spaces of all of a pose's parts in one table, part after part."""

    mx: np.ndarray
    my: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    key: np.ndarray
    """``3 x`` the row's part (what :func:`surfaces` sorts by)."""
    z_lo: tuple[float, ...]
    z_hi: tuple[float, ...]


_POSE_SPACES: dict[int, tuple[Pose, PoseSpaces]] = {}


def pose_half_spaces(pose: Pose) -> PoseSpaces:
    """:func:`part_half_spaces` of every part of a pose, computed once per pose (looked up
    by identity, as the parts are)."""
    known = _POSE_SPACES.get(id(pose))
    if known is not None and known[0] is pose:
        return known[1]
    tables = [part_half_spaces(p) for p in pose.parts]
    ps = PoseSpaces(np.concatenate([t.mx for t in tables]), np.concatenate([t.my for t in tables]),
                    np.concatenate([t.alpha for t in tables]), np.concatenate([t.beta for t in tables]),
                    np.concatenate([np.full(len(t.mx), 3 * k) for k, t in enumerate(tables)]),
                    tuple(t.z_lo for t in tables), tuple(t.z_hi for t in tables))
    _POSE_SPACES[id(pose)] = (pose, ps)
    return ps


def _half_spaces(part: Part) -> HalfSpaces:
    pts = part.solid_points  # (layers, vertices, 3)
    zs = pts[:, 0, 2]
    normals = []
    for layer in pts:
        xy = layer[:, :2]
        e = np.roll(xy, -1, axis=0) - xy
        length = np.hypot(e[:, 0], e[:, 1])
        ok = length > 1e-9
        n = np.column_stack((e[ok, 1], -e[ok, 0])) / length[ok, None]
        # outward for a counter-clockwise ring; flip all for a clockwise one
        area2 = float(np.sum(xy[:, 0] * np.roll(xy[:, 1], -1) - np.roll(xy[:, 0], -1) * xy[:, 1]))
        normals.append(n if area2 >= 0 else -n)
    m = np.unique(np.round(np.concatenate(normals), 9), axis=0)
    rows: list[tuple[float, float, float, float]] = []  # (mx, my, alpha, beta)
    order = np.argsort(zs, kind="stable")
    for nx, ny in m:
        support = np.max(pts[:, :, 0] * nx + pts[:, :, 1] * ny, axis=1)
        z: list[float] = []
        h: list[float] = []
        for k in order:  # layers at the same height: the widest counts
            if z and zs[k] == z[-1]:
                h[-1] = max(h[-1], float(support[k]))
            else:
                z.append(float(zs[k]))
                h.append(float(support[k]))
        za, ha = np.asarray(z), np.asarray(h)
        if len(za) == 1:
            rows.append((float(nx), float(ny), float(ha[0]), 0.0))
            continue
        for a, b in _upper_envelope(za, ha):
            slope = (ha[b] - ha[a]) / (za[b] - za[a])
            rows.append((float(nx), float(ny), float(ha[a] - slope * za[a]), float(slope)))
    table = np.asarray(rows)
    return HalfSpaces(table[:, 0].copy(), table[:, 1].copy(), table[:, 2].copy(), table[:, 3].copy(),
                      float(zs.min()), float(zs.max()))


def open_top_inside(camera: Camera, obj: PlacedObject, part: Part) -> np.ndarray:
    """The photo polygon through which an open container's inside shows."""
    rim = camera.project(obj.part_points(part)[-1])
    centre = rim.mean(axis=0)
    return (rim - centre) * OPEN_TOP_INSIDE + centre



TILE_PX = 8
"""Side of the square pixel tiles on which :meth:`ObjectSurface.tile_bounds` bounds an object's depth."""
SLACK = 1e-9
"""Relative slack of those bounds: far beyond the rounding of the per-pixel arithmetic, far
below anything geometric, so a bound never cuts off a depth :meth:`ObjectSurface.depth` computes."""
MAX_OBJECTS = 64
"""Objects per scene the z-buffer takes (one bit each per pixel; the catalog has 40)."""

# The kernels (cepb_annotate.synth.zbuffer) are imported where they are called: loading
# numba takes a few tenths of a second, which commands that only read the study's
# statistics (score) need not pay.


@dataclass(frozen=True)
class Surfaces:
    """The nearest surfaces of some placed objects, packed as the tables of
    :mod:`cepb_annotate.synth.zbuffer` (see there) for its kernels."""

    cam: np.ndarray
    near: np.ndarray
    far: np.ndarray
    """The depths of each object's top and base (:func:`depth_range`)."""
    obj_parts: np.ndarray
    part_f: np.ndarray
    part_i: np.ndarray
    rows: np.ndarray
    rim: np.ndarray

    def tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                              np.ndarray]:
        """The tables in the order the kernels take them."""
        return (self.cam, self.near, self.far, self.obj_parts, self.part_f, self.part_i, self.rows, self.rim)


def surfaces(camera: Camera, objects: Sequence[PlacedObject]) -> Surfaces:
    """Every object's parts as bounds on ``q = 1 / d`` along each pixel's ray, all objects
    in one table.

    The ray of pixel ``(u, v) = ((x - cx) / fx, (y - cy) / fy)`` at depth ``d`` is the
    point ``(u d, v d)`` at height ``camera - d``; a half-space ``m . x <= alpha + beta z``
    then reads ``a d <= b`` with ``a`` affine in (u, v) and ``b`` the same for every
    pixel. In ``q = 1 / d`` that is ``q >= a / b`` when b > 0 (a back row) and
    ``q <= a / b`` when b < 0 (a front row, kept negated): the nearest point of the part
    on the ray is the largest q allowed, and the ray misses when the bounds cross. Rows
    with b = 0 are faces through the camera: the ray must be on their inner side. Each
    part's rows are front, back, through, each in the order of its part's table."""
    top = camera.above_floor_mm
    spaces = [pose_half_spaces(o.pose) for o in objects]
    n_parts = [len(ps.z_lo) for ps in spaces]
    obj_parts = np.concatenate(([0], np.cumsum(n_parts))).astype(np.int64)
    total_parts = int(obj_parts[-1])
    lengths = [len(ps.mx) for ps in spaces]
    mx = np.concatenate([ps.mx for ps in spaces])
    my = np.concatenate([ps.my for ps in spaces])
    alpha = np.concatenate([ps.alpha for ps in spaces])
    beta = np.concatenate([ps.beta for ps in spaces])
    part_key = np.concatenate([ps.key + 3 * int(obj_parts[i]) for i, ps in enumerate(spaces)])
    c = np.repeat([math.cos(o.yaw) for o in objects], lengths)
    s = np.repeat([math.sin(o.yaw) for o in objects], lengths)
    x = np.repeat([o.x for o in objects], lengths)
    y = np.repeat([o.y for o in objects], lengths)
    lift = np.repeat([top - o.base for o in objects], lengths)
    w = np.empty((3, len(mx)))  # the normals in the world, and the slopes
    w[0] = c * mx - s * my
    w[1] = s * mx + c * my
    w[2] = beta
    b = alpha + w[0] * x + w[1] * y + beta * lift
    kind = np.where(b < 0, 0, np.where(b > 0, 1, 2))  # front, back, through the camera
    key = part_key + kind
    order = np.argsort(key, kind="stable")
    cuts = np.searchsorted(key[order], np.arange(3 * total_parts + 1))
    w, b, kind = w[:, order], b[order], kind[order]
    with np.errstate(divide="ignore", invalid="ignore"):
        q = w / b  # -(w / b) is (-w) / b, bit for bit
    q[:, kind == 0] = -q[:, kind == 0]
    rows = np.where(kind == 2, w, q).T.copy()
    part_i = np.zeros((total_parts, 6), np.int64)
    part_i[:, 0] = cuts[0:-1:3]
    part_i[:, 1] = cuts[1::3]
    part_i[:, 2] = cuts[2::3]
    part_i[:, 3] = cuts[3::3]
    # caps: the part's top and bottom heights
    z_lo = np.concatenate([ps.z_lo for ps in spaces])
    z_hi = np.concatenate([ps.z_hi for ps in spaces])
    lift_p = np.repeat([top - o.base for o in objects], n_parts)
    near_p, far_p = lift_p - z_hi, lift_p - z_lo
    with np.errstate(divide="ignore"):
        cap_hi = np.where(near_p > 0, 1.0 / near_p, np.inf)
        cap_lo = np.where(far_p > 0, 1.0 / far_p, np.inf)
    # the photo box of each part's layers
    points = [o.part_points(part).reshape(-1, 3) for o in objects for part in o.pose.parts]
    starts = np.cumsum([0] + [len(p) for p in points[:-1]])
    proj = camera.project(np.concatenate(points))
    box_lo, box_hi = np.minimum.reduceat(proj, starts), np.maximum.reduceat(proj, starts)
    # the bounds' margin: far beyond the rounding of the rows' values
    bounded = np.abs(q[:, kind != 2])
    owner = np.repeat(np.arange(total_parts), part_i[:, 2] - part_i[:, 0])
    size = np.zeros((3, total_parts))
    for k in range(3):
        np.maximum.at(size[k], owner, bounded[k])
    part_f = np.empty((total_parts, 8))
    part_f[:, 0], part_f[:, 1] = cap_hi, cap_lo
    part_f[:, 2:4], part_f[:, 4:6] = box_lo, box_hi
    part_f[:, 6] = np.repeat([top - o.base - OPEN_TOP_FLOOR_MM for o in objects], n_parts)
    with np.errstate(invalid="ignore"):
        part_f[:, 7] = SLACK * (size.sum(axis=0) + cap_hi + cap_lo)
    rims = []
    v = 0
    for p, (obj, part) in enumerate((o, part) for o in objects for part in o.pose.parts):
        if part.open_top:
            rim = open_top_inside(camera, obj, part)
            rims.append(rim)
            part_i[p, 4], part_i[p, 5] = v, v + len(rim)
            v += len(rim)
        else:
            part_i[p, 4] = part_i[p, 5] = v
    near = np.array([top - o.top for o in objects], float)
    far = np.array([top - o.base for o in objects], float)
    return Surfaces(np.array([camera.cx, camera.cy, camera.fx, camera.fy], float), near, far, obj_parts,
                    part_f, part_i, rows, np.concatenate(rims) if rims else np.zeros((0, 2)))


@dataclass(frozen=True)
class ObjectSurface:
    """The nearest surface of one placed object, per pixel (object ``index`` of ``packed``)."""

    packed: Surfaces
    index: int = 0

    @property
    def near(self) -> float:
        return float(self.packed.near[self.index])

    @property
    def far(self) -> float:
        """The depths of its top and its base (:func:`depth_range`)."""
        return float(self.packed.far[self.index])

    def depth(self, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The depth (mm along the optical axis) of the object's nearest surface at pixel
        centres ``(cols + 0.5, rows + 0.5)`` of its silhouette: the nearest of its parts
        the ray enters (a container's inside where it shows), a ray the parts miss by
        rounding reading the base (:func:`cepb_annotate.synth.zbuffer.object_depth_px`)."""
        from cepb_annotate.synth import zbuffer

        return zbuffer.object_depth_px(self.index, np.asarray(cols, np.int64).ravel(),
                                       np.asarray(rows, np.int64).ravel(), *self.packed.tables())

    def tile_bounds(self, tx: np.ndarray, ty: np.ndarray, size: int = TILE_PX) -> tuple[np.ndarray, np.ndarray]:
        """Bounds ``(lo, hi)`` on every depth :meth:`depth` gives at the pixels of the tiles
        whose first pixel is ``(tx, ty)`` (``size`` pixels a side, :data:`TILE_PX` unless
        said; :func:`cepb_annotate.synth.zbuffer.tile_bounds`)."""
        from cepb_annotate.synth import zbuffer

        return zbuffer.tile_bounds_many(self.index, np.asarray(tx, np.int64).ravel(), np.asarray(ty, np.int64).ravel(),
                                        size, SLACK, *self.packed.tables())


def object_surface(camera: Camera, obj: PlacedObject) -> ObjectSurface:
    """What :func:`object_depth` reads, computed once for an object."""
    return ObjectSurface(surfaces(camera, [obj]))


def object_depth(camera: Camera, obj: PlacedObject, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """The depth (mm along the optical axis) of an object's nearest surface at pixel
    centres ``(cols + 0.5, rows + 0.5)`` of its silhouette."""
    return object_surface(camera, obj).depth(cols, rows)


def depth_range(camera: Camera, obj: PlacedObject) -> tuple[float, float]:
    """The depths of the object's top and of its base."""
    return camera.above_floor_mm - obj.top, camera.above_floor_mm - obj.base


# --- ranks -----------------------------------------------------------------------------


@dataclass(frozen=True)
class SeenImage:
    """Who is seen at each overlap pixel: ``label`` (-1 off the overlaps) over the photo
    rows ``top ..`` and columns ``left ..``, with the silhouettes' masks and windows."""

    top: int
    left: int
    label: np.ndarray
    masks: tuple[np.ndarray, ...]
    windows: tuple[Window, ...]


@dataclass(frozen=True)
class Visibility:
    """Who shows where silhouettes overlap, and the depth ranks that follow.

    Objects are numbered in drop order (0 = the first thrown in)."""

    counts: np.ndarray
    """``counts[a, b]``: pixels of the overlap of a and b where a is the object seen."""
    ranks: tuple[int, ...]
    """Depth rank per object, 1 = front-most."""
    broken: tuple[tuple[int, int], ...]
    """Edges ``(front, behind)`` removed to break cycles, in the order they were removed."""
    overlap_px: int
    """Pixels covered by two silhouettes or more."""
    seen: SeenImage | None = field(default=None, repr=False, compare=False)

    @cached_property
    def conflicts(self) -> tuple[tuple[int, int, int], ...]:
        """``(seen, ranked_front, pixels)``: overlap pixels where the object seen is not the
        front-most one by rank, per pair (most pixels first). Counted when asked for (the
        study needs the ranks only)."""
        if self.seen is None:
            return ()
        n = len(self.ranks)
        seen = self.seen
        predicted = np.full(seen.label.shape, -1, np.int64)
        for i in sorted(range(n), key=lambda k: -self.ranks[k]):  # back to front: the front-most is written last
            r0, r1, c0, c1 = seen.windows[i]
            view = predicted[r0 - seen.top:r1 - seen.top, c0 - seen.left:c1 - seen.left]
            view[seen.masks[i]] = i
        on = seen.label >= 0
        wrong = on & (predicted != seen.label)
        conflict = np.bincount(seen.label[wrong] * n + predicted[wrong], minlength=n * n).reshape(n, n)
        pairs = sorted(((int(conflict[a, b]), a, b) for a in range(n) for b in range(n) if conflict[a, b]),
                       key=lambda t: (-t[0], t[1], t[2]))
        return tuple((a, b, p) for p, a, b in pairs)

    @property
    def wrong_px(self) -> int:
        return sum(p for _, _, p in self.conflicts)

    @property
    def wrong_share(self) -> float:
        """The share of overlap pixels the single-rank model gets wrong."""
        return self.wrong_px / self.overlap_px if self.overlap_px else 0.0

    def as_dict(self, uid: Sequence[str]) -> dict[str, Any]:
        """The scene-file metadata (objects by uid)."""
        def pair(a: int, b: int) -> dict[str, Any]:
            return {"front": uid[a], "behind": uid[b], "pixels_front": int(self.counts[a, b]),
                    "pixels_behind": int(self.counts[b, a])}
        return {
            "ranks_from": "the nearest surface per pixel where silhouettes overlap",
            "overlap_px": self.overlap_px,
            "wrong_px": self.wrong_px,
            "wrong_share": round(self.wrong_share, 6),
            "cycles_broken": [pair(a, b) for a, b in self.broken],
            "conflicts": [{"seen": uid[a], "ranked_in_front": uid[b], "pixels": p} for a, b, p in self.conflicts],
        }


def _find_cycle(edges: dict[int, set[int]], n: int) -> list[int] | None:
    """A directed cycle as a node list, or None (iterative DFS, smallest nodes first)."""
    state = [0] * n  # 0 new, 1 on the stack, 2 done
    for start in range(n):
        if state[start]:
            continue
        stack: list[tuple[int, list[int]]] = [(start, sorted(edges[start]))]
        path = [start]
        state[start] = 1
        while stack:
            node, todo = stack[-1]
            if not todo:
                stack.pop()
                path.pop()
                state[node] = 2
                continue
            nxt = todo.pop(0)
            if state[nxt] == 1:
                return path[path.index(nxt):]
            if state[nxt] == 0:
                state[nxt] = 1
                path.append(nxt)
                stack.append((nxt, sorted(edges[nxt])))
    return None


def ranks_from_counts(counts: np.ndarray, tiebreak: Sequence[Any]) -> tuple[tuple[int, ...], tuple[tuple[int, int], ...]]:
    """Depth ranks from pairwise pixel counts (``counts[a, b]``: a shows over b).

    A is in front of B when ``counts[a, b] > counts[b, a]``; each cycle loses its edge of
    fewest pixels (ties: the smaller pair of indices). Objects free in the graph are
    ordered by ``tiebreak`` (smaller first). Returns (ranks, removed edges)."""
    n = len(counts)
    counts = np.asarray(counts)
    ahead = counts > counts.T
    edges: dict[int, set[int]] = {a: set(np.nonzero(ahead[a])[0].tolist()) for a in range(n)}
    broken: list[tuple[int, int]] = []
    while (cycle := _find_cycle(edges, n)) is not None:
        ring = list(zip(cycle, cycle[1:] + cycle[:1]))
        a, b = min(ring, key=lambda e: (int(counts[e[0], e[1]]), e))
        edges[a].discard(b)
        broken.append((a, b))
    indegree = [0] * n
    for a in range(n):
        for b in edges[a]:
            indegree[b] += 1
    ready = [(tiebreak[a], a) for a in range(n) if indegree[a] == 0]
    heapq.heapify(ready)
    ranks = [0] * n
    rank = 0
    while ready:
        _, a = heapq.heappop(ready)
        rank += 1
        ranks[a] = rank
        for b in edges[a]:
            indegree[b] -= 1
            if indegree[b] == 0:
                heapq.heappush(ready, (tiebreak[b], b))
    return tuple(ranks), tuple(broken)


def top_order(objects: Sequence[PlacedObject]) -> list[tuple[float, int]]:
    """The order objects free in the visibility graph keep: highest top first, later drop first."""
    return [(-o.top, -i) for i, o in enumerate(objects)]




def silhouette_spans(silhouettes: Sequence[BaseGeometry], windows: Sequence[Window]) -> np.ndarray:
    """The silhouettes' pixels (the pixel-centre rule of :func:`raster_mask`, the same
    pixels) as spans ``row, object, c_start, c_end`` (:func:`cepb_annotate.synth.zbuffer.silhouette_spans`)."""
    from cepb_annotate.synth import zbuffer

    parts, geom_of = shapely.get_parts(np.asarray(silhouettes, dtype=object), return_index=True)
    keep = (shapely.get_type_id(parts) == 3) & ~shapely.is_empty(parts)  # polygons
    parts, geom_of = parts[keep], geom_of[keep]
    rings, poly_of = shapely.get_rings(parts, return_index=True)
    coords, ring_of = shapely.get_coordinates(rings, return_index=True)
    edge = np.nonzero(ring_of[:-1] == ring_of[1:])[0]
    seg = np.column_stack((coords[edge], coords[edge + 1]))
    win = np.asarray(windows, np.int64).reshape(-1, 4)
    return zbuffer.silhouette_spans(seg, poly_of[ring_of[edge]].astype(np.int64), geom_of.astype(np.int64), win)


def _zbuffer(camera: Camera, objects: Sequence[PlacedObject], silhouettes: Sequence[BaseGeometry],
             want_label: bool) -> tuple[np.ndarray, int, np.ndarray, tuple[Window, ...], int, int] | None:
    """(counts, overlap pixels, label, windows, top, left) of the scene's overlaps (None: no
    silhouette in the photo)."""
    from cepb_annotate.synth import zbuffer

    n = len(objects)
    if n > MAX_OBJECTS:
        raise ValueError(f"a scene of at most {MAX_OBJECTS} objects, got {n}")
    shape = (camera.height, camera.width)
    windows = geometry_windows(silhouettes, shape)
    used = [w for w in windows if w[0] < w[1] and w[2] < w[3]]
    if not used:
        return None
    top, left = min(w[0] for w in used), min(w[2] for w in used)
    height, width = max(w[1] for w in used) - top, max(w[3] for w in used) - left
    spans = silhouette_spans(silhouettes, windows)
    counts, overlap_px, label = zbuffer.overlap_zbuffer(spans, n, top, left, height, width, TILE_PX, SLACK,
                                                       *surfaces(camera, objects).tables(), want_label)
    return counts, int(overlap_px), label, windows, top, left


def scene_visibility(camera: Camera, objects: Sequence[PlacedObject], silhouettes: Sequence[BaseGeometry]) -> Visibility:
    """The z-buffer over the overlaps of the silhouettes, and the ranks it gives.

    Who shows at an overlap pixel is decided from bounds where they suffice; where more
    than one object is left, the depths of those left are computed and the nearest wins,
    a later drop winning a tie, as in the rendered photo
    (:func:`cepb_annotate.synth.zbuffer.overlap_zbuffer`)."""
    n = len(objects)
    found = _zbuffer(camera, objects, silhouettes, True)
    if found is None:
        return Visibility(np.zeros((n, n), np.int64), ranks_from_counts(np.zeros((n, n)), top_order(objects))[0], (), 0)
    counts, overlap_px, label, windows, top, left = found
    ranks, broken = ranks_from_counts(counts, top_order(objects))
    masks = raster_masks(silhouettes, windows)
    return Visibility(counts, ranks, broken, overlap_px, SeenImage(top, left, label, masks, windows))


def scene_ranks(camera: Camera, objects: Sequence[PlacedObject], silhouettes: Sequence[BaseGeometry]) -> tuple[int, ...]:
    """The ranks of :func:`scene_visibility` (the study's path: the same z-buffer and
    counts, without the label image and the masks)."""
    n = len(objects)
    found = _zbuffer(camera, objects, silhouettes, False)
    if found is None:
        return ranks_from_counts(np.zeros((n, n)), top_order(objects))[0]
    return ranks_from_counts(found[0], top_order(objects))[0]
