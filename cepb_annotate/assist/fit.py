"""Fit an object's silhouettes (every stable pose) to its visible region.

Each candidate is a :class:`~cepb_annotate.assist.camera.Placement`: a pose, a turn, a
distance to the object's base (its scale) and, when refined, a foreshortening. Its
silhouette is rasterised on the working grid and scored against a weight map at every
position at once (:func:`cv2.matchTemplate`, a correlation):

* +1 on the visible region: the silhouette should cover it;
* -1 on every other pixel the photo shows (the floor, objects behind): the object is
  not there, or it would be seen; 0 on the one-pixel ring around the region (its traced
  edge is uncertain by that much) and on pixels apart from the region at its depth
  (another visible piece of the object, split off by what lies across it);
* +0.5 on those of them that touch what is in front, within the object's length of the
  click (with depth: the object seen again beyond something lying across it, a spoon's
  handle out on the other side of a box), so that the fit reaches them when the
  silhouette can; covered, they count as region in the agreement;
* -0.05 under what is in front of it (objects outlined in front, depth nearer the
  camera): the silhouette may extend there, hidden, at a small price so that of two
  explanations the one hiding less is taken;
* 0 outside the photo;
* a large reward at each click and a large penalty at each negative click, so the
  silhouette holds the clicks and leaves out the negatives.

Optionally (without a depth region) the fit is also scored by **edges**: the visible part
of the silhouette's contour should lie on the photo's edges, running the same way. The
photo's edges are an orientation field (:func:`edge_field`: the structure tensor of the
colour gradient in double-angle form, so that a dark-to-light edge and a light-to-dark
one agree), the silhouette's contour the same form of its own gradient; their
correlation is the contour's length on edges of its direction, less the length across
edges at right angles. It does not depend on the object having one colour, which the
region does (GrabCut takes the clicked colour of a printed object). Both are channels of
one correlation, so the search costs about as many calls as without.

The search runs coarse (half the working scale, every pose, turns of 10 degrees over
the pose's symmetry, the scales allowed) and then refines the best few candidates on
the working grid (turns down to 1 degree, the distance by 2 % when no depth measured it, a foreshortening of 0.85
along either axis of the object for one resting tilted), with the position to a
tenth of a working pixel by a parabola through the correlation's peak.
"""

from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass, replace

import cv2
import numpy as np
import shapely
import shapely.affinity

from cepb_annotate.assist.camera import Intrinsics, Placement, part_pixels
from cepb_annotate.assist.window import Window, fill_work
from cepb_annotate.assist.workers import shared_map
from cepb_annotate.core.shape_table import Pose

HIDDEN_WEIGHT = -0.05
ALIKE_WEIGHT = 0.0
BEYOND_WEIGHT = 0.5
"""The pieces at the object's depth seen beyond what is in front (the segmentation's
``beyond``): probably the object, less surely than the region around the click."""
CLICK_WEIGHT = 1e5
COARSE_TURN = math.radians(10.0)
KEEP = 4
"""Candidates refined after the coarse search (the best of each pose first)."""
SQUASHES = ((0.85, 1.0), (1.0, 0.85))
SQUASH_GAIN = 0.03
"""A foreshortening is kept only when it raises the score by this share of the region's area."""
EDGE_TOLERANCE = 1.0
"""The photo's edges are smoothed over this many working pixels (sigma): how far off an
edge a contour still counts as on it."""


@dataclass(frozen=True)
class Fit:
    placement: Placement
    score: float
    """The correlation (clicks' rewards removed), working pixels."""
    agreement: float
    """IoU of the silhouette's visible part (outside what is in front) with the visible
    region near it (within a tenth of the silhouette's size)."""
    visible_share: float
    """The silhouette's area outside what is in front, over its whole area."""
    edge_support: float = 0.0
    """With edges scored: the share of the silhouette's visible contour on the photo's
    edges of its direction (their strength times the cosine of twice the angle between
    them, averaged along the contour); 0 without."""


