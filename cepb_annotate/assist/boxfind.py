"""The clear box found in the photo: its floor's plane without marked corners or depth.

Without a depth image the scale is the assist's weakest guess: the default camera
400-1000 mm away, then the range the accepted proposals span, which a wrong fit widens.
The box itself is a ruler: its rim (the opening at the top) and its inner floor are
rectangles of known sizes (the shape table's ``boxes``), the wall's height apart, and
from above both show as straight edges, the rim's long and strong, the floor's faint
(seen through the clear walls) and partly hidden by the pile. :func:`find_floor`:

1. the photo's long straight lines (Canny's edges, thresholds from the photo's own
   gradients; the Hough transform; on a copy :data:`WORK_WIDTH` pixels wide);
2. the quadrilaterals of two nearly parallel pairs of them meeting nearly at right
   angles, covering at least :data:`MIN_AREA_SHARE` of the photo, the largest first
   (the rim is the box's outermost rectangle), whose four sides lie on edges over at
   least :data:`MIN_SUPPORT` of their length;
3. each as the rim: the planar pose of a rectangle of the rim's size seen by the camera
   (IPPE refined by least squares), refused when its corners reproject worse than
   :data:`~cepb_annotate.assist.floor.MISFIT_SHARE` of its size;
4. the floor it implies: the floor's rectangle, centred under the rim, parallel to it,
   the wall's height below it (within :data:`WALL_TOLERANCE`, searched: which edge of
   the rim's lip the lines found is not known); at least two of its sides must show
   in the photo, and at least two of the walls' corners (from each floor corner up to
   the rim's corner above it): a straight edge there clearly stronger than the surface
   beside it (:data:`MIN_CONTRAST`).

The first rectangle that passes gives the floor's plane (:class:`FloorPlane` with
``found``); none: None, and the caller falls back on what it had. The implied floor and
walls are the safeguard: a rectangle of the rim's proportions among the objects, or a
photo without the box, gives no floor the wall's height below it whose edges the photo
shows. What it does not guard against is the wrong box named: the two boxes are nearly
alike in shape (the larger about 1.4 times the smaller, the wall 1.2 times), so the
smaller named the larger is found, about 1.4 times too far. A lens other than the
intrinsics assumed moves the distances found, but hardly the floor's pixels per mm,
which is what the fit uses (the floor's size in the photo over its size in mm).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import cv2
import numpy as np
import shapely

from cepb_annotate.assist.camera import Intrinsics
from cepb_annotate.assist.floor import MISFIT_SHARE, FloorPlane, order_corners, plane_through, rectangle_pose
from cepb_annotate.core.errors import CepbError
from cepb_annotate.core.shape_table import ClearBox

WORK_WIDTH = 640
"""The photo is searched on a copy this many pixels wide (the box's edges are long)."""
MAX_LINES = 40
"""At most this many distinct straight lines are kept, the longest first."""
MIN_LINE_SHARE = 0.12
"""A line is looked for when it runs at least this share of the photo's smaller side."""
PARALLEL_DEGREES = 15.0
"""Opposite sides of the box differ in direction by at most this much (perspective)."""
MIN_CORNER_DEGREES = 60.0
"""Adjacent sides meet at no less than this angle."""
MIN_AREA_SHARE = 0.05
"""The box's rim encloses at least this share of the photo (a box seen from afar is of no use)."""
MAX_RIMS = 40
"""At most this many rectangles (the largest whose sides lie on edges) are tried as the rim."""
MIN_SUPPORT = 0.5
"""Each side of the rim lies on the photo's edges over at least this share of its length."""
WALL_TOLERANCE = 0.25
"""The floor is looked for the wall's height below the rim, within this share of it."""
MIN_CONTRAST = 2.0
"""A side of the floor shows when the gradient across it is this many times that of the
surface beside it."""


@dataclass(frozen=True)
class FoundBox:
    """The box found: its floor's plane, the floor's and the rim's quadrilaterals (photo
    pixels, in order around)."""

    floor: FloorPlane
    floor_corners: tuple[tuple[float, float], ...]
    rim_corners: tuple[tuple[float, float], ...]
    support: float
    """The least share of a rim's side's length on the photo's edges."""
    contrast: float
    """How clearly the floor's sides show (:func:`_contrast`, the second least of four)."""


def find_floor(photo: np.ndarray, box: ClearBox, camera: Intrinsics) -> FoundBox | None:
    """The box's floor found from its rim's edges in the photo and checked by its floor's
    and its walls' corners (see the module's description); None when no rim with its
    floor in place is found."""
    w = photo.shape[1]
    k = min(1.0, WORK_WIDTH / w)
    gray = cv2.cvtColor(photo, cv2.COLOR_RGB2GRAY) if photo.ndim == 3 else photo
    small = cv2.resize(gray, None, fx=k, fy=k, interpolation=cv2.INTER_AREA) if k < 1 else gray.copy()
    small = cv2.GaussianBlur(small, (0, 0), 1.0)
    edges = _edges(small)
    near = cv2.dilate(edges, np.ones((3, 3), np.uint8)) > 0
    blurred = cv2.GaussianBlur(gray.astype(np.float32), (0, 0), 1.5)
    gx = cv2.Sobel(blurred, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
    gy = cv2.Sobel(blurred, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
    tried = 0
    # The largest first: the rim is the outermost rectangle of the box (a smaller one is
    # an object, or the floor itself).
    for quad in _quads(_lines(edges), MIN_AREA_SHARE * small.shape[0] * small.shape[1]):
        sup = min(_support(near, quad[m], quad[(m + 1) % 4]) for m in range(4))
        if sup < MIN_SUPPORT:
            continue
        tried += 1
        if tried > MAX_RIMS:
            break
        try:
            pts = order_corners([(float(x), float(y)) for x, y in quad / k])
        except CepbError:
            continue
        rim = _rectangle_pose(pts, box.rim_mm, camera)
        if rim is None:
            continue
        found = _floor_below(rim, box, camera, (gx, gy))
        if found is not None:
            plane, corners, contrast = found
            return FoundBox(plane, _tuples(corners), _tuples(pts), sup, contrast)
    return None


def _tuples(pts: np.ndarray) -> tuple[tuple[float, float], ...]:
    return tuple((round(float(x), 2), round(float(y), 2)) for x, y in pts)


def _edges(gray: np.ndarray) -> np.ndarray:
    """Canny's edges, the thresholds from the image's own gradients (its light's level
    and contrast do not matter): the 60th and 85th percentiles of the gradient's size."""
    gx = cv2.Sobel(gray, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(gray, cv2.CV_32F, 0, 1, ksize=3)
    mag = np.hypot(gx, gy)
    lo, hi = np.percentile(mag, (60.0, 85.0))
    hi = max(float(hi), 1.0)
    return cv2.Canny(gray, max(float(lo), 0.4 * hi), hi, L2gradient=True)


def _lines(edges: np.ndarray) -> list[tuple[float, float]]:
    """The longest distinct straight lines as (rho, theta), the strongest first."""
    h, w = edges.shape
    found = cv2.HoughLines(edges, 1, math.pi / 360, max(20, int(MIN_LINE_SHARE * min(h, w))))
    out: list[tuple[float, float]] = []
    if found is None:
        return out
    for rho, theta in found[:, 0]:
        r, t = float(rho), float(theta)
        if any(_same_line((r, t), o) for o in out):
            continue
        out.append((r, t))
        if len(out) >= MAX_LINES:
            break
    return out


def _same_line(a: tuple[float, float], b: tuple[float, float]) -> bool:
    (ra, ta), (rb, tb) = a, b
    if abs(ta - tb) < math.radians(3) and abs(ra - rb) < 6:
        return True
    return abs(abs(ta - tb) - math.pi) < math.radians(3) and abs(ra + rb) < 6


def _angle_gap(ta: float, tb: float) -> float:
    d = abs(ta - tb) % math.pi
    return min(d, math.pi - d)


def _quads(lines: list[tuple[float, float]], min_area: float) -> list[np.ndarray]:
    """Every convex quadrilateral of two pairs of nearly parallel lines meeting nearly at
    right angles, of at least ``min_area``, the largest first (corners in order around)."""
    if len(lines) < 4:
        return []
    rho = np.array([r for r, _ in lines])
    theta = np.array([t for _, t in lines])
    i, j = np.triu_indices(len(lines), 1)
    gap = np.abs(theta[i] - theta[j]) % math.pi
    par = np.minimum(gap, math.pi - gap) < math.radians(PARALLEL_DEGREES)
    pi, pj = i[par], j[par]
    a, b = np.triu_indices(len(pi), 1)
    l1, l2, l3, l4 = pi[a], pj[a], pi[b], pj[b]
    cross = np.abs(theta[l1] - theta[l3]) % math.pi
    keep = (np.minimum(cross, math.pi - cross) >= math.radians(MIN_CORNER_DEGREES))
    keep &= (l1 != l3) & (l1 != l4) & (l2 != l3) & (l2 != l4)
    l1, l2, l3, l4 = l1[keep], l2[keep], l3[keep], l4[keep]
    if not len(l1):
        return []

    def meet(p: np.ndarray, q: np.ndarray) -> np.ndarray:
        c1, s1, c2, s2 = np.cos(theta[p]), np.sin(theta[p]), np.cos(theta[q]), np.sin(theta[q])
        det = c1 * s2 - s1 * c2
        det = np.where(np.abs(det) < 1e-9, np.nan, det)
        return np.stack(((rho[p] * s2 - rho[q] * s1) / det, (c1 * rho[q] - c2 * rho[p]) / det), axis=-1)

    quads = np.stack((meet(l1, l3), meet(l3, l2), meet(l2, l4), meet(l4, l1)), axis=1)  # (n, 4, 2)
    x, y = quads[..., 0], quads[..., 1]
    area = 0.5 * (x * np.roll(y, -1, axis=1) - y * np.roll(x, -1, axis=1)).sum(axis=1)
    good = np.isfinite(area) & (np.abs(area) >= min_area)
    quads, area = quads[good], np.abs(area[good])
    return [quads[m] for m in np.argsort(-area)]


def _support(near: np.ndarray, p: np.ndarray, q: np.ndarray) -> float:
    """The share of the side from ``p`` to ``q`` (work pixels) on edges; off the photo counts as none."""
    n = max(8, int(np.hypot(*(q - p)) / 2))
    ts = (np.arange(n) + 0.5) / n
    pts = p[None] + ts[:, None] * (q - p)[None]
    h, w = near.shape
    xs, ys = np.round(pts[:, 0]).astype(int), np.round(pts[:, 1]).astype(int)
    ok = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
    return float(near[ys[ok], xs[ok]].sum()) / n


def _rectangle_pose(pts: np.ndarray, size: tuple[float, float], camera: Intrinsics
                    ) -> tuple[np.ndarray, np.ndarray, float] | None:
    """The rim's pose (:func:`~cepb_annotate.assist.floor.rectangle_pose`, refined): its
    rotation, centre (camera mm) and reprojection error (px); None when it lies behind the
    camera or misfits by over :data:`MISFIT_SHARE` of the quadrilateral's size."""
    pose = rectangle_pose(pts, size, camera, refine=True)
    if pose is None or pose[2][2] <= 0:
        return None
    err, rot, centre = pose
    if err > MISFIT_SHARE * math.sqrt(shapely.Polygon(pts).area):
        return None
    return rot, centre, err


def _project(camera: Intrinsics, world: np.ndarray) -> np.ndarray:
    return np.column_stack((camera.cx + camera.fx * world[:, 0] / world[:, 2],
                            camera.cy + camera.fy * world[:, 1] / world[:, 2]))


def _rectangle(centre: np.ndarray, axes: tuple[np.ndarray, np.ndarray], size: tuple[float, float]) -> np.ndarray:
    """A rectangle's corners in camera mm, in order around."""
    a, b = size
    local = np.array([[-a / 2, -b / 2], [a / 2, -b / 2], [a / 2, b / 2], [-a / 2, b / 2]])
    return centre[None] + local[:, :1] * axes[0][None] + local[:, 1:] * axes[1][None]


def _floor_below(rim: tuple[np.ndarray, np.ndarray, float], box: ClearBox, camera: Intrinsics,
                 grad: tuple[np.ndarray, np.ndarray]) -> tuple[FloorPlane, np.ndarray, float] | None:
    """The floor under this rim: the rectangle of the floor's size, centred under the rim,
    parallel to it, at the depth within :data:`WALL_TOLERANCE` of the wall's height below
    it whose sides the photo shows best, with that score (the second best contrast of its
    four sides: the pile may hide some, and a lamp's blur weakens those across it).
    None when fewer than two sides show (:data:`MIN_CONTRAST`), or fewer than two of the
    walls' corners (from each floor corner up to the rim's above it)."""
    rot, c, misfit = rim
    axes = (rot[:, 0], rot[:, 1])
    n = rot[:, 2]
    best: tuple[float, float, np.ndarray, np.ndarray] | None = None
    coarse = np.linspace(1 - WALL_TOLERANCE, 1 + WALL_TOLERANCE, 11)
    for shares, reach in ((coarse, 3), (None, 1)):
        if shares is None:  # then finer around the best, the edge within a pixel
            if best is None or best[0] < MIN_CONTRAST:  # not even within three pixels
                return None
            shares = np.clip(best[1] + np.linspace(-0.03, 0.03, 13), 1 - WALL_TOLERANCE, 1 + WALL_TOLERANCE)
            best = None
        for share in shares:
            centre = c - float(share) * box.wall_mm * n
            world = _rectangle(centre, axes, box.floor_mm)
            if (world[:, 2] <= 1.0).any():
                continue
            px = _project(camera, world)
            sides = sorted(_contrast(grad, px[m], px[(m + 1) % 4], reach) for m in range(4))
            score = sides[2] + 1e-3 * sum(sides)  # two sides must show; all four break ties
            if best is None or score > best[0]:
                best = (score, float(share), centre, px)
    if best is None or best[0] < MIN_CONTRAST:
        return None
    score, _, centre, px = best
    top = _project(camera, _rectangle(c, axes, box.rim_mm))
    creases = sorted(_contrast(grad, px[m], top[m]) for m in range(4))
    if creases[2] < MIN_CONTRAST:
        return None
    return replace(plane_through(centre, n, misfit, box.wall_mm), found=True), px, score


def _contrast(grad: tuple[np.ndarray, np.ndarray], p: np.ndarray, q: np.ndarray, reach: int = 1) -> float:
    """How clearly the photo shows a straight edge from ``p`` to ``q``: the median along it
    (the middle 80 %) of the gradient across it, the best within ``reach`` pixels either
    way, over the same median on parallel lines 6-20 px away on both sides (the
    surface's own texture); 0 when the segment leaves the photo."""
    gx, gy = grad
    h, w = gx.shape
    span = q - p
    length = float(np.hypot(*span))
    if length < 10:
        return 0.0
    d = span / length
    nrm = np.array([-d[1], d[0]])
    ts = np.linspace(0.1, 0.9, max(16, int(length / 8)))
    base = p[None] + ts[:, None] * span[None]
    near = 2 * reach + 1
    offsets = np.array([*range(-reach, reach + 1), *[s * o for o in range(6, 21, 2) for s in (-1, 1)]], float)
    pts = base[None] + offsets[:, None, None] * nrm[None, None]
    xs, ys = np.round(pts[..., 0]).astype(int), np.round(pts[..., 1]).astype(int)
    ok = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
    if not ok[:near].all():
        return 0.0
    vals = np.abs(gx[ys.clip(0, h - 1), xs.clip(0, w - 1)] * nrm[0] + gy[ys.clip(0, h - 1), xs.clip(0, w - 1)] * nrm[1])
    # Each line's median over its samples within the photo (sorted, those outside last).
    count = ok.sum(axis=1)
    ranked = np.sort(np.where(ok, vals, np.inf), axis=1)
    rows = np.arange(len(ranked))
    lo, hi = np.maximum((count - 1) // 2, 0), np.maximum(count // 2, 0)
    med = 0.5 * (ranked[rows, lo] + ranked[rows, hi])
    usable = ok.mean(axis=1) >= 0.8
    off = med[near:][usable[near:]]
    if len(off) < 8:
        return 0.0
    return float(med[:near].max()) / max(float(np.median(off)), 1e-3)
