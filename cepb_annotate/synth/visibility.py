"""What the camera sees of a synthetic scene: the nearest surface per pixel, and the depth
ranks that follow from it.

One rule in one place, used by both paths: the renderer (:mod:`cepb_annotate.synth.render`)
paints the photo, the depth image and the label image from :func:`object_depth`, and the
geometry-only path (:attr:`cepb_annotate.synth.generator.SynthScene.ranks`, the difficulty
study) computes the same z-buffer on the pixels where silhouettes overlap only. Both
rasterise the silhouettes with :func:`raster_mask` and read the same per-pixel depths, so
they give the same ranks, pixel for pixel. The geometry-only path computes a depth only
where bounds cannot tell who shows: on a tile of 8 x 8 pixels an object's depth lies
within bounds that follow from its faces' values at the tile's corners
(:meth:`ObjectSurface.tile_bounds`), and a tile (or a pixel) where one object is nearer
than every other's bound is that object's without a depth computed. For the ranks alone
(:func:`scene_ranks`, what the study reads) even fewer: a pair whose bounded pixel counts
already say which of the two shows more needs no depth at all.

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


def geometry_window(geom: BaseGeometry, shape: tuple[int, int]) -> Window:
    """The rows and columns whose pixel centres can lie inside ``geom`` (clipped to the photo)."""
    h, w = shape
    if geom.is_empty:
        return (0, 0, 0, 0)
    x0, y0, x1, y1 = geom.bounds
    return (min(max(int(math.floor(y0)), 0), h), min(max(int(math.ceil(y1)) + 1, 0), h),
            min(max(int(math.floor(x0)), 0), w), min(max(int(math.ceil(x1)) + 1, 0), w))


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
    """``3 x`` the row's part (what :func:`_object_rows` sorts by)."""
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


_CHUNK = 4096
"""Pixels per step of :func:`_part_depth` (its temporaries then stay in the cache)."""


def _object_rows(camera: Camera, obj: PlacedObject) -> list[tuple[PartRows, np.ndarray]]:
    """Each part's half-spaces as bounds on ``q = 1 / d`` along each pixel's ray, with its
    front rows then its back rows as one ``(3, k)`` array (for the tile bounds).

    The ray of pixel ``(u, v) = ((x - cx) / fx, (y - cy) / fy)`` at depth ``d`` is the
    point ``(u d, v d)`` at height ``camera - d``; a half-space then reads ``a d <= b`` with
    ``a`` affine in (u, v) and ``b`` the same for every pixel. In ``q = 1 / d`` that is
    ``q >= a / b`` when b > 0 and ``q <= a / b`` when b < 0: the nearest point of the part
    on the ray is the largest q allowed, and the ray misses when the bounds cross. All
    the parts' rows are computed in one table, then cut per part (each row in the order
    of its part's table)."""
    ps = pose_half_spaces(obj.pose)
    c, s = math.cos(obj.yaw), math.sin(obj.yaw)
    w = np.empty((3, len(ps.mx)))  # the normals in the world, and the slopes
    w[0] = c * ps.mx - s * ps.my
    w[1] = s * ps.mx + c * ps.my
    w[2] = ps.beta
    top = camera.above_floor_mm
    b = ps.alpha + w[0] * obj.x + w[1] * obj.y + ps.beta * (top - obj.base)
    kind = np.where(b < 0, 0, np.where(b > 0, 1, 2))  # front, back, through the camera
    key = ps.key + kind
    order = np.argsort(key, kind="stable")
    cuts = np.searchsorted(key[order], np.arange(3 * len(ps.z_lo) + 1)).tolist()
    w, b = w[:, order], b[order]
    with np.errstate(divide="ignore", invalid="ignore"):
        q = w / b  # -(w / b) is (-w) / b, bit for bit
    front = kind[order] == 0
    q[:, front] = -q[:, front]
    out = []
    for k, (z_lo, z_hi) in enumerate(zip(ps.z_lo, ps.z_hi)):
        s0, s1, s2, s3 = cuts[3 * k:3 * k + 4]
        near, far = top - obj.base - z_hi, top - obj.base - z_lo
        f, bk, t = q[:, s0:s1], q[:, s1:s2], w[:, s2:s3]
        out.append((PartRows(1.0 / near if near > 0 else np.inf, 1.0 / far if far > 0 else np.inf,
                             (f[0], f[1], f[2]), (bk[0], bk[1], bk[2]), (t[0], t[1], t[2])), q[:, s0:s2]))
    return out