def weights(region: np.ndarray, in_front: np.ndarray, inside: np.ndarray, alike: np.ndarray | None = None,
            outside: float = -1.0, beyond: np.ndarray | None = None) -> np.ndarray:
    w = np.full(region.shape, outside, np.float32)
    if alike is not None:
        w[alike] = ALIKE_WEIGHT
    if beyond is not None:
        w[beyond] = BEYOND_WEIGHT
    w[in_front] = HIDDEN_WEIGHT
    # The region's traced edge is uncertain by a pixel: the ring just outside it is free.
    ring = cv2.dilate(region.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    w[ring] = 0.0
    w[region] = 1.0
    w[~inside] = 0.0
    return w


EDGE_OVER_MEDIAN = 2.0
"""An edge counts half when its strength is this many times the window's median."""


def edge_field(image: np.ndarray, hidden: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """The photo's edges on the working grid as an orientation field (h, w, 2 float32):
    (cos 2φ, sin 2φ) times the edge's strength in [0, 1), φ the direction of the colour
    gradient. Strength is the coherent gradient (the structure tensor's eigenvalues'
    difference, square-rooted) s as s^2 / (s^2 + r^2), r :data:`EDGE_OVER_MEDIAN` times the
    window's median, so that it does not depend on the light's level nor count the
    texture and noise of the floor much; zero under ``hidden`` (what is in front: the contour
    there is not seen; its own boundary, one pixel in, is kept) and outside the photo."""
    img = image.astype(np.float32) / 255.0
    jxx = np.zeros(img.shape[:2], np.float32)
    jyy = np.zeros_like(jxx)
    jxy = np.zeros_like(jxx)
    for c in range(img.shape[2]):
        gx = cv2.Sobel(img[..., c], cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
        gy = cv2.Sobel(img[..., c], cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
        jxx += gx * gx
        jyy += gy * gy
        jxy += gx * gy
    tensor = cv2.GaussianBlur(np.dstack((jxx - jyy, 2 * jxy)), (0, 0), EDGE_TOLERANCE)
    length = np.sqrt(tensor[..., 0] ** 2 + tensor[..., 1] ** 2)
    strength = np.sqrt(length)
    shown = inside & ~hidden if not hidden.any() else inside & ~cv2.erode(
        hidden.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    ref = EDGE_OVER_MEDIAN * float(np.median(strength[inside])) if inside.any() else 0.0
    # s^2 / (s^2 + ref^2): the window's typical texture and noise (about its median) count
    # a fifth, an edge several times as strong nearly fully.
    gain = np.where(shown, length / ((length + ref ** 2 + 1e-12) * (length + 1e-12)), 0.0)
    return (tensor * gain[..., None]).astype(np.float32)


def contour_field(mask: np.ndarray) -> np.ndarray:
    """A silhouette's contour in the form of :func:`edge_field` (h, w, 2 float32): its
    gradient's length (about one per pixel of contour) times (cos 2θ, sin 2θ)."""
    out = np.empty((*mask.shape[:2], 2), np.float32)
    _contour_into(mask, out)
    return out


def _contour_into(mask: np.ndarray, out: np.ndarray) -> None:
    """:func:`contour_field` of ``mask`` (float32) written into ``out[..., 0:2]``."""
    gx = cv2.Sobel(mask, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
    gy = cv2.Sobel(mask, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
    xx, yy = gx * gx, gy * gy
    g = np.sqrt(xx + yy) + 1e-12
    np.divide(xx - yy, g, out=out[..., 0])
    np.divide(2 * gx * gy, g, out=out[..., 1])


@functools.lru_cache(maxsize=256)
def symmetry(pose: Pose) -> float:
    """The smallest turn (radians) that maps the pose's top view onto itself (2 pi: none)."""
    geom = pose.top_view
    c = geom.centroid
    for period in (math.radians(18), math.pi / 2, math.pi):
        turned = shapely.affinity.rotate(geom, period, origin=c, use_radians=True)
        inter = geom.intersection(turned).area
        if inter / max(geom.union(turned).area, 1e-9) > 0.985:
            return period
    return 2 * math.pi


def _template(camera: Intrinsics, win: Window, placement: Placement) -> tuple[np.ndarray, tuple[int, int]]:
    """The silhouette on the working grid, cropped: (float32 template, its top-left in window coordinates)."""
    polys = [win.to_work(p) for p in part_pixels(camera, placement)]
    hulls = [cv2.convexHull(p.astype(np.float32)).reshape(-1, 2).astype(float) for p in polys]
    allp = np.concatenate(hulls)
    ox, oy = int(math.floor(allp[:, 0].min())) - 1, int(math.floor(allp[:, 1].min())) - 1
    tw = int(math.ceil(allp[:, 0].max())) - ox + 2
    th = int(math.ceil(allp[:, 1].max())) - oy + 2
    img = np.zeros((max(th, 2), max(tw, 2)), np.uint8)
    fill_work(img, [h - (ox, oy) for h in hulls])
    if placement.pose.holes:
        # Rare (a tape roll lying flat): rasterise the exact silhouette with its hole.
        from cepb_annotate.assist.camera import silhouette

        geom = silhouette(camera, placement)
        img[:] = 0
        for poly in shapely.get_parts(geom):
            if poly.geom_type != "Polygon":
                continue
            fill_work(img, [win.to_work(np.asarray(poly.exterior.coords)) - (ox, oy)])
            for ring in poly.interiors:
                fill_work(img, [win.to_work(np.asarray(ring.coords)) - (ox, oy)], 0)
    return img.astype(np.float32), (ox, oy)


def _cut(wmap: np.ndarray, x0: int, y0: int, width: int, height: int) -> np.ndarray:
    """``wmap``'s rectangle from (x0, y0), ``width`` x ``height``, zero where it reaches past the map."""
    if x0 >= 0 and y0 >= 0 and x0 + width <= wmap.shape[1] and y0 + height <= wmap.shape[0]:
        return wmap[y0 : y0 + height, x0 : x0 + width]  # within the map: a view, nothing copied
    sub = np.zeros((height, width, *wmap.shape[2:]), np.float32)
    sx0, sy0 = max(x0, 0), max(y0, 0)
    sx1, sy1 = min(x0 + width, wmap.shape[1]), min(y0 + height, wmap.shape[0])
    if sx1 > sx0 and sy1 > sy0:
        sub[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = wmap[sy0:sy1, sx0:sx1]
    return sub


@functools.lru_cache(maxsize=2048)
def _templates(camera: Intrinsics, win: Window, placement: Placement, edged: bool) -> tuple[np.ndarray, tuple[int, int]]:
    """:func:`_template`, with the contour's channels when ``edged``; kept, as the fits
    of one proposal (the first, the guided ones) try the same placements (read only)."""
    tpl, origin = _template(camera, win, placement)
    if edged:
        both = np.empty((*tpl.shape, 3), np.float32)
        both[..., 0] = tpl
        _contour_into(tpl, both[..., 1:])
        tpl = both
    tpl.flags.writeable = False
    return tpl, origin


def _peak(r: np.ndarray) -> tuple[float, float, float]:
    """(x, y, value) of the correlation's maximum, to a sub-pixel by parabolas."""
    _, val, _, (x, y) = cv2.minMaxLoc(r)
    fx, fy = float(x), float(y)
    if 0 < x < r.shape[1] - 1:
        a, b, c = r[y, x - 1], r[y, x], r[y, x + 1]
        d = a - 2 * b + c
        if d < 0:
            fx += float(min(max(0.5 * (a - c) / d, -0.5), 0.5))
    if 0 < y < r.shape[0] - 1:
        a, b, c = r[y - 1, x], r[y, x], r[y + 1, x]
        d = a - 2 * b + c
        if d < 0:
            fy += float(min(max(0.5 * (a - c) / d, -0.5), 0.5))
    return fx, fy, float(val)


def coarse_window(win: Window) -> Window:
    """The coarse search's grid: half the working scale (the working grid padded to even sides)."""
    hh, ww = (win.height + 1) // 2 * 2, (win.width + 1) // 2 * 2
    return replace(win, width=ww // 2, height=hh // 2, scale=win.scale / 2)


def prepare_coarse(camera: Intrinsics, win: Window, placements: list[Placement], edged: bool,
                   stop: threading.Event) -> None:
    """Make the coarse search's templates of ``placements`` ahead, in turn, until ``stop``
    is set (they are kept: :func:`_templates`). The proposal runs it on the worker
    thread while the first segmentation runs, before the placements the search will try
    are known (those are among these)."""
    coarse = coarse_window(win)
    for p in placements:
        if stop.is_set():
            return
        _templates(camera, coarse, p, edged)


class Search:
    """The fit of one object to one visible region (working grid ``win``)."""

    def __init__(self, camera: Intrinsics, win: Window, region: np.ndarray, in_front: np.ndarray,
                 clicks: list[tuple[float, float]], negatives: list[tuple[float, float]],
                 alike: np.ndarray | None = None, outside: float = -1.0, edges: np.ndarray | None = None,
                 edge_weight: float = 0.0, beyond: np.ndarray | None = None):
        self.camera, self.win = camera, win
        self.region, self.in_front, self.alike, self.beyond = region, in_front, alike, beyond
        self.inside = win.inside
        w = weights(region, in_front, win.inside, alike, outside, beyond)
        self.bonus = CLICK_WEIGHT * len(clicks)
        self.anchor = clicks[0] if clicks else None
        """The first click (working grid): every silhouette worth scoring covers it."""
        for x, y in clicks:
            w[min(max(int(y), 0), w.shape[0] - 1), min(max(int(x), 0), w.shape[1] - 1)] += CLICK_WEIGHT
        for x, y in negatives:
            if 0 <= int(x) < w.shape[1] and 0 <= int(y) < w.shape[0]:
                w[int(y), int(x)] -= CLICK_WEIGHT
        # With edges, the map has three channels (the region's weights, then the photo's
        # edge field times its weight) and so do the templates (the silhouette, its contour).
        self.edged = edges is not None and edge_weight > 0
        self.edge_weight = edge_weight
        if self.edged:
            assert edges is not None
            w = np.dstack((w, edge_weight * edges)).astype(np.float32)
        self.w = w
        # The coarse grid: half the working scale (weights averaged over 2 x 2 pixels;
        # the clicks' rewards survive as a quarter, still far above any area). A contour
        # there is half as long, an area a quarter: the edges count half as much, to keep
        # the two terms' balance.
        self.win_coarse = coarse_window(win)
        hh, ww = 2 * self.win_coarse.height, 2 * self.win_coarse.width
        padded = np.zeros((hh, ww, *w.shape[2:]), np.float32)
        padded[: w.shape[0], : w.shape[1]] = w
        coarse = np.asarray(cv2.resize(padded, (ww // 2, hh // 2), interpolation=cv2.INTER_AREA), np.float32)
        if self.edged:
            coarse[..., 1:] *= 0.5
        self.w_coarse = coarse
        self.region_area = float(region.sum())

    def _template(self, win: Window, placement: Placement) -> tuple[np.ndarray, tuple[int, int]]:
        return _templates(self.camera, win, placement, self.edged)

    def _best_shift(self, wmap: np.ndarray, win: Window, placement: Placement,
                    near: tuple[float, float] | None = None, reach: int = 0) -> tuple[Placement, float]:
        """The best position for this placement's shape, and its score (clicks' rewards
        kept): within ``reach`` of ``near`` (a shift, grid pixels), else anywhere its
        silhouette covers the first click (none elsewhere can hold the click's reward)."""
        tpl, (ox, oy) = self._template(win, placement)
        th, tw = tpl.shape[:2]
        if near is None and self.anchor is not None:
            k = win.scale / self.win.scale
            ax, ay = int(self.anchor[0] * k), int(self.anchor[1] * k)
            x0, y0 = ax - tw + 1, ay - th + 1
            sub = _cut(wmap, x0, y0, 2 * tw - 1, 2 * th - 1)
        elif near is None:
            x0, y0, sub = 0, 0, wmap
        else:
            x0 = int(round(ox + near[0])) - reach
            y0 = int(round(oy + near[1])) - reach
            sub = _cut(wmap, x0, y0, tw + 2 * reach, th + 2 * reach)
        if sub.shape[0] < th or sub.shape[1] < tw:
            return placement, -math.inf
        r = cv2.matchTemplate(sub, tpl, cv2.TM_CCORR)
        px, py, val = _peak(r)
        dx, dy = (x0 + px - ox) / win.scale, (y0 + py - oy) / win.scale
        cx, cy = placement.centre
        return replace(placement, centre=(cx + dx, cy + dy)), val

    def coarse(self, candidates: list[Placement]) -> list[tuple[float, Placement]]:
        """Every candidate at its best position on the coarse grid, best first."""
        # On both cores (:mod:`~cepb_annotate.assist.workers`), in the candidates' order.
        shifted = shared_map(lambda p: self._best_shift(self.w_coarse, self.win_coarse, p), candidates)
        out = [(val, moved) for moved, val in shifted if math.isfinite(val)]
        out.sort(key=lambda t: -t[0])
        return out

    def score(self, placement: Placement, reach: int = 3) -> tuple[Placement, float]:
        """The placement moved to its best position nearby on the working grid, and its score."""
        return self._best_shift(self.w, self.win, placement, near=(0.0, 0.0), reach=reach)

    def refine(self, placement: Placement, turn_step: float, *, rescale: bool = True) -> tuple[Placement, float]:
        best, val = self.score(placement, reach=4)
        for step in (turn_step / 2, math.radians(2.0), math.radians(1.0)):
            for sign in (-1, 1):
                improved = True
                while improved:
                    improved = False
                    cand, v = self.score(replace(best, angle=best.angle + sign * step))
                    if v > val:
                        best, val, improved = cand, v, True
        for factor in (1.02, 0.98, 1.01, 0.99) if rescale else ():
            cand, v = self.score(replace(best, base_mm=best.base_mm * factor))
            if v > val:
                best, val = cand, v
        plain = val
        for squash in SQUASHES:
            cand, v = self.score(replace(best, squash=squash))
            if v > val and v - plain > SQUASH_GAIN * max(self.region_area, 1.0):
                best, val = cand, v
        return best, val

    def alternatives(self, placement: Placement, share: float, count: int) -> list[Placement]:
        """Other positions of ``placement``'s silhouette that score within ``share`` of the
        region's area of it (distinct peaks of the correlation, a fifth of the silhouette's
        size apart), best first: where a region that is a piece of its object leaves the
        rest of the object equally well on either side."""
        if count <= 0:
            return []
        tpl, (ox, oy) = self._template(self.win, placement)
        th, tw = tpl.shape[:2]
        if self.w.shape[0] < th or self.w.shape[1] < tw:
            return []
        r = cv2.matchTemplate(self.w, tpl, cv2.TM_CCORR)
        _, own = self.score(placement, reach=1)
        floor = own - share * max(self.region_area, 1.0)
        gap = max(2, int(round(0.2 * max(th, tw))))
        peaks = (r >= cv2.dilate(r, np.ones((3, 3), np.uint8))) & (r >= floor)
        ys, xs = np.nonzero(peaks)
        order = np.argsort(-r[ys, xs])
        taken: list[tuple[int, int]] = [(ox, oy)]
        out: list[Placement] = []
        for k in order:
            x, y = int(xs[k]), int(ys[k])
            if any(abs(x - a) < gap and abs(y - b) < gap for a, b in taken):
                continue
            taken.append((x, y))
            cx, cy = placement.centre
            moved = replace(placement, centre=(cx + (x - ox) / self.win.scale, cy + (y - oy) / self.win.scale))
            out.append(self.score(moved, reach=1)[0])
            if len(out) >= count:
                break
        return out

    def evaluate(self, placement: Placement, score: float) -> Fit:
        mask, (th, tw), total = _raster(self.camera, self.win, placement)
        shown = mask & ~self.in_front & self.inside
        # The region near the silhouette only: a piece of a neighbour the region took in
        # far from it says nothing about this fit.
        r = max(2, int(round(0.1 * max(th, tw))))
        near = np.zeros(mask.shape, bool)
        rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
        if rows.size:
            # Dilated within the silhouette's box grown by r only: nothing farther is near.
            y0, y1 = max(int(rows[0]) - r, 0), min(int(rows[-1]) + r + 1, mask.shape[0])
            x0, x1 = max(int(cols[0]) - r, 0), min(int(cols[-1]) + r + 1, mask.shape[1])
            near[y0:y1, x0:x1] = cv2.dilate(mask[y0:y1, x0:x1].astype(np.uint8), cv2.getStructuringElement(
                cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))).astype(bool)
        region = self.region & near
        if self.beyond is not None:
            region = region | (self.beyond & shown)  # the pieces beyond what is in front it covers
        if self.alike is not None:
            shown &= ~self.alike | region  # covering a piece at the object's depth is no disagreement
        union = float((shown | region).sum())
        agreement = float((shown & region).sum()) / union if union else 0.0
        support = 0.0
        if self.edged:
            contour = contour_field(mask.astype(np.float32))
            seen = ~self.in_front & self.inside
            length = float(np.hypot(contour[..., 0], contour[..., 1])[seen].sum())
            on = float((contour * self.w[..., 1:])[seen].sum()) / self.edge_weight
            support = on / length if length > 0 else 0.0
        return Fit(placement, score - self.bonus, agreement, float(shown.sum()) / total if total else 0.0, support)


def silhouette_mask(camera: Intrinsics, win: Window, placement: Placement) -> np.ndarray:
    """The placement's silhouette on the working grid (h, w bool)."""
    return _raster(camera, win, placement)[0]


def _raster(camera: Intrinsics, win: Window, placement: Placement) -> tuple[np.ndarray, tuple[int, int], float]:
    """The silhouette on the working grid, its bounding size and its whole area (also outside the grid)."""
    tpl, (ox, oy) = _template(camera, win, placement)
    mask = np.zeros((win.height, win.width), bool)
    th, tw = tpl.shape[:2]
    x0, y0 = max(ox, 0), max(oy, 0)
    x1, y1 = min(ox + tw, mask.shape[1]), min(oy + th, mask.shape[0])
    if x1 > x0 and y1 > y0:
        mask[y0:y1, x0:x1] = tpl[y0 - oy : y1 - oy, x0 - ox : x1 - ox] > 0
    return mask, (th, tw), float(tpl.sum())


def turns(pose: Pose) -> list[float]:
    period = symmetry(pose)
    n = max(1, int(round(period / COARSE_TURN)))
    return [k * period / n for k in range(n)]
