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
* -0.05 under what is in front of it (objects outlined in front, depth nearer the
  camera): the silhouette may extend there, hidden, at a small price so that of two
  explanations the one hiding less is taken;
* 0 outside the photo;
* a large reward at each click and a large penalty at each negative click, so the
  silhouette holds the clicks and leaves out the negatives.

The search runs coarse (half the working scale, every pose, turns of 10 degrees over
the pose's symmetry, the scales allowed) and then refines the best few candidates on
the working grid (turns down to 1 degree, the distance by 2 % when no depth measured it, a foreshortening of 0.85
along either axis of the object for one resting tilted), with the position to a
tenth of a working pixel by a parabola through the correlation's peak.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import cv2
import numpy as np
import shapely
import shapely.affinity

from cepb_annotate.assist.camera import Intrinsics, Placement, part_pixels
from cepb_annotate.assist.window import Window, fill_work
from cepb_annotate.core.shape_table import Pose

HIDDEN_WEIGHT = -0.05
ALIKE_WEIGHT = 0.0
CLICK_WEIGHT = 1e5
COARSE_TURN = math.radians(10.0)
KEEP = 4
"""Candidates refined after the coarse search (the best of each pose first)."""
SQUASHES = ((0.85, 1.0), (1.0, 0.85))
SQUASH_GAIN = 0.03
"""A foreshortening is kept only when it raises the score by this share of the region's area."""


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


def weights(region: np.ndarray, in_front: np.ndarray, inside: np.ndarray, alike: np.ndarray | None = None,
            outside: float = -1.0) -> np.ndarray:
    w = np.full(region.shape, outside, np.float32)
    if alike is not None:
        w[alike] = ALIKE_WEIGHT
    w[in_front] = HIDDEN_WEIGHT
    # The region's traced edge is uncertain by a pixel: the ring just outside it is free.
    ring = cv2.dilate(region.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    w[ring] = 0.0
    w[region] = 1.0
    w[~inside] = 0.0
    return w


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


def _peak(r: np.ndarray) -> tuple[float, float, float]:
    """(x, y, value) of the correlation's maximum, to a sub-pixel by parabolas."""
    _, val, _, (x, y) = cv2.minMaxLoc(r)
    fx, fy = float(x), float(y)
    if 0 < x < r.shape[1] - 1:
        a, b, c = r[y, x - 1], r[y, x], r[y, x + 1]
        d = a - 2 * b + c
        if d < 0:
            fx += float(np.clip(0.5 * (a - c) / d, -0.5, 0.5))
    if 0 < y < r.shape[0] - 1:
        a, b, c = r[y - 1, x], r[y, x], r[y + 1, x]
        d = a - 2 * b + c
        if d < 0:
            fy += float(np.clip(0.5 * (a - c) / d, -0.5, 0.5))
    return fx, fy, float(val)


class Search:
    """The fit of one object to one visible region (working grid ``win``)."""

    def __init__(self, camera: Intrinsics, win: Window, region: np.ndarray, in_front: np.ndarray,
                 clicks: list[tuple[float, float]], negatives: list[tuple[float, float]],
                 alike: np.ndarray | None = None, outside: float = -1.0):
        self.camera, self.win = camera, win
        self.region, self.in_front, self.alike = region, in_front, alike
        self.inside = win.inside
        w = weights(region, in_front, win.inside, alike, outside)
        self.bonus = CLICK_WEIGHT * len(clicks)
        for x, y in clicks:
            w[min(max(int(y), 0), w.shape[0] - 1), min(max(int(x), 0), w.shape[1] - 1)] += CLICK_WEIGHT
        for x, y in negatives:
            if 0 <= int(x) < w.shape[1] and 0 <= int(y) < w.shape[0]:
                w[int(y), int(x)] -= CLICK_WEIGHT
        self.w = w
        # The coarse grid: half the working scale (weights averaged over 2 x 2 pixels;
        # the clicks' rewards survive as a quarter, still far above any area).
        hh, ww = (w.shape[0] + 1) // 2 * 2, (w.shape[1] + 1) // 2 * 2
        padded = np.zeros((hh, ww), np.float32)
        padded[: w.shape[0], : w.shape[1]] = w
        self.w_coarse = cv2.resize(padded, (ww // 2, hh // 2), interpolation=cv2.INTER_AREA)
        self.win_coarse = replace(win, width=ww // 2, height=hh // 2, scale=win.scale / 2)
        self.region_area = float(region.sum())

    def _best_shift(self, wmap: np.ndarray, win: Window, placement: Placement,
                    near: tuple[float, float] | None = None, reach: int = 0) -> tuple[Placement, float]:
        """The best position for this placement's shape, and its score (clicks' rewards kept)."""
        tpl, (ox, oy) = _template(self.camera, win, placement)
        th, tw = tpl.shape
        if near is None:
            x0, y0, sub = 0, 0, wmap
        else:
            x0 = int(round(ox + near[0])) - reach
            y0 = int(round(oy + near[1])) - reach
            sub = np.zeros((th + 2 * reach, tw + 2 * reach), np.float32)
            sx0, sy0 = max(x0, 0), max(y0, 0)
            sx1, sy1 = min(x0 + sub.shape[1], wmap.shape[1]), min(y0 + sub.shape[0], wmap.shape[0])
            if sx1 > sx0 and sy1 > sy0:
                sub[sy0 - y0 : sy1 - y0, sx0 - x0 : sx1 - x0] = wmap[sy0:sy1, sx0:sx1]
        if sub.shape[0] < th or sub.shape[1] < tw:
            return placement, -math.inf
        r = cv2.matchTemplate(sub, tpl, cv2.TM_CCORR)
        px, py, val = _peak(r)
        dx, dy = (x0 + px - ox) / win.scale, (y0 + py - oy) / win.scale
        cx, cy = placement.centre
        return replace(placement, centre=(cx + dx, cy + dy)), val

    def coarse(self, candidates: list[Placement]) -> list[tuple[float, Placement]]:
        """Every candidate at its best position on the coarse grid, best first."""
        out = []
        for p in candidates:
            moved, val = self._best_shift(self.w_coarse, self.win_coarse, p)
            if math.isfinite(val):
                out.append((val, moved))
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
        tpl, (ox, oy) = _template(self.camera, self.win, placement)
        th, tw = tpl.shape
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
        near = cv2.dilate(mask.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
        region = self.region & near.astype(bool)
        if self.alike is not None:
            shown &= ~self.alike | self.region  # covering a piece at the object's depth is no disagreement
        union = float((shown | region).sum())
        agreement = float((shown & region).sum()) / union if union else 0.0
        return Fit(placement, score - self.bonus, agreement, float(shown.sum()) / total if total else 0.0)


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