Affine = tuple[np.ndarray, np.ndarray, np.ndarray]
"""Affine functions ``a u + b v + c`` of a pixel's ray, one per entry."""


@dataclass(frozen=True)
class PartRows:
    """``q <= min(cap_hi, -max(front))`` and ``q >= max(cap_lo, max(back))``; a ray hits
    when the bounds do not cross and it is on the inner side of every ``through`` face
    (faces through the camera, ``max(through) <= 0``)."""

    cap_hi: float
    cap_lo: float
    front: Affine
    back: Affine
    through: Affine


def _part_depth(rows: PartRows, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Distance along the optical axis where each pixel's ray enters the part (inf: misses),
    by its :func:`_part_rows`."""
    out = np.empty(len(u))
    for k in range(0, len(u), _CHUNK):
        uc, vc = u[k:k + _CHUNK], v[k:k + _CHUNK]
        q_hi = np.full(len(uc), rows.cap_hi)
        q_lo = np.full(len(uc), rows.cap_lo)
        if len(rows.front[0]):
            q_hi = np.minimum(q_hi, -_affine_max(uc, vc, *rows.front))
        if len(rows.back[0]):
            q_lo = np.maximum(q_lo, _affine_max(uc, vc, *rows.back))
        hit = q_hi >= q_lo
        if len(rows.through[0]):  # a face through the camera: the ray must be on its inner side
            hit &= _affine_max(uc, vc, *rows.through) <= 0
        out[k:k + _CHUNK] = np.where(hit, 1.0 / q_hi, np.inf)
    return out


def _affine_max(u: np.ndarray, v: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``max_k (a_k u + b_k v + c_k)`` per pixel (elementwise, so every pixel's value is the
    same whichever other pixels it is computed with)."""
    vals = np.multiply.outer(u, a)
    vals += np.multiply.outer(v, b)
    vals += c
    return vals.max(axis=1)


def _inside_convex(poly: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Whether points lie inside a convex polygon (either orientation; boundary counts in)."""
    a, b = poly, np.roll(poly, -1, axis=0)
    cross = (b[:, 0] - a[:, 0]) * (y[:, None] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (x[:, None] - a[:, 0])
    return np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)


def _convex_tile_sides(poly: np.ndarray, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray,
                       y1: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Whether every pixel centre of each tile (the rectangle ``x0..x1, y0..y1``) is
    certainly inside a convex polygon, and whether every one is certainly outside (as
    :func:`_inside_convex` reads them; by a margin far beyond rounding)."""
    a, b = poly, np.roll(poly, -1, axis=0)
    area2 = float(np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]))
    sign = 1.0 if area2 >= 0 else -1.0
    ex, ey = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    margin = 1e-6 * (float(np.abs(poly).max()) + 1.0) * float(np.hypot(ex, ey).max())
    inside = np.ones(len(x0), bool)
    outside = np.zeros(len(x0), bool)
    for k in range(len(poly)):
        cross = [sign * (ex[k] * (y - a[k, 1]) - ey[k] * (x - a[k, 0])) for x in (x0, x1) for y in (y0, y1)]
        least = np.minimum(np.minimum(cross[0], cross[1]), np.minimum(cross[2], cross[3]))
        most = np.maximum(np.maximum(cross[0], cross[1]), np.maximum(cross[2], cross[3]))
        inside &= least > margin
        outside |= most < -margin
    return inside, outside


def open_top_inside(camera: Camera, obj: PlacedObject, part: Part) -> np.ndarray:
    """The photo polygon through which an open container's inside shows."""
    rim = camera.project(obj.part_points(part)[-1])
    centre = rim.mean(axis=0)
    return (rim - centre) * OPEN_TOP_INSIDE + centre


