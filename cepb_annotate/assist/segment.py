"""The visible region of the clicked object, on the working grid, without model weights.

Two cues, the depth image first when there is one:

* **Depth.** The D435 measures the pile's surface. Where it jumps by more than
  :func:`edge_jump_mm` between neighbouring working pixels there is an object's edge
  (or no reading, which the sensor gives at steep edges). The connected surface under
  the clicks, between such edges, is the object's visible region as depth sees it; it
  is trusted when its size fits the object. Two things keep it from running on into
  what is not the object: the plane the objects rest on (the table or the box's floor,
  found in the depth image), whose pixels are cut away when the clicked surface stands
  clearly above it (an object whose surface comes down to the table without a step: a
  dome, a soft toy, a leaning board); and, for a surface still too large for the object
  (a neighbour as high over a small step), finer steps, taken where they split it.
  Pixels nearer the camera than the object's top are in front of it (never the table's:
  on a table seen obliquely the table itself comes nearer).
* **Colour.** :func:`cv2.grabCut` (colour models of object and surroundings, a graph cut
  along colour edges), seeded with the clicks (certain object), the negative clicks, the
  pixels of objects in front, of depth in front or far behind (certain background), and
  the depth region or, without depth, a disk of the object's expected size (probably
  object). The result stays within the depth surface (even one too large for the
  object) or on the slopes beside it, no farther than the object's sides can show; a
  trusted depth region is kept whole.

The region is the connected piece of the result that holds the (first) click. Without
depth, the result's other pieces that touch what is in front are taken as the object's
too (seen on both sides of something lying across it): the fit may cover them freely.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

GRABCUT_ITERATIONS = 3
GRABCUT_SEED = 12345
FINER_JUMPS = (0.6, 0.4)
"""A depth surface too large for the object (it runs on into a neighbour as high, over a
small step) is looked for again with the edge step scaled by these, in turn."""
FINER_SPLIT = 0.7
"""...taken only when it is at most this share of the first (a split, not frayed edges)."""
TABLE_CLEARANCE = 2.0
"""The table's plane is excluded only under a clicked surface this many tolerances above it."""
RIM_STEPS = 48
"""A depth surface takes back the pixels along its edges, and its thin parts, that
continue it, at most this many working pixels away (half the working scale's object)."""
RIM_SHARE = 0.5
"""...through neighbours whose depths differ by less than this share of the edge's step."""
BEYOND_GAP = 2
"""A piece at the object's depth within this many working pixels of what is in front
touches it (the step between them leaves the pixels beside it out of both)."""
GUIDE_CORE = 0.08
"""With a fitted silhouette as GrabCut's guide: the silhouette eroded by this share of the
object's smallest width, where the first region also lies, is certainly the object."""
"""...and the band this share of that width outside the silhouette probably not (beyond
it, certainly not)."""


def edge_jump_mm(distance_mm: float, noise_mm: float = 0.0) -> float:
    """The depth step taken for an object's edge: 5 mm plus 0.4 % of the distance (the
    D435's noise grows with range), and at least three times the noise measured between
    neighbouring working pixels (a grid that averages few readings is noisier)."""
    return max(5.0 + 0.004 * distance_mm, 3.0 * noise_mm)


def neighbour_noise(depth: np.ndarray, valid: np.ndarray) -> float:
    """The depth's noise between neighbouring working pixels, robustly (edges are few)."""
    both = valid[:, 1:] & valid[:, :-1]
    diffs = np.abs(depth[:, 1:] - depth[:, :-1])[both]
    return float(1.4826 * np.median(diffs)) if diffs.size else 0.0


@dataclass(frozen=True)
class Expected:
    """What the object's size allows, in working pixels."""

    min_extent: float
    """The smallest width of any of its poses' silhouettes."""
    max_area: float
    """The largest silhouette area of any pose (the whole object could be visible)."""
    likely_width: float = 0.0
    """The likeliest pose's silhouette (the shape table's weights): its smaller side..."""
    likely_length: float = 0.0
    """...and its larger side."""
    max_length: float = math.inf
    """The longest side of any pose's silhouette: no part of the object lies farther than
    this from a click."""
    side_reach: float = math.inf
    """How far the sides of the tallest pose can show beyond its top, seen from the camera
    (its height at the click, projected): the sides are looked for no farther."""


