"""The visible region of the clicked object, on the working grid, without model weights.

Two cues, the depth image first when there is one:

* **Depth.** The D435 measures the pile's surface. Where it jumps by more than
  :func:`edge_jump_mm` between neighbouring working pixels there is an object's edge
  (or no reading, which the sensor gives at steep edges). The connected surface under
  the clicks, between such edges, is the object's visible region as depth sees it; it
  is trusted when its size fits the object (a flat bag on the floor has too small an
  edge to stop it, and then it is not). Pixels nearer the camera than the object's top
  are in front of it.
* **Colour.** :func:`cv2.grabCut` (colour models of object and surroundings, a graph cut
  along colour edges), seeded with the clicks (certain object), the negative clicks, the
  pixels of objects in front, of depth in front or far behind (certain background), and
  the depth region or, without depth, a disk of the object's expected size (probably
  object). With a trusted depth region the result is kept within it.

The region is the connected piece of the result that holds the (first) click. Without
depth, the result's other pieces that touch what is in front are taken as the object's
too (seen on both sides of something lying across it): the fit may cover them freely.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

GRABCUT_ITERATIONS = 3
GRABCUT_SEED = 12345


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


def depth_surface(depth: np.ndarray, valid: np.ndarray, pts: list[tuple[float, float]], distance: float) -> np.ndarray:
    """The connected surface under the clicks between depth edges (and missing readings)."""
    k = np.ones((3, 3), np.uint8)
    big = np.where(valid, depth, 0).astype(np.float32)
    hi = cv2.dilate(np.where(valid, depth, -1e6).astype(np.float32), k)
    lo = cv2.erode(np.where(valid, depth, 1e6).astype(np.float32), k)
    jump = edge_jump_mm(distance, neighbour_noise(depth, valid))
    smooth = valid & ((hi - big) < jump) & ((big - lo) < jump)
    return _component_at(smooth, pts)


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
) -> Segmentation:
    """The visible region of the object under ``clicks`` (working coordinates).

    ``in_front``: pixels of objects already outlined in front; ``inside``: pixels in the
    photo; ``max_height_mm``: the tallest pose (pixels farther than the clicked surface
    by more than this are behind the object); ``open_depth_mm``: how deep the object's
    open top goes (a click inside a cup seen from above lands this far below its rim, so
    pixels nearer by up to this much are still the object); ``seed_radius``: without a
    depth region, the radius of the disk around the clicks GrabCut starts from as
    probably the object (default: 0.45 of the object's smallest width)."""
    h, w = image.shape[:2]
    front = in_front.copy()
    top: float | None = None
    region_prior: np.ndarray | None = None
    behind = np.zeros((h, w), bool)
    if depth is not None:
        z, valid = depth
        at = depth_near(z, valid, clicks)
        if at is not None:
            surface = depth_surface(z, valid, clicks, at) & ~in_front
            area = float(surface.sum())
            if expected.max_area * 0.02 <= area <= expected.max_area * 1.3:
                region_prior = surface
                vals = z[surface & valid]
                top = float(np.percentile(vals, 10)) if vals.size else at
            else:
                top = at
            margin = edge_jump_mm(top) + 3.0
            front |= valid & (z < top - margin - open_depth_mm)
            behind = valid & (z > top + max_height_mm + margin)
    mask = np.full((h, w), cv2.GC_PR_BGD, np.uint8)
    if region_prior is not None:
        mask[region_prior] = cv2.GC_PR_FGD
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
    fg = (mask == cv2.GC_FGD) | (mask == cv2.GC_PR_FGD)
    bg = (mask == cv2.GC_BGD) | (mask == cv2.GC_PR_BGD)
    allowed = np.ones((h, w), bool)
    if region_prior is not None and depth is not None and top is not None:
        # Within the depth region, or on a slope beside it that reaches down from the
        # object's top (the sides of a tall object seen off-centre).
        grown = cv2.dilate(region_prior.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        z, valid = depth
        r = max(2, int(round(0.5 * expected.min_extent)))
        band = cv2.dilate(region_prior.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
        side = band.astype(bool) & valid & (z > top - open_depth_mm) & (z < top + 0.85 * max_height_mm)
        allowed = grown | side
        # The slopes joined to the region are probably the object too (a cup's rim
        # around its inside, a box's side).
        joined = _component_at(side | region_prior, clicks) & side & ~front & (mask == cv2.GC_PR_BGD)
        mask[joined] = cv2.GC_PR_FGD
        if open_depth_mm > 0:
            # Joined and nearer than the clicked surface: the rim of the open top itself.
            mask[joined & (z < top - edge_jump_mm(top))] = cv2.GC_FGD
        fg |= joined
        bg &= ~joined
    out = fg
    if fg.sum() >= 4 and bg.sum() >= 4:
        # GrabCut on the part of the window the region may take (and a margin), for speed.
        ys, xs = np.nonzero(allowed)
        y0, y1 = max(int(ys.min()) - 6, 0), min(int(ys.max()) + 7, h)
        x0, x1 = max(int(xs.min()) - 6, 0), min(int(xs.max()) + 7, w)
        sub = np.ascontiguousarray(mask[y0:y1, x0:x1])
        sub[~allowed[y0:y1, x0:x1] & (sub == cv2.GC_PR_BGD)] = cv2.GC_BGD
        sub_fg = (sub == cv2.GC_FGD) | (sub == cv2.GC_PR_FGD)
        sub_bg = (sub == cv2.GC_BGD) | (sub == cv2.GC_PR_BGD)
        if sub_fg.sum() >= 4 and sub_bg.sum() >= 4:
            bgd = np.zeros((1, 65), np.float64)
            fgd = np.zeros((1, 65), np.float64)
            # GrabCut's colour models start from k-means on OpenCV's global random
            # generator: seeded, the same input gives the same region whatever ran before.
            cv2.setRNGSeed(GRABCUT_SEED)
            cv2.grabCut(np.ascontiguousarray(image[y0:y1, x0:x1]), sub, (0, 0, 1, 1), bgd, fgd, GRABCUT_ITERATIONS,
                        cv2.GC_INIT_WITH_MASK)
            out = np.zeros((h, w), bool)
            out[y0:y1, x0:x1] = (sub == cv2.GC_FGD) | (sub == cv2.GC_PR_FGD)
    out &= allowed
    if region_prior is not None:
        # Depth is the strongest cue: what it found is kept even where the colour model
        # disagrees (a printed box's other colours); a leak into a neighbour at the same
        # height costs the fit little, a missing piece of the object a lot.
        out |= region_prior
    out &= ~front & inside
    # Small specks and pinholes: an opening then a closing of one pixel.
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
    cleaned = cv2.morphologyEx(cv2.morphologyEx(out.astype(np.uint8), cv2.MORPH_OPEN, k), cv2.MORPH_CLOSE, k)
    region = _component_at(cleaned.astype(bool) & ~front, clicks)
    if not region.any():
        region = _component_at(out, clicks)
    alike = None
    if depth is not None and top is not None and region.any():
        z, valid = depth
        vals = z[region & valid]
        if vals.size:
            jump = edge_jump_mm(top)
            lo, hi = float(np.percentile(vals, 10)) - jump, float(np.percentile(vals, 90)) + jump
            similar = valid & (z >= lo) & (z <= hi) & ~region & ~front & inside
            # Pieces the object's size allows, not the floor or a shelf reaching the border.
            n, labels, stats, _ = cv2.connectedComponentsWithStats(similar.astype(np.uint8), connectivity=8)
            keep = np.zeros(n, bool)
            for piece in range(1, n):
                sx, sy, bw, bh, size = (int(v) for v in stats[piece])
                keep[piece] = size <= expected.max_area and sx > 0 and sy > 0 and sx + bw < w and sy + bh < h
            alike = keep[labels]
    elif depth is None and region.any() and front.any():
        # Colour alone: the other pieces GrabCut took for the object that touch what is
        # in front (the object seen on both sides of something lying across it).
        near_front = cv2.dilate(front.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
        others = cleaned.astype(bool) & ~region & ~front & inside
        n, labels = cv2.connectedComponents(others.astype(np.uint8), connectivity=8)
        touching = np.unique(labels[near_front & others])
        alike = np.isin(labels, touching[touching > 0])
    return Segmentation(region, front, top, region_prior is not None, alike)