TILE_PX = 8
"""Side of the square pixel tiles on which :meth:`ObjectSurface.tile_bounds` bounds an object's depth."""
_SLACK = 1e-9
"""Relative slack of those bounds: far beyond the rounding of the per-pixel arithmetic, far
below anything geometric, so a bound never cuts off a depth :meth:`ObjectSurface.depth` computes."""


@dataclass(frozen=True)
class PartSurface:
    """One part of a placed object as the camera sees it."""

    rows: PartRows
    box: tuple[float, float, float, float]
    """``(x0, y0, x1, y1)``: the photo box of the part's layers; only pixel centres in it can see it."""
    inside: np.ndarray | None
    """An open container's: the photo polygon through which its inside shows, at ``inside_depth``."""
    inside_depth: float
    tile_rows: Affine
    """The front rows then the back rows (for :meth:`ObjectSurface.tile_bounds`)."""
    margin: float
    """Far beyond the rounding of the rows' values, far below anything geometric."""


@dataclass(frozen=True)
class ObjectSurface:
    """The nearest surface of one placed object, per pixel."""

    camera: Camera
    near: float
    far: float
    """The depths of its top and its base (:func:`depth_range`)."""
    parts: tuple[PartSurface, ...]

    def depth(self, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """The depth (mm along the optical axis) of the object's nearest surface at pixel
        centres ``(cols + 0.5, rows + 0.5)`` of its silhouette."""
        camera = self.camera
        px, py = cols + 0.5, rows + 0.5
        u, v = (px - camera.cx) / camera.fx, (py - camera.cy) / camera.fy
        depth = np.full(len(px), np.inf)
        for part in self.parts:
            x0, y0, x1, y1 = part.box
            sel = np.nonzero((px >= x0) & (px <= x1) & (py >= y0) & (py <= y1))[0]
            if not len(sel):
                continue
            d = _part_depth(part.rows, u[sel], v[sel])
            if part.inside is not None:
                inside = _inside_convex(part.inside, px[sel], py[sel])
                d = np.where(inside & np.isfinite(d), part.inside_depth, d)
            depth[sel] = np.minimum(depth[sel], d)
        # Within the object's own depth range (what the tile bounds start from).
        return np.clip(np.where(np.isfinite(depth), depth, self.far), self.near, self.far)

    def tile_bounds(self, tx: np.ndarray, ty: np.ndarray, size: int = TILE_PX) -> tuple[np.ndarray, np.ndarray]:
        """Bounds ``(lo, hi)`` on every depth :meth:`depth` gives at the pixels of the tiles
        whose first pixel is ``(tx, ty)`` (``size`` pixels a side, :data:`TILE_PX` unless said).

        Each of a part's q bounds is the extreme of affine functions of the ray (see
        :func:`_part_rows`), and an affine function's range on a tile is that of the
        tile's corners: so the range of the entry point on the tile, and whether every
        ray of the tile certainly hits (or misses) the part, follow from four evaluations
        per face."""
        camera = self.camera
        n = len(tx)
        lo = np.full(n, np.inf)
        hi = np.full(n, np.inf)
        x0, x1 = tx + 0.5, tx + (size - 0.5)
        y0, y1 = ty + 0.5, ty + (size - 0.5)
        ua, ub = (x0 - camera.cx) / camera.fx, (x1 - camera.cx) / camera.fx
        va, vb = (y0 - camera.cy) / camera.fy, (y1 - camera.cy) / camera.fy
        for part in self.parts:
            bx0, by0, bx1, by1 = part.box
            sel = np.nonzero((x1 >= bx0) & (x0 <= bx1) & (y1 >= by0) & (y0 <= by1))[0]  # the tiles it touches
            m = len(sel)
            if not m:
                continue
            rows = part.rows
            if len(rows.through[0]) or not (math.isfinite(rows.cap_hi) and math.isfinite(rows.cap_lo)):
                lo[sel] = 0.0  # not bounded here: anything from the top
                continue
            if m == n:
                sx0, sx1, sy0, sy1, sua, sub, sva, svb = x0, x1, y0, y1, ua, ub, va, vb
            else:
                sx0, sx1, sy0, sy1, sua, sub, sva, svb = (z[sel] for z in (x0, x1, y0, y1, ua, ub, va, vb))
            within = (sx0 >= bx0) & (sx1 <= bx1) & (sy0 >= by0) & (sy1 <= by1)
            a, b, c = part.tile_rows
            # a u + b v + c is least (most) on a tile where each term is: at its corners.
            au, bu = np.multiply.outer(sua, a), np.multiply.outer(sub, a)
            av, bv = np.multiply.outer(sva, b), np.multiply.outer(svb, b)
            least = np.minimum(au, bu)
            least += np.minimum(av, bv)
            least += c
            most = np.maximum(au, bu, out=au)
            most += np.maximum(av, bv, out=av)
            most += c
            k = len(rows.front[0])
            # q_hi = min(cap_hi, -max(front)) and q_lo = max(cap_lo, max(back)) on the tile
            qhi_lo = np.minimum(rows.cap_hi, -most[:, :k].max(axis=1)) if k else np.full(m, rows.cap_hi)
            qhi_hi = np.minimum(rows.cap_hi, -least[:, :k].max(axis=1)) if k else qhi_lo
            qlo_lo = np.maximum(rows.cap_lo, least[:, k:].max(axis=1)) if len(a) > k else np.full(m, rows.cap_lo)
            qlo_hi = np.maximum(rows.cap_lo, most[:, k:].max(axis=1)) if len(a) > k else qlo_lo
            hit = within & (qhi_lo > qlo_hi + part.margin)
            miss = qhi_hi < qlo_lo - part.margin
            with np.errstate(divide="ignore"):
                d_lo = np.where(qhi_hi > 0, 1.0 / qhi_hi, 0.0) * (1 - _SLACK)
                d_hi = np.where(qhi_lo > 0, 1.0 / qhi_lo, np.inf) * (1 + _SLACK)
            if part.inside is not None:
                # The inside shows where the ray hits and the pixel is within the rim's polygon.
                rim_in, rim_out = _convex_tile_sides(part.inside, sx0, sx1, sy0, sy1)
                d_lo = np.where(rim_in, part.inside_depth, np.where(rim_out, d_lo, np.minimum(d_lo, part.inside_depth)))
                d_hi = np.where(rim_in, part.inside_depth, np.where(rim_out, d_hi, np.maximum(d_hi, part.inside_depth)))
            lo_here, hi_here = lo[sel], hi[sel]
            lo[sel] = np.where(miss, lo_here, np.minimum(lo_here, d_lo))
            hi[sel] = np.where(hit, np.minimum(hi_here, d_hi), hi_here)
        # A ray that meets no part reads the base; every depth is clipped to the object's range.
        lo = np.clip(np.where(np.isfinite(lo), lo, self.far), self.near, self.far)
        hi = np.clip(np.where(np.isfinite(hi), hi, self.far), self.near, self.far)
        return lo, hi


def object_surface(camera: Camera, obj: PlacedObject) -> ObjectSurface:
    """What :func:`object_depth` reads, computed once for an object."""
    parts = []
    points = [obj.part_points(part).reshape(-1, 3) for part in obj.pose.parts]
    starts = np.cumsum([0] + [len(p) for p in points[:-1]])
    proj = camera.project(np.concatenate(points))
    box_lo, box_hi = np.minimum.reduceat(proj, starts).tolist(), np.maximum.reduceat(proj, starts).tolist()
    for part, (rows, tile_rows), (x0, y0), (x1, y1) in zip(obj.pose.parts, _object_rows(camera, obj), box_lo, box_hi):
        size = float(np.abs(tile_rows).max(axis=1, initial=0.0).sum()) + rows.cap_hi + rows.cap_lo
        parts.append(PartSurface(
            rows, (x0, y0, x1, y1),
            open_top_inside(camera, obj, part) if part.open_top else None,
            camera.above_floor_mm - obj.base - OPEN_TOP_FLOOR_MM,
            (tile_rows[0], tile_rows[1], tile_rows[2]), _SLACK * size))
    near, far = depth_range(camera, obj)
    return ObjectSurface(camera, near, far, tuple(parts))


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
    edges: dict[int, set[int]] = {a: set() for a in range(n)}
    for a in range(n):
        for b in range(n):
            if counts[a, b] > counts[b, a]:
                edges[a].add(b)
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


def _whole_tiles(held: np.ndarray, lo: np.ndarray, hi: np.ndarray, on_tile: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tiles (columns) on which one object is the one seen at every overlap pixel: it
    covers them all (``held``, its overlap pixels per tile; ``on_tile``, the tile's) and
    its largest depth is less than every other object's least (absent objects: inf).
    Returns (whether, the object)."""
    at = np.arange(held.shape[1])
    front = np.argmin(hi, axis=0)
    others_lo = lo.copy()
    others_lo[front, at] = np.inf
    return (held[front, at] == on_tile) & (hi[front, at] < others_lo.min(axis=0)), front


def _tile_sums(img: np.ndarray) -> np.ndarray:
    """The true pixels of a bool image per :data:`TILE_PX` tile (its sides are whole tiles)."""
    h, w = img.shape
    x = img.view(np.uint8).reshape(h, w // TILE_PX, TILE_PX)
    across = x[:, :, 0].copy()
    for k in range(1, TILE_PX):
        across += x[:, :, k]
    y = across.reshape(h // TILE_PX, TILE_PX, w // TILE_PX)
    out = y[:, 0].astype(np.int32)
    for k in range(1, TILE_PX):
        out += y[:, k]
    return out


@dataclass
class _Overlaps:
    """What the bounds decide of a scene's overlaps (:func:`_overlaps`), and what is left.

    The *hard* pixels are the overlap pixels on tiles no object wins whole; they are
    numbered ``0 .. hard_px - 1`` in row order."""

    n: int
    windows: tuple[Window, ...]
    masks: tuple[np.ndarray, ...]
    top: int
    left: int
    overlap: np.ndarray
    """Over the scene's window (grown to whole tiles): pixels covered by two silhouettes or more."""
    surfaces: list[ObjectSurface]
    counts: np.ndarray
    """``counts[a, b]`` from the tiles an object wins whole."""
    label_tiles: np.ndarray
    """The object seen on each tile won whole (-1: none), tiles of the window as rows."""
    hard: np.ndarray
    hard_px: int
    pixels: list[tuple[np.ndarray, np.ndarray, np.ndarray]]
    """Per object: its hard pixels as (rows, cols) in the photo and their numbers."""
    maybe: list[np.ndarray]
    """Per object, per hard pixel of it: whether it can be the one seen there by the bounds."""
    many: np.ndarray
    """Per hard pixel: how many objects can be the one seen there."""

    def resolve(self, where: np.ndarray | None = None) -> np.ndarray:
        """The object seen at each hard pixel: the one the bounds leave, or (where
        ``where`` is true, or everywhere; -1 elsewhere) the nearest of those left by
        their depths, a later drop winning a tie, as in the rendered photo."""
        best = np.full(self.hard_px, -1, np.int64)
        best_depth = np.full(self.hard_px, np.inf)
        for i, ((rr, cc, here), ok) in enumerate(zip(self.pixels, self.maybe)):
            left = self.many[here]
            best[here[ok & (left == 1)]] = i
            need = np.nonzero(ok & (left > 1) & (True if where is None else where[here]))[0]
            if not len(need):
                continue
            d = self.surfaces[i].depth(cc[need] + self.left, rr[need] + self.top)
            at_px = here[need]
            win = d <= best_depth[at_px]  # drop order: a later object wins a tie
            best_depth[at_px[win]] = d[win]
            best[at_px[win]] = i
        return best

    def hard_counts(self, seen: np.ndarray) -> np.ndarray:
        """``counts[a, b]`` on the hard pixels where ``seen`` names the object seen (-1: not known)."""
        n = self.n
        counts = np.zeros((n, n), np.int64)
        for i, (_, _, here) in enumerate(self.pixels):
            s = seen[here]
            counts[:, i] += np.bincount(s[(s != i) & (s >= 0)], minlength=n)
        return counts


def _overlaps(camera: Camera, objects: Sequence[PlacedObject], silhouettes: Sequence[BaseGeometry]) -> _Overlaps | None:
    """The silhouettes' overlaps and what the bounds decide there (None: no silhouette in the photo).

    On each :data:`TILE_PX` tile an object's depth lies within
    :meth:`ObjectSurface.tile_bounds`: where one object covers every overlap pixel of a
    tile and its largest depth there is less than every other object's least, it is the
    one seen on the whole tile. On the other tiles, at each pixel, an object whose least
    depth is beyond the largest of another object there cannot be the one seen."""
    n = len(objects)
    shape = (camera.height, camera.width)
    windows = tuple(geometry_window(g, shape) for g in silhouettes)
    masks = raster_masks(silhouettes, windows)
    used = [w for w in windows if w[0] < w[1] and w[2] < w[3]]
    if not used:
        return None
    top, left = min(w[0] for w in used), min(w[2] for w in used)
    # The scene's window, grown to whole tiles.
    ty_n = -(-(max(w[1] for w in used) - top) // TILE_PX)
    tx_n = -(-(max(w[3] for w in used) - left) // TILE_PX)
    rows, cols = ty_n * TILE_PX, tx_n * TILE_PX
    cover = np.zeros((rows, cols), np.uint8)
    for (r0, r1, c0, c1), m in zip(windows, masks):
        cover[r0 - top:r1 - top, c0 - left:c1 - left] += m
    overlap = cover >= 2
    surfaces = [object_surface(camera, o) for o in objects]

    # Per object and tile: its overlap pixels there, and bounds on its depth.
    on_tile = _tile_sums(overlap).ravel()
    held = np.zeros((n, ty_n * tx_n), np.int32)
    lo = np.full((n, ty_n * tx_n), np.inf)
    hi = np.full((n, ty_n * tx_n), np.inf)
    mine: list[tuple[int, int, np.ndarray]] = []  # per object: its overlap pixels on whole tiles, and where
    for i, ((r0, r1, c0, c1), m) in enumerate(zip(windows, masks)):
        if r0 >= r1 or c0 >= c1:  # outside the photo
            mine.append((0, 0, np.zeros((0, 0), bool)))
            continue
        a0, b0 = (r0 - top) // TILE_PX * TILE_PX, (c0 - left) // TILE_PX * TILE_PX
        a1, b1 = -(-(r1 - top) // TILE_PX) * TILE_PX, -(-(c1 - left) // TILE_PX) * TILE_PX
        grown = np.zeros((a1 - a0, b1 - b0), bool)
        grown[r0 - top - a0:r1 - top - a0, c0 - left - b0:c1 - left - b0] = m
        grown &= overlap[a0:a1, b0:b1]
        mine.append((a0, b0, grown))
        counts_here = _tile_sums(grown)
        tr, tc = np.nonzero(counts_here)
        ids = (tr + a0 // TILE_PX) * tx_n + (tc + b0 // TILE_PX)
        held[i, ids] = counts_here[tr, tc]
        lo[i, ids], hi[i, ids] = surfaces[i].near, surfaces[i].far
    tiles = np.nonzero(on_tile)[0]
    whole, front = _whole_tiles(held[:, tiles], lo[:, tiles], hi[:, tiles], on_tile[tiles])
    # The depth ranges decide some tiles; the others need each object's bounds there.
    open_tiles = np.zeros(ty_n * tx_n, bool)
    open_tiles[tiles[~whole]] = True
    for i in range(n):
        ids = np.nonzero(open_tiles & (held[i] > 0))[0]
        if len(ids):
            lo[i, ids], hi[i, ids] = surfaces[i].tile_bounds(left + (ids % tx_n) * TILE_PX, top + (ids // tx_n) * TILE_PX)
    whole, front = _whole_tiles(held[:, tiles], lo[:, tiles], hi[:, tiles], on_tile[tiles])
    t_held = held[:, tiles]
    counts = np.zeros((n, n), np.int64)
    for b in range(n):
        counts[:, b] += np.bincount(front[whole], weights=t_held[b, whole], minlength=n).astype(np.int64)
    label_tiles = np.full(ty_n * tx_n, -1, np.int64)
    label_tiles[tiles[whole]] = front[whole]
    # The other tiles, pixel by pixel.
    hard_tiles = np.zeros(ty_n * tx_n, bool)
    hard_tiles[tiles[~whole]] = True
    hard = overlap & np.repeat(np.repeat(hard_tiles.reshape(ty_n, tx_n), TILE_PX, axis=0), TILE_PX, axis=1)
    hard_px = int(np.count_nonzero(hard))
    pixels: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # per object: rows, cols (photo), slots
    maybe: list[np.ndarray] = []
    many = np.zeros(hard_px, np.int64)
    if hard_px:
        hard_r, hard_c = np.nonzero(hard)  # hard pixel k is (hard_r[k], hard_c[k]), in row order
        tiles_of: list[np.ndarray] = []
        first = np.full(hard_px, np.inf)  # the least upper bound at each pixel...
        second = np.full(hard_px, np.inf)  # ...and the next least
        for i, (a0, b0, grown) in enumerate(mine):
            # the hard pixels in the object's rows, then those of its window it holds
            k0, k1 = np.searchsorted(hard_r, (a0, a0 + grown.shape[0]))
            c_in = hard_c[k0:k1]
            here = np.nonzero((c_in >= b0) & (c_in < b0 + grown.shape[1]))[0] + k0
            here = here[grown[hard_r[here] - a0, hard_c[here] - b0]]
            rr, cc = hard_r[here], hard_c[here]
            tile = (rr // TILE_PX) * tx_n + cc // TILE_PX
            pixels.append((rr, cc, here))
            tiles_of.append(tile)
            h = hi[i, tile]
            second[here] = np.minimum(second[here], np.maximum(first[here], h))
            first[here] = np.minimum(first[here], h)
        # An object can be the one seen only where its least depth is within the others' least bound.
        for i, ((_, _, here), tile) in enumerate(zip(pixels, tiles_of)):
            f = first[here]
            others = np.where(hi[i, tile] == f, second[here], f)
            ok = lo[i, tile] <= others
            maybe.append(ok)
            many += np.bincount(here[ok], minlength=hard_px)
    else:
        pixels = [(np.zeros(0, np.int64),) * 3 for _ in range(n)]
        maybe = [np.zeros(0, bool) for _ in range(n)]
    return _Overlaps(n, windows, masks, top, left, overlap, surfaces, counts,
                     label_tiles.reshape(ty_n, tx_n), hard, hard_px, pixels, maybe, many)


def scene_visibility(camera: Camera, objects: Sequence[PlacedObject], silhouettes: Sequence[BaseGeometry]) -> Visibility:
    """The z-buffer over the overlaps of the silhouettes, and the ranks it gives.

    Who shows at an overlap pixel is decided from bounds where they suffice
    (:func:`_overlaps`); where more than one object is left, the depths of those left are
    computed (:meth:`ObjectSurface.depth`) and the nearest wins, a later drop winning a
    tie, as in the rendered photo."""
    n = len(objects)
    ov = _overlaps(camera, objects, silhouettes)
    if ov is None:
        return Visibility(np.zeros((n, n), np.int64), ranks_from_counts(np.zeros((n, n)), top_order(objects))[0], (), 0)
    label = np.repeat(np.repeat(ov.label_tiles, TILE_PX, axis=0), TILE_PX, axis=1)
    label[~ov.overlap] = -1
    counts = ov.counts
    if ov.hard_px:
        best = ov.resolve()
        label[ov.hard] = best
        counts = counts + ov.hard_counts(best)
    np.fill_diagonal(counts, 0)
    ranks, broken = ranks_from_counts(counts, top_order(objects))
    return Visibility(counts, ranks, broken, int(np.count_nonzero(ov.overlap)),
                      SeenImage(ov.top, ov.left, label, ov.masks, ov.windows))


def scene_ranks(camera: Camera, objects: Sequence[PlacedObject], silhouettes: Sequence[BaseGeometry]) -> tuple[int, ...]:
    """The ranks of :func:`scene_visibility`, the same for every scene, computing depths
    only where the ranks depend on them (the study's path).

    The ranks read of the pixel counts only which of ``counts[a, b]`` and ``counts[b, a]``
    is larger, and the counts of the edges of cycles. Each count lies between the pixels
    the bounds give it for sure and those that could be its (the hard pixels where its
    object is still a candidate); a pair whose bounds already tell which count is larger
    (or that they are equal) needs no depth. The hard pixels of the other pairs are
    resolved exactly (:meth:`_Overlaps.resolve`), then those of the pairs on a cycle
    (whose counts the cycle breaking compares), and the ranks follow from counts that
    order every pair as the exact ones do and equal them on the cycles."""
    n = len(objects)
    ov = _overlaps(camera, objects, silhouettes)
    if ov is None:
        return ranks_from_counts(np.zeros((n, n)), top_order(objects))[0]
    seen = ov.resolve(np.zeros(ov.hard_px, bool))  # what the bounds alone tell
    open_px = np.zeros(ov.hard_px, bool)  # hard pixels whose object seen is not known yet
    cover = np.zeros((n, ov.hard_px), bool)
    for i, ((_, _, here), ok) in enumerate(zip(ov.pixels, ov.maybe)):
        cover[i, here] = True
        open_px[here[ok & (ov.many[here] > 1)]] = True
    sure = ov.counts + ov.hard_counts(seen)
    np.fill_diagonal(sure, 0)

    def bounds() -> tuple[np.ndarray, np.ndarray]:
        """(least, most) of every count: the sure pixels, plus the open ones a candidate covers."""
        extra = np.zeros((n, n), np.int64)
        for i, ((_, _, here), ok) in enumerate(zip(ov.pixels, ov.maybe)):
            cand = here[ok & open_px[here]]
            if len(cand):
                extra[i] = np.count_nonzero(cover[:, cand], axis=1)
        np.fill_diagonal(extra, 0)
        return sure, sure + extra

    def settle(pairs: np.ndarray) -> None:
        """Resolve the open pixels the counts of ``pairs`` (a, b) depend on."""
        nonlocal sure
        need = np.zeros(ov.hard_px, bool)
        for a, b in zip(*np.nonzero(pairs)):
            need |= cover[a] & cover[b]
        need &= open_px
        if not need.any():
            return
        best = ov.resolve(need)
        known = np.where(need, best, -1)
        sure = sure + ov.hard_counts(known)
        np.fill_diagonal(sure, 0)
        open_px[need] = False

    least, most = bounds()
    ahead = least > most.T  # counts[a, b] > counts[b, a] for sure
    even = (most <= least.T) & (most.T <= least)  # equal for sure
    open_pairs = np.triu(~(ahead | ahead.T | even), 1)
    if open_pairs.any():
        settle(open_pairs)
        least, most = bounds()
    exact = (least == most) & (least.T == most.T)
    ahead = least > most.T
    # Pairs on a cycle: each reaches the other in the graph of the edges.
    reach = ahead | np.eye(n, dtype=bool)
    for _ in range(max(n - 1, 1).bit_length()):
        reach = (reach.astype(np.int64) @ reach.astype(np.int64)) > 0
    cyclic = reach & reach.T & ~np.eye(n, dtype=bool) & ~exact
    if cyclic.any():
        settle(np.triu(cyclic | cyclic.T, 1))
        least, most = bounds()
        exact = (least == most) & (least.T == most.T)
        ahead = least > most.T
    counts = np.where(exact, least, ahead.astype(np.int64))
    return ranks_from_counts(counts, top_order(objects))[0]