@dataclass(frozen=True)
class Segmentation:
    region: np.ndarray
    """(h, w) bool: the visible region."""
    in_front: np.ndarray
    """(h, w) bool: pixels known to be in front of the object (outlined in front, or depth nearer)."""
    top_mm: float | None
    """Distance from the camera to the object's visible top (a low percentile of the depth over the region)."""
    depth_region_used: bool
    alike: np.ndarray | None = None
    """(h, w) bool: pixels apart from the region at the same depth as it (another visible
    piece of the object, split off by something in front; or a neighbour as high): the
    fit may cover them at no cost."""
    beyond: np.ndarray | None = None
    """(h, w) bool: with depth, the pieces of ``alike`` that touch what is in front, within
    the object's length of the clicks (the object seen again on the other side of
    something lying across it): the fit is drawn to them."""


def _disk(mask: np.ndarray, pts: list[tuple[float, float]], radius: float, value: int) -> None:
    for x, y in pts:
        cv2.circle(mask, (int(x), int(y)), max(1, int(round(radius))), value, -1)


def _component_at(mask: np.ndarray, pts: list[tuple[float, float]]) -> np.ndarray:
    """The connected pieces of ``mask`` that hold one of ``pts`` (8-connected)."""
    _, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    h, w = mask.shape
    keep = set()
    for x, y in pts:
        j, i = min(max(int(x), 0), w - 1), min(max(int(y), 0), h - 1)
        lab = labels[i, j]
        if lab == 0:
            # The click fell on an edge pixel: take the largest piece next to it.
            sub = labels[max(i - 2, 0) : i + 3, max(j - 2, 0) : j + 3].ravel()
            sub = sub[sub > 0]
            if sub.size:
                lab = int(np.bincount(sub).argmax())
        if lab:
            keep.add(int(lab))
    if not keep:
        return np.zeros_like(mask, dtype=bool)
    return np.isin(labels, list(keep))


def depth_near(depth: np.ndarray, valid: np.ndarray, pts: list[tuple[float, float]]) -> float | None:
    """The median depth around the clicks (None: no reading there)."""
    for r in (2, 4, 8):
        vals = []
        for x, y in pts:
            j, i = int(x), int(y)
            sl = (slice(max(i - r, 0), i + r + 1), slice(max(j - r, 0), j + r + 1))
            vals.append(depth[sl][valid[sl]])
        got = np.concatenate(vals) if vals else np.zeros(0)
        if got.size >= 3:
            return float(np.median(got))
    return None


def smooth_pixels(depth: np.ndarray, valid: np.ndarray, jump: float) -> np.ndarray:
    """The pixels with a reading whose depth differs from none of their 8 neighbours'
    by ``jump`` mm or more (the others lie on a depth edge)."""
    k = np.ones((3, 3), np.uint8)
    big = np.where(valid, depth, 0).astype(np.float32)
    hi = cv2.dilate(np.where(valid, depth, -1e6).astype(np.float32), k)
    lo = cv2.erode(np.where(valid, depth, 1e6).astype(np.float32), k)
    return valid & ((hi - big) < jump) & ((big - lo) < jump)


_NEIGHBOURS = ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1))


def _shifted(a: np.ndarray, dy: int, dx: int, fill: float | bool) -> np.ndarray:
    """``a`` moved so that ``out[i, j] = a[i + dy, j + dx]`` (``fill`` past the border)."""
    h, w = a.shape
    out = np.full_like(a, fill)
    out[max(-dy, 0) : h - max(dy, 0), max(-dx, 0) : w - max(dx, 0)] = a[max(dy, 0) : h + min(dy, 0),
                                                                        max(dx, 0) : w + min(dx, 0)]
    return out


