"""What the camera sees of a synthetic scene: the nearest surface per pixel, and the depth
ranks that follow from it.

One rule in one place, used by both paths: the renderer (:mod:`cepb_annotate.synth.render`)
paints the photo, the depth image and the label image from :func:`object_depth`, and the
geometry-only path (:attr:`cepb_annotate.synth.generator.SynthScene.ranks`, the difficulty
study) computes the same z-buffer on the pixels where silhouettes overlap only. Both
rasterise the silhouettes with :func:`raster_mask` and evaluate the same per-pixel depths,
so they give the same ranks, pixel for pixel.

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
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np
from shapely.geometry.base import BaseGeometry

from cepb_annotate.core.raster import geometry_mask
from cepb_annotate.core.shape_table import Part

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


@cache
def part_half_spaces(part: Part) -> HalfSpaces:
    """The half-space form of a part (cached: parts are the shape table's)."""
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


def _part_depth(camera: Camera, obj: PlacedObject, part: Part, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Distance along the optical axis where each pixel's ray enters the part (inf: misses).

    The ray of pixel ``(u, v) = ((x - cx) / fx, (y - cy) / fy)`` at depth ``d`` is the
    point ``(u d, v d)`` at height ``camera - d``; a half-space then reads ``a d <= b`` with
    ``a`` affine in (u, v) and ``b`` the same for every pixel. In ``q = 1 / d`` that is
    ``q >= a / b`` when b > 0 and ``q <= a / b`` when b < 0: the nearest point of the part
    on the ray is the largest q allowed, and the ray misses when the bounds cross."""
    hs = part_half_spaces(part)
    c, s = math.cos(obj.yaw), math.sin(obj.yaw)
    wx, wy = c * hs.mx - s * hs.my, s * hs.mx + c * hs.my  # the normals in the world
    top = camera.above_floor_mm
    b = hs.alpha + wx * obj.x + wy * obj.y + hs.beta * (top - obj.base)
    near, far = top - obj.base - hs.z_hi, top - obj.base - hs.z_lo
    pos, neg, zero = b > 0, b < 0, b == 0
    out = np.empty(len(u))
    for k in range(0, len(u), _CHUNK):
        uc, vc = u[k:k + _CHUNK], v[k:k + _CHUNK]
        q_hi = np.full(len(uc), 1.0 / near if near > 0 else np.inf)
        q_lo = np.full(len(uc), 1.0 / far if far > 0 else np.inf)
        if neg.any():
            q_hi = np.minimum(q_hi, _affine_max(uc, vc, -wx[neg] / b[neg], -wy[neg] / b[neg], -hs.beta[neg] / b[neg], -1))
        if pos.any():
            q_lo = np.maximum(q_lo, _affine_max(uc, vc, wx[pos] / b[pos], wy[pos] / b[pos], hs.beta[pos] / b[pos], 1))
        hit = q_hi >= q_lo
        if zero.any():  # a face through the camera: the ray must be on its inner side
            hit &= _affine_max(uc, vc, wx[zero], wy[zero], hs.beta[zero], 1) <= 0
        out[k:k + _CHUNK] = np.where(hit, 1.0 / q_hi, np.inf)
    return out


def _affine_max(u: np.ndarray, v: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray, sign: int) -> np.ndarray:
    """``sign * max_k sign * (a_k u + b_k v + c_k)`` per pixel (elementwise, so every pixel's
    value is the same whichever other pixels it is computed with)."""
    vals = np.multiply.outer(u, a)
    vals += np.multiply.outer(v, b)
    vals += c
    return vals.max(axis=1) if sign > 0 else -vals.max(axis=1)


def _inside_convex(poly: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Whether points lie inside a convex polygon (either orientation; boundary counts in)."""
    a, b = poly, np.roll(poly, -1, axis=0)
    cross = (b[:, 0] - a[:, 0]) * (y[:, None] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (x[:, None] - a[:, 0])
    return np.all(cross >= 0, axis=1) | np.all(cross <= 0, axis=1)


def open_top_inside(camera: Camera, obj: PlacedObject, part: Part) -> np.ndarray:
    """The photo polygon through which an open container's inside shows."""
    rim = camera.project(obj.part_points(part)[-1])
    centre = rim.mean(axis=0)
    return (rim - centre) * OPEN_TOP_INSIDE + centre


def object_depth(camera: Camera, obj: PlacedObject, cols: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """The depth (mm along the optical axis) of an object's nearest surface at pixel
    centres ``(cols + 0.5, rows + 0.5)`` of its silhouette."""
    px, py = cols + 0.5, rows + 0.5
    u, v = (px - camera.cx) / camera.fx, (py - camera.cy) / camera.fy
    depth = np.full(len(px), np.inf)
    for part in obj.pose.parts:
        # Only the pixels in the part's photo box can see it.
        proj = camera.project(obj.part_points(part).reshape(-1, 3))
        (x0, y0), (x1, y1) = proj.min(axis=0), proj.max(axis=0)
        sel = np.nonzero((px >= x0) & (px <= x1) & (py >= y0) & (py <= y1))[0]
        if not len(sel):
            continue
        d = _part_depth(camera, obj, part, u[sel], v[sel])
        if part.open_top:
            inside = _inside_convex(open_top_inside(camera, obj, part), px[sel], py[sel])
            d = np.where(inside & np.isfinite(d), camera.above_floor_mm - obj.base - OPEN_TOP_FLOOR_MM, d)
        depth[sel] = np.minimum(depth[sel], d)
    # Within the object's own depth range, by the very numbers dominates() compares.
    near, far = depth_range(camera, obj)
    return np.clip(np.where(np.isfinite(depth), depth, far), near, far)


def depth_range(camera: Camera, obj: PlacedObject) -> tuple[float, float]:
    """The depths of the object's top and of its base."""
    return camera.above_floor_mm - obj.top, camera.above_floor_mm - obj.base


# --- ranks -----------------------------------------------------------------------------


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
    conflicts: tuple[tuple[int, int, int], ...]
    """``(seen, ranked_front, pixels)``: overlap pixels where the object seen is not the
    front-most one by rank, per pair (most pixels first)."""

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


def dominates(camera: Camera, a: PlacedObject, b: PlacedObject) -> bool:
    """Whether ``a`` is nearer the camera than ``b`` wherever both could show: the depth
    of its base is less than the depth of b's top (or equal, and ``a`` was dropped later,
    which wins a tie in the z-buffer). Every depth :func:`object_depth` gives lies in its
    object's :func:`depth_range`, so reading a by its base and b by any depth of b's gives
    the z-buffer's answer: :func:`scene_visibility` skips such pairs."""
    a_far, b_near = depth_range(camera, a)[1], depth_range(camera, b)[0]
    return a_far < b_near or (a_far == b_near and a.drop_index > b.drop_index)


def _ordered(camera: Camera, objects: Sequence[PlacedObject], i: int, j: int) -> bool:
    return dominates(camera, objects[i], objects[j]) or dominates(camera, objects[j], objects[i])


def scene_visibility(camera: Camera, objects: Sequence[PlacedObject], silhouettes: Sequence[BaseGeometry]) -> Visibility:
    """The z-buffer over the overlaps of the silhouettes, and the ranks it gives."""
    n = len(objects)
    shape = (camera.height, camera.width)
    windows = [geometry_window(g, shape) for g in silhouettes]
    masks = [raster_mask(g, shape, win) for g, win in zip(silhouettes, windows)]
    used = [w for w in windows if w[0] < w[1] and w[2] < w[3]]
    if not used:
        return Visibility(np.zeros((n, n), np.int64), ranks_from_counts(np.zeros((n, n)), top_order(objects))[0], (), 0, ())
    top, left = min(w[0] for w in used), min(w[2] for w in used)
    rows, cols = max(w[1] for w in used) - top, max(w[3] for w in used) - left
    cover = np.zeros((rows, cols), np.uint8)
    for (r0, r1, c0, c1), m in zip(windows, masks):
        cover[r0 - top:r1 - top, c0 - left:c1 - left] += m
    overlap = cover >= 2
    # The overlap pixels are numbered; each object's are looked up by position.
    slot = np.full((rows, cols), -1, np.int64)
    overlap_px = int(overlap.sum())
    slot[overlap] = np.arange(overlap_px)
    # Where one object lies wholly above another, it shows wherever both could: their
    # depths need not be computed there. Elsewhere an object stands for itself by its
    # base, the farthest it can be; that never changes who wins (see dominates).
    best_depth = np.full(overlap_px, np.inf)
    best = np.full(overlap_px, -1, np.int64)
    slots: list[np.ndarray] = []
    for i, ((r0, r1, c0, c1), m) in enumerate(zip(windows, masks)):
        mine = m & overlap[r0 - top:r1 - top, c0 - left:c1 - left]
        exact = np.zeros_like(mine)
        for j, ((q0, q1, d0, d1), mj) in enumerate(zip(windows, masks)):
            if j == i or _ordered(camera, objects, i, j):
                continue
            a0, a1, b0, b1 = max(r0, q0), min(r1, q1), max(c0, d0), min(c1, d1)
            if a0 < a1 and b0 < b1:
                exact[a0 - r0:a1 - r0, b0 - c0:b1 - c0] |= mj[a0 - q0:a1 - q0, b0 - d0:b1 - d0]
        rr, cc = np.nonzero(mine)
        here = slot[rr + (r0 - top), cc + (c0 - left)]
        slots.append(here)
        d = np.full(len(rr), depth_range(camera, objects[i])[1])
        need = exact[rr, cc]
        d[need] = object_depth(camera, objects[i], cc[need] + c0, rr[need] + r0)
        win = d <= best_depth[here]  # drop order: a later object wins a tie
        best_depth[here[win]] = d[win]
        best[here[win]] = i
    counts = np.zeros((n, n), np.int64)
    for i, here in enumerate(slots):
        seen = best[here]
        counts[:, i] += np.bincount(seen[seen != i], minlength=n)
    ranks, broken = ranks_from_counts(counts, top_order(objects))
    predicted = np.full(overlap_px, -1, np.int64)
    for i in sorted(range(n), key=lambda k: -ranks[k]):  # back to front: the front-most is written last
        predicted[slots[i]] = i
    wrong = predicted != best
    conflict = np.bincount(best[wrong] * n + predicted[wrong], minlength=n * n).reshape(n, n)
    pairs = sorted(((int(conflict[a, b]), a, b) for a in range(n) for b in range(n) if conflict[a, b]),
                   key=lambda t: (-t[0], t[1], t[2]))
    return Visibility(counts, ranks, broken, overlap_px, tuple((a, b, p) for p, a, b in pairs))