def with_rim(surface: np.ndarray, depth: np.ndarray, valid: np.ndarray, jump: float, allowed: np.ndarray,
             steps: int | None = None) -> np.ndarray:
    """``surface`` with the pixels along its depth edges, and the thin parts, that continue it.

    :func:`smooth_pixels` leaves out both sides of a depth edge: a pixel next to a step
    is on an edge whatever side it lies on. But an edge lies *between* two pixels: the
    one on the object's side continues the object's surface, the one beyond continues
    what lies beyond. So the ``allowed`` pixels (those :func:`smooth_pixels` left out)
    are joined to the surface through neighbours whose depths differ by less than
    :data:`RIM_SHARE` of ``jump`` (stricter than the edge itself: the working grid's
    resampling spreads a step over about two pixels, and half a step must not pass), as
    far as they continue it (at most ``steps`` pixels): the rim all round, and parts
    of the object too thin to hold a pixel whose every neighbour continues it (a
    spoon's handle, a scissors' blade, a screwdriver's shaft, a few working pixels
    wide). Pixels with no reading next to a reading of the surface join it too (a hole
    tells nothing), but never lead on. ``steps`` defaults to :data:`RIM_STEPS`."""
    limit = RIM_SHARE * jump
    # links[k]: the pixel may join from its neighbour in direction k (a reading there, and
    # none here or one that continues it).
    links = []
    for dy, dx in _NEIGHBOURS:
        links.append(_shifted(valid, dy, dx, False) & (~valid | (np.abs(depth - _shifted(depth, dy, dx, 0.0)) < limit)))
    out = surface.copy()
    free = allowed & ~surface
    for _ in range(RIM_STEPS if steps is None else steps):
        add = np.zeros_like(out)
        for (dy, dx), link in zip(_NEIGHBOURS, links, strict=True):
            add |= _shifted(out, dy, dx, False) & link
        add &= free & ~out
        if not add.any():
            break
        out |= add
    return out


SIDE_SLOPE = 0.3
"""An object's side seen from the camera: the surface's depth changes by at least this many
mm per mm across the photo (45 degrees or steeper to the camera's view)."""


def steep(depth: np.ndarray, valid: np.ndarray, pixel_mm: float, noise_mm: float) -> np.ndarray:
    """The pixels where the measured surface slopes by :data:`SIDE_SLOPE` or more (or that
    have no reading, or a neighbour without one: depth holes gather on steep sides).

    The slope along each axis is the smaller of the differences to the two neighbours
    (a pixel of a flat surface beside a step is flat on its other side: the step is not
    its slope), the larger of the two axes', in mm per working pixel of ``pixel_mm``.
    Where the depth's noise between neighbours (``noise_mm``) could make a flat surface
    look that steep, every pixel counts as steep."""
    z = np.where(valid, depth, 0.0).astype(np.float32)
    known = cv2.erode(valid.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    sx = np.minimum(np.abs(_shifted(z, 0, 1, 0.0) - z), np.abs(z - _shifted(z, 0, -1, 0.0)))
    sy = np.minimum(np.abs(_shifted(z, 1, 0, 0.0) - z), np.abs(z - _shifted(z, -1, 0, 0.0)))
    need = max(SIDE_SLOPE * pixel_mm, 3.0 * noise_mm)
    return ~known | (np.maximum(sx, sy) >= need)


def on_table(height: np.ndarray, valid: np.ndarray, clicks: list[tuple[float, float]], distance: float,
             noise_mm: float) -> tuple[np.ndarray, bool]:
    """The pixels on the surface the objects rest on (the table's or the box floor's plane
    found in the depth image): within :func:`table_tolerance_mm` of the plane; and
    whether the clicked surface stands clearly above it (:data:`TABLE_CLEARANCE`
    tolerances), so that those pixels are surely not the object (else it is a key or a
    sheet lying on the table: depth cannot tell them apart)."""
    tol = table_tolerance_mm(distance, noise_mm)
    known = valid & np.isfinite(height)
    plane = known & (np.abs(np.where(known, height, 0.0)) < tol)
    at = depth_near(height, known, clicks)
    return plane, at is not None and at >= TABLE_CLEARANCE * tol


def table_tolerance_mm(distance_mm: float, noise_mm: float = 0.0) -> float:
    """How far from the table's plane a reading still lies on it: 3 mm plus 0.3 % of the
    distance (the sensor's noise and the plane's own error grow with range), and at least
    three times the noise between neighbouring working pixels."""
    return max(3.0 + 0.003 * distance_mm, 3.0 * noise_mm)


def visible_region(
    image: np.ndarray,
    *,
    clicks: list[tuple[float, float]],
    negatives: list[tuple[float, float]],
    in_front: np.ndarray,
    inside: np.ndarray,
    expected: Expected,
    depth: tuple[np.ndarray, np.ndarray] | None = None,
    max_height_mm: float = 0.0,
    open_depth_mm: float = 0.0,
    seed_radius: float | None = None,
    table_height: np.ndarray | None = None,
    sloped: bool = False,
    guide: tuple[np.ndarray, np.ndarray] | None = None,
    pixel_mm: float | None = None,
) -> Segmentation:
    """The visible region of the object under ``clicks`` (working coordinates).

    ``in_front``: pixels of objects already outlined in front; ``inside``: pixels in the
    photo; ``max_height_mm``: the tallest pose (pixels farther than the clicked surface
    by more than this are behind the object); ``open_depth_mm``: how deep the object's
    open top goes (a click inside a cup seen from above lands this far below its rim, so
    pixels nearer by up to this much are still the object); ``seed_radius``: without a
    depth region, the radius of the disk around the clicks GrabCut starts from as
    probably the object (default: 0.45 of the object's smallest width);
    ``table_height``: with depth, each pixel's height above the plane the objects rest on
    (mm, NaN where unknown), when that plane was found: its pixels are not the object
    (:func:`on_table`); ``sloped``: the objects rest on a surface seen obliquely, so their
    tops slope towards the camera: the object's top is taken at the click, not at the
    nearest of its surface; ``guide``: without a depth region, a first fit's silhouette
    and the first region found (working grid): GrabCut starts from the silhouette as
    probably the object instead of the disk, and its core where the first region lies as
    certainly the object (the colour models then learn all of a printed object's colours,
    not only the clicked one's); ``pixel_mm``: with depth, the width of a working pixel in
    mm at the click's distance: the object's sides are looked for only where the surface
    slopes steeply (:func:`steep`)."""
    h, w = image.shape[:2]
    front = in_front.copy()
    top: float | None = None
    region_prior: np.ndarray | None = None
    bound: np.ndarray | None = None
    behind = np.zeros((h, w), bool)
    table = np.zeros((h, w), bool)
    plane = np.zeros((h, w), bool)
    if depth is not None:
        z, valid = depth
        at = depth_near(z, valid, clicks)
        if at is not None:
            noise = neighbour_noise(z, valid)
            jump = edge_jump_mm(at, noise)
            if table_height is not None:
                plane, clear = on_table(table_height, valid, clicks, at, noise)
                if clear:
                    table = plane
            usable = ~in_front & ~table
            # The surface between depth edges; too large for the object (it runs on into
            # a neighbour as high over a small step), again with finer steps.
            for mult in (1.0, *FINER_JUMPS):
                step = max(jump * mult, 3.0 * noise)
                smooth = smooth_pixels(z, valid, step)
                surface = _component_at(smooth & usable, clicks)
                area = float(surface.sum())
                if bound is None:
                    bound = surface
                if area < expected.max_area * 0.02:
                    break
                # A finer step counts only where it splits the surface (not where it
                # merely frays its edges).
                if area <= expected.max_area * 1.3 and (mult == 1.0 or area <= FINER_SPLIT * float(bound.sum())):
                    # The sizes are judged without the rim (as :func:`smooth_pixels` finds
                    # the surface); the region has it.
                    region_prior = with_rim(surface, z, valid, step, usable & ~smooth)
                    break
            if region_prior is not None and not sloped:
                vals = z[region_prior & valid]
                top = float(np.percentile(vals, 10)) if vals.size else at
            else:
                top = at
                if bound is not None and float(bound.sum()) < expected.max_area * 0.02:
                    bound = None
            margin = edge_jump_mm(top) + 3.0
            nearer = valid & (z < top - margin - open_depth_mm) & ~plane  # the table is never in front
            if region_prior is not None and sloped:
                # On a table seen obliquely, nearer is not in front: the table comes nearer
                # towards the photo's edge, and the object's own top slopes with it.
                nearer &= ~cv2.dilate(region_prior.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
            front |= nearer
            behind = valid & (z > top + max_height_mm + margin)
    mask = np.full((h, w), cv2.GC_PR_BGD, np.uint8)
    guided = np.zeros((h, w), bool)
    if region_prior is not None:
        mask[region_prior] = cv2.GC_PR_FGD
    elif guide is not None and guide[0].any():
        sil, first = guide
        mask[sil] = cv2.GC_PR_FGD
        core = sil & ~_grown(~sil, GUIDE_CORE * expected.min_extent)
        guided = core & first
    else:
        _disk(mask, clicks, seed_radius if seed_radius is not None else 0.45 * expected.min_extent, cv2.GC_PR_FGD)
    mask[behind] = cv2.GC_BGD
    mask[front] = cv2.GC_BGD
    mask[~inside] = cv2.GC_BGD
    mask[0, :] = mask[-1, :] = mask[:, 0] = mask[:, -1] = cv2.GC_BGD
    _disk(mask, negatives, max(2.0, 0.06 * expected.min_extent), cv2.GC_BGD)
    sure = np.zeros((h, w), np.uint8)
    _disk(sure, clicks, max(1.5, 0.08 * expected.min_extent), 1)
    sure_b = sure.astype(bool) & ~front
    if region_prior is not None:
        sure_b &= region_prior | ~cv2.dilate(region_prior.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    mask[sure_b] = cv2.GC_FGD
    mask[guided & ~front & inside] = cv2.GC_FGD
    allowed = np.ones((h, w), bool)
    limit = region_prior if region_prior is not None else bound
    if limit is not None and depth is not None and top is not None:
        # Within the depth surface, or on a slope beside it that reaches down from the
        # object's top (the sides of a tall object seen off-centre). A surface too large
        # for the object still bounds it (the object and a neighbour as high, or the
        # floor when no plane was found): colour decides within.
        grown = cv2.dilate(limit.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        z, valid = depth
        r = max(2, int(round(min(0.5 * expected.min_extent, expected.side_reach + 2.0))))
        band = cv2.dilate(limit.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
        side = band.astype(bool) & valid & (z > top - open_depth_mm) & (z < top + 0.85 * max_height_mm)
        if pixel_mm is not None:
            # An object's sides, seen from the camera, slope steeply away from it: a
            # surface beside it and lower that faces the camera (a neighbour's top a few
            # mm lower, the floor) is not its side. (Nearer than its top: the rim and
            # inner walls of an open top, which may slope gently, as a bowl's.)
            lower = z > top + edge_jump_mm(top)
            side &= ~lower | steep(z, valid, pixel_mm, neighbour_noise(z, valid))
        allowed = grown | side
    if region_prior is not None and depth is not None and top is not None:
        # The slopes joined to the region are probably the object too (a cup's rim
        # around its inside, a box's side).
        joined = _component_at(side | region_prior, clicks) & side & ~front & (mask == cv2.GC_PR_BGD)
        mask[joined] = cv2.GC_PR_FGD
        if open_depth_mm > 0 and not sloped:
            # Joined and nearer than the clicked surface: the rim of the open top itself
            # (not on a table seen obliquely, where the table comes nearer too).
            mask[joined & (z < top - edge_jump_mm(top))] = cv2.GC_FGD
    out = _grabcut(image, mask, allowed)
    out &= allowed
    if region_prior is not None:
        # Depth is the strongest cue: what it found is kept even where the colour model
        # disagrees (a printed box's other colours); a leak into a neighbour at the same
        # height costs the fit little, a missing piece of the object a lot.
        out |= region_prior
    out &= ~front & inside
    # Small specks and pinholes: an opening then a closing of one pixel. The opening
    # removes lines one or two pixels wide: only from what colour added, never from what
    # depth found (the thin parts of an object are as continuous in depth as its body).
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
    opened = cv2.morphologyEx(out.astype(np.uint8), cv2.MORPH_OPEN, k).astype(bool)
    if region_prior is not None:
        opened |= out & region_prior
    cleaned = cv2.morphologyEx(opened.astype(np.uint8), cv2.MORPH_CLOSE, k)
    region = _component_at(cleaned.astype(bool) & ~front, clicks)
    if not region.any():
        region = _component_at(out, clicks)
    alike = None
    beyond = None
    if depth is not None and top is not None and region.any():
        z, valid = depth
        vals = z[region & valid]
        if vals.size:
            jump = edge_jump_mm(top)
            lo, hi = float(np.percentile(vals, 10)) - jump, float(np.percentile(vals, 90)) + jump
            similar = valid & (z >= lo) & (z <= hi) & ~region & ~front & ~table & inside
            # Pieces the object's size allows, not the floor or a shelf reaching the border.
            n, labels, stats, _ = cv2.connectedComponentsWithStats(similar.astype(np.uint8), connectivity=8)
            keep = np.zeros(n, bool)
            for piece in range(1, n):
                sx, sy, bw, bh, size = (int(v) for v in stats[piece])
                keep[piece] = size <= expected.max_area and sx > 0 and sy > 0 and sx + bw < w and sy + bh < h
            alike = keep[labels]
            beyond = _beyond(alike & ~plane, front, clicks, expected.max_length)
    elif depth is None and region.any() and front.any():
        # Colour alone: the other pieces GrabCut took for the object that touch what is
        # in front (the object seen on both sides of something lying across it).
        near_front = cv2.dilate(front.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        others = cleaned.astype(bool) & ~region & ~front & inside
        n, labels = cv2.connectedComponents(others.astype(np.uint8), connectivity=8)
        touching = np.unique(labels[near_front & others])
        alike = np.isin(labels, touching[touching > 0])
    return Segmentation(region, front, top, region_prior is not None, alike, beyond)


def _beyond(alike: np.ndarray, front: np.ndarray, clicks: list[tuple[float, float]], reach: float) -> np.ndarray | None:
    """The pieces of ``alike`` (at the region's depth, off the table's plane) that touch what
    is in front, within ``reach`` of the clicks: the object seen again beyond something
    lying across it (a spoon's handle running under a box and out on the other side)."""
    if not alike.any() or not front.any() or not math.isfinite(reach):
        return None
    _, labels = cv2.connectedComponents(alike.astype(np.uint8), connectivity=8)
    touching = np.unique(labels[_grown(front, BEYOND_GAP) & alike])
    pieces = np.isin(labels, touching[touching > 0])
    h, w = alike.shape
    ys, xs = np.mgrid[0:h, 0:w] + 0.5
    near = np.zeros((h, w), bool)
    for x, y in clicks:
        near |= (xs - x) ** 2 + (ys - y) ** 2 <= reach ** 2
    pieces &= near
    return pieces if pieces.any() else None


def _grown(mask: np.ndarray, radius: float) -> np.ndarray:
    """``mask`` dilated by a disk of ``radius`` pixels (at least one)."""
    r = max(1, int(round(radius)))
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    return cv2.dilate(mask.astype(np.uint8), disk).astype(bool)


def _grabcut(image: np.ndarray, mask: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """GrabCut from ``mask`` (its labels as :func:`cv2.grabCut` takes them), on the part of
    the window the region may take (and a margin), for speed; the object's pixels."""
    h, w = mask.shape
    fg = (mask == cv2.GC_FGD) | (mask == cv2.GC_PR_FGD)
    bg = (mask == cv2.GC_BGD) | (mask == cv2.GC_PR_BGD)
    if fg.sum() < 4 or bg.sum() < 4:
        return fg
    ys, xs = np.nonzero(allowed)
    y0, y1 = max(int(ys.min()) - 6, 0), min(int(ys.max()) + 7, h)
    x0, x1 = max(int(xs.min()) - 6, 0), min(int(xs.max()) + 7, w)
    sub = np.ascontiguousarray(mask[y0:y1, x0:x1])
    sub[~allowed[y0:y1, x0:x1] & (sub == cv2.GC_PR_BGD)] = cv2.GC_BGD
    sub_fg = (sub == cv2.GC_FGD) | (sub == cv2.GC_PR_FGD)
    sub_bg = (sub == cv2.GC_BGD) | (sub == cv2.GC_PR_BGD)
    if sub_fg.sum() < 4 or sub_bg.sum() < 4:
        return fg
    bgd = np.zeros((1, 65), np.float64)
    fgd = np.zeros((1, 65), np.float64)
    # GrabCut's colour models start from k-means on OpenCV's global random generator:
    # seeded, the same input gives the same region whatever ran before.
    cv2.setRNGSeed(GRABCUT_SEED)
    cv2.grabCut(np.ascontiguousarray(image[y0:y1, x0:x1]), sub, (0, 0, 1, 1), bgd, fgd, GRABCUT_ITERATIONS,
                cv2.GC_INIT_WITH_MASK)
    out = np.zeros((h, w), bool)
    out[y0:y1, x0:x1] = (sub == cv2.GC_FGD) | (sub == cv2.GC_PR_FGD)
    return out
