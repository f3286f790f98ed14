"""The depth order suggested by the photo and the depth image (``docs/order.md``).

For every pair of outlines that overlap, the pixels of the overlap show the object in
front. Three cues look at them, each giving a direction and a confidence in [0, 1]:

* **depth** (an aligned depth image, 0 = no reading, as the D435 leaves holes): the
  overlap's surface is the front object's. Its median is compared with the medians of
  each object's own surface next to the overlap (where only that object is outlined):
  the front object's surface continues into the overlap, the back one's lies further.
* **appearance**: a colour and texture model of each object (illumination-normalised
  chromaticity, log brightness and relative gradient, as histograms) from its own pixels
  next to the overlap, applied to the overlap's pixels; the share of them that looks like
  each object, corrected by how well the two models tell the objects apart.
* **edges**: the front object's outline, where it runs inside the other's, follows an
  edge of the photo; the back object's outline there runs through the front object's
  surface and follows none.

The cues are combined as independent log-odds (weights :data:`CUE_WEIGHTS`); the cue
that contributed most to the decision is the one reported. The pairwise decisions become
ranks through a directed graph weighted by confidence: the edges are added strongest
first and an edge that would close a cycle is dropped (the weakest evidence of the cycle
loses; the pair is reported as *overruled*). Ranks are the longest path from the front,
so objects whose order cannot matter (no overlap) share ranks.

A pair whose overlap lies entirely behind a third object in front of both does not
matter to any occluded fraction: it is reported so (``matters=False``), never guessed.
The overlap the cues look at is the part no third outline covers; a pair with no such
part is looked at again, once the first ranks are known, where no object in front of
both covers it.

Pure numpy and shapely: the photo is an ``(H, W, 3)`` uint8 array, the depth an
``(H, W)`` array of distances in any unit, both in the photo's pixel grid.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from cepb_annotate.core.errors import InvalidValue
from cepb_annotate.core.model import Instance, Outline
from cepb_annotate.core.outlines import geometry_to_outline, outlines_to_geometries
from cepb_annotate.core.raster import Window, geometry_mask, union_window, window_of

Cue = Literal["depth", "appearance", "edges"]
PairCue = Literal["depth", "appearance", "edges", "none"]
CUES: tuple[Cue, ...] = ("depth", "appearance", "edges")

CUE_WEIGHTS: Mapping[str, float] = {"depth": 1.0, "appearance": 0.8, "edges": 0.6}
"""How much each cue's log-odds count when they are combined; set from what each cue
measures (depth is a physical measurement, appearance and edges are inferences), not fitted."""
MAX_CUE_CONFIDENCE = 0.98
"""No single cue is taken as certain (so one cue can still be outvoted by two)."""
UNSURE_BELOW = 0.6
"""Pairs that matter and are decided with a lower confidence are *unsure*."""
CONFIDENT = 0.8
"""Evidence at least this confident is worth a warning when the file disagrees."""
MIN_OVERLAP_AREA = 1.0
"""Outlines overlapping by less (px²) do not overlap for the order."""
MIN_PIXELS = 12
"""The fewest overlap pixels (and own pixels of each object) a cue decides on."""
EDGE_MARGIN = 1.5
"""Appearance leaves out the overlap's pixels this close (px) to its outline: they mix both objects."""
MIN_SEPARATION = 0.2
"""Appearance decides only when its two models tell their own pixels apart this much
better than chance (right on 60 % of each object's pixels)."""
STRIP_WIDTH = 6.0
"""How far (px) either side of an outline the depth step is measured (less in a thin
overlap: about half its width)."""
DEPTH_FLOOR = 0.004
"""The depth noise floor, as a share of the scene's median depth (about 2.4 mm at 60 cm,
a D435's noise there)."""


@dataclass(frozen=True)
class Vote:
    """What one cue says about one pair."""

    cue: Cue
    front: str
    """The uid the cue puts in front."""
    confidence: float
    """0 (no idea) to 1 (certain)."""
    detail: str
    """The measurement, in words (for the report)."""


@dataclass(frozen=True)
class PairOrder:
    """The suggested order of two overlapping objects."""

    front: str
    back: str
    confidence: float
    """The combined confidence of the evidence for this order (0 for none, or overruled)."""
    cue: PairCue
    """The cue that decided, ``none`` when no cue could look at the overlap."""
    matters: bool
    """False when the overlap lies entirely behind objects in front of both: the order of
    the two then changes no occluded fraction."""
    overlap_area: float
    """The overlap's area in px²."""
    overlap: Outline
    """The overlap, as an outline (for highlighting it)."""
    votes: tuple[Vote, ...] = ()
    overruled: bool = False
    """The evidence said the opposite but was dropped to break a cycle of stronger evidence."""

    @property
    def key(self) -> frozenset[str]:
        return frozenset((self.front, self.back))

    def unsure(self, below: float = UNSURE_BELOW) -> bool:
        return self.matters and self.confidence < below


@dataclass(frozen=True)
class OrderSuggestion:
    """Every overlapping pair's order and the ranks they make."""

    pairs: tuple[PairOrder, ...]
    ranks: Mapping[str, int]
    """uid -> depth rank (1 = front) of every instance looked at (hidden and unoutlined
    instances are left out: their rank changes nothing)."""
    cues_available: tuple[Cue, ...]
    cycles_broken: int = 0

    def pair(self, a: str, b: str) -> PairOrder | None:
        key = frozenset((a, b))
        return next((p for p in self.pairs if p.key == key), None)

    def unsure(self, below: float = UNSURE_BELOW) -> tuple[PairOrder, ...]:
        return tuple(p for p in self.pairs if p.unsure(below))


@dataclass(frozen=True)
class Pictures:
    """The photo and the depth image, prepared once for every pair."""

    shape: tuple[int, int]
    photo: np.ndarray | None = None
    depth: np.ndarray | None = None
    codes: tuple[np.ndarray, ...] = ()
    """Per appearance feature, its histogram bin per pixel (int)."""
    bins: tuple[int, ...] = ()
    edges: np.ndarray | None = None
    """The photo's gradient magnitude, max over a 5 x 5 neighbourhood (tolerates outlines a
    pixel or two off)."""
    depth_floor: float = 0.0

    @property
    def available(self) -> tuple[Cue, ...]:
        out: list[Cue] = []
        if self.depth is not None:
            out.append("depth")
        if self.photo is not None:
            out += ["appearance", "edges"]
        return tuple(out)


def _box_blur(img: np.ndarray, r: int = 1) -> np.ndarray:
    """A (2r + 1)² box filter, edges repeated."""
    pad = np.pad(img, [(r, r), (r, r)] + [(0, 0)] * (img.ndim - 2), mode="edge")
    c = np.cumsum(np.cumsum(pad, axis=0), axis=1)
    c = np.pad(c, [(1, 0), (1, 0)] + [(0, 0)] * (img.ndim - 2))
    k = 2 * r + 1
    h, w = img.shape[:2]
    return (c[k:k + h, k:k + w] - c[:h, k:k + w] - c[k:k + h, :w] + c[:h, :w]) / (k * k)


def _max_filter(img: np.ndarray, r: int) -> np.ndarray:
    out = img.copy()
    for axis in (0, 1):
        pad = np.pad(out, [(r, r) if a == axis else (0, 0) for a in range(2)], mode="edge")
        n = img.shape[axis]
        acc = np.take(pad, range(n), axis=axis)
        for s in range(1, 2 * r + 1):
            acc = np.maximum(acc, np.take(pad, range(s, s + n), axis=axis))
        out = acc
    return out


def prepare(photo: np.ndarray | None, depth: np.ndarray | None) -> Pictures:
    """Prepare the pictures; either may be None. Both must have the same height and width."""
    if photo is None and depth is None:
        return Pictures(shape=(0, 0))
    base = photo if photo is not None else depth
    assert base is not None
    shape = (int(base.shape[0]), int(base.shape[1]))
    if photo is not None and (photo.ndim != 3 or photo.shape[2] != 3):
        raise InvalidValue(f"the photo must be an H x W x 3 RGB array, got shape {photo.shape}")
    if depth is not None and depth.shape[:2] != shape:
        raise InvalidValue(f"the depth image is {depth.shape[1]} x {depth.shape[0]} px, the photo {shape[1]} x {shape[0]}")
    codes: tuple[np.ndarray, ...] = ()
    bins: tuple[int, ...] = ()
    edges = None
    if photo is not None:
        rgb = _box_blur(photo.astype(np.float32), 1)
        r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
        intensity = (r + g + b) / 3.0 + 8.0
        # The colour gradient (a red/blue boundary of equal brightness is an edge too).
        grad = np.zeros(rgb.shape[:2], np.float32)
        for ch in range(3):
            gy, gx = np.gradient(rgb[..., ch])
            grad += gx * gx + gy * gy
        grad = np.sqrt(grad / 3.0)
        c1 = np.clip((r - g) / intensity, -1.5, 1.5)
        c2 = np.clip((r + g - 2 * b) / (2 * intensity), -1.5, 1.5)
        light = np.log(intensity)
        texture = np.clip(grad / intensity, 0.0, 0.4)
        n_c, n_l, n_t = 12, 8, 6
        code_c = (np.minimum(n_c - 1, ((c1 + 1.5) / 3.0 * n_c).astype(np.int32)) * n_c
                  + np.minimum(n_c - 1, ((c2 + 1.5) / 3.0 * n_c).astype(np.int32)))
        lo, hi = math.log(8.0), math.log(263.0)
        code_l = np.clip(((light - lo) / (hi - lo) * n_l).astype(np.int32), 0, n_l - 1)
        code_t = np.minimum(n_t - 1, (texture / 0.4 * n_t).astype(np.int32))
        codes, bins = (code_c, code_l, code_t), (n_c * n_c, n_l, n_t)
        edges = _max_filter(grad.astype(np.float32), 2)
    floor = 0.0
    if depth is not None:
        depth = np.asarray(depth, dtype=np.float64)
        valid = depth[depth > 0]
        floor = DEPTH_FLOOR * float(np.median(valid)) if valid.size else 0.0
    return Pictures(shape=shape, photo=photo, depth=depth, codes=codes, bins=bins, edges=edges, depth_floor=floor)


# --- the cues ------------------------------------------------------------------------


@dataclass(frozen=True)
class _Regions:
    """The pixels one pair's cues look at, in one window."""

    window: Window
    overlap: np.ndarray
    own: tuple[np.ndarray, np.ndarray]
    """Each object's own pixels next to the overlap."""
    strips: tuple[tuple[np.ndarray, np.ndarray] | None, tuple[np.ndarray, np.ndarray] | None] = (None, None)
    """Per object, along its outline where it runs inside the other's: the overlap's
    pixels just inside, the other object's own pixels just outside."""
    inner: np.ndarray | None = None
    """The overlap without the pixels next to its outline (None: all of it)."""


def _pixels(img: np.ndarray, window: Window, mask: np.ndarray) -> np.ndarray:
    x0, y0, w, h = window
    return img[y0:y0 + h, x0:x0 + w][mask]


def _jump(pic: Pictures, reg: _Regions, side: int) -> tuple[float, int] | None:
    """Across one object's outline where it runs inside the other's: the median depth just
    outside (the other object's own surface) minus just inside (the overlap), and how many
    readings the thinner side has; None with too few."""
    assert pic.depth is not None
    strips = reg.strips[side]
    if strips is None:
        return None
    inside, outside = (_pixels(pic.depth, reg.window, m) for m in strips)
    inside, outside = inside[inside > 0], outside[outside > 0]
    n = min(inside.size, outside.size)
    if n < MIN_PIXELS:
        return None
    return float(np.median(outside) - np.median(inside)), n


def depth_vote(pic: Pictures, reg: _Regions, a: str, b: str) -> Vote | None:
    """The front object's outline, where it runs inside the other's, is a step in depth:
    the overlap (its surface) is nearer than the other's own surface just across. The back
    object's outline there runs through the front one's surface: no step."""
    if pic.depth is None:
        return None
    jumps = (_jump(pic, reg, 0), _jump(pic, reg, 1))
    if jumps[0] is None and jumps[1] is None:
        return None
    # The sensor's noise on the overlap: from neighbouring readings' differences (a slope
    # of the surface does not count), never below the floor.
    x0, y0, w, h = reg.window
    patch = pic.depth[y0:y0 + h, x0:x0 + w]
    pairs_ok = reg.overlap[:, 1:] & reg.overlap[:, :-1] & (patch[:, 1:] > 0) & (patch[:, :-1] > 0)
    diffs = (patch[:, 1:] - patch[:, :-1])[pairs_ok]
    noise = 1.4826 * float(np.median(np.abs(diffs))) / math.sqrt(2) if diffs.size >= MIN_PIXELS else 0.0
    sigma = max(pic.depth_floor, noise, 1e-9)
    step_a = jumps[0][0] if jumps[0] is not None else 0.0
    step_b = jumps[1][0] if jumps[1] is not None else 0.0
    # The front object's outline is a step (of either sign: inside a bowl's rim lies its
    # deeper inside); the back one's runs under the front surface, with none.
    margin = abs(step_a) - abs(step_b)  # > 0: a's outline is the step, a is in front
    if margin == 0.0:
        return None
    front = a if margin > 0 else b
    conf = math.tanh(abs(margin) / (3.0 * sigma))
    if (step_a if margin > 0 else step_b) < 0:
        conf *= 0.7  # a front surface further than what it covers: a hollow object, or a doubt
    if jumps[0] is None or jumps[1] is None:
        conf *= 0.5  # one outline only: no step may also be a flat object lying on the other
    shown = [f"{who}'s outline {j[0]:+.4g}" if j is not None else f"{who}'s outline not seen"
             for who, j in ((a, jumps[0]), (b, jumps[1]))]
    detail = f"depth step across {shown[0]}, across {shown[1]} (noise {sigma:.2g})"
    return Vote("depth", front, min(conf, MAX_CUE_CONFIDENCE), detail)


def _log_hist(codes: Sequence[np.ndarray], bins: Sequence[int]) -> list[np.ndarray]:
    return [np.log((np.bincount(c, minlength=n) + 0.5) / (c.size + 0.5 * n)) for c, n in zip(codes, bins)]


def _llr(model_a: list[np.ndarray], model_b: list[np.ndarray], codes: Sequence[np.ndarray]) -> np.ndarray:
    out = np.zeros(codes[0].shape, np.float64)
    for ha, hb, c in zip(model_a, model_b, codes):
        out += ha[c] - hb[c]
    return out


def appearance_vote(pic: Pictures, reg: _Regions, a: str, b: str) -> Vote | None:
    """Which object's colour and texture the overlap's pixels have."""
    if not pic.codes:
        return None
    c_o = [_pixels(c, reg.window, reg.inner if reg.inner is not None else reg.overlap) for c in pic.codes]
    c_a = [_pixels(c, reg.window, reg.own[0]) for c in pic.codes]
    c_b = [_pixels(c, reg.window, reg.own[1]) for c in pic.codes]
    if c_o[0].size < 2 * MIN_PIXELS or max(c_a[0].size, c_b[0].size) < 2 * MIN_PIXELS:
        return None
    if min(c_a[0].size, c_b[0].size) < 2 * MIN_PIXELS:
        # One object shows nothing of its own: does the overlap look like the other one?
        inner, outer, c_out = (a, b, c_b) if c_a[0].size < 2 * MIN_PIXELS else (b, a, c_a)
        model_o = _log_hist([c[0::2] for c in c_o], pic.bins)
        model_out = _log_hist([c[0::2] for c in c_out], pic.bins)
        acc_o = float(np.mean(_llr(model_o, model_out, [c[1::2] for c in c_o]) > 0))
        acc_out = float(np.mean(_llr(model_o, model_out, [c[1::2] for c in c_out]) < 0))
        separation = acc_o + acc_out - 1.0
        detail = (f"the overlap tells from {outer} {100 * separation:.0f} % better than chance; "
                  f"{inner} shows no own pixels")
        if separation >= 0.3:
            return Vote("appearance", inner, min(1.0, separation / 0.6) * MAX_CUE_CONFIDENCE, detail)
        if separation <= 0.1:
            return Vote("appearance", outer, 0.3, detail)  # it looks like the other, or like a twin of it
        return None
    # Train on every other pixel, measure how well the models separate on the rest.
    model_a = _log_hist([c[0::2] for c in c_a], pic.bins)
    model_b = _log_hist([c[0::2] for c in c_b], pic.bins)
    acc_a = float(np.mean(_llr(model_a, model_b, [c[1::2] for c in c_a]) > 0))
    acc_b = float(np.mean(_llr(model_a, model_b, [c[1::2] for c in c_b]) < 0))
    separation = acc_a + acc_b - 1.0
    if separation < MIN_SEPARATION:
        return None  # the two look alike: the overlap's look tells nothing
    share = float(np.mean(_llr(model_a, model_b, c_o) > 0))  # of the overlap, looking like a
    alpha = min(1.0, max(0.0, (share - (1.0 - acc_b)) / separation))
    if alpha == 0.5:
        return None
    front = a if alpha > 0.5 else b
    conf = abs(2 * alpha - 1) * min(1.0, separation / 0.5) * min(1.0, c_o[0].size / (4 * MIN_PIXELS))
    detail = f"{100 * alpha:.0f} % of the overlap looks like {a} (models {100 * acc_a:.0f} % / {100 * acc_b:.0f} % right)"
    return Vote("appearance", front, min(conf, MAX_CUE_CONFIDENCE), detail)


def _edge_share(pic: Pictures, line: BaseGeometry, threshold: float) -> tuple[float, int]:
    """The share of points along ``line`` (one per px) on a photo edge, and their number."""
    assert pic.edges is not None
    if line.is_empty or line.length < 1.0:
        return 0.0, 0
    pts = shapely.get_coordinates(shapely.segmentize(line, 1.0))
    h, w = pic.shape
    cols = np.clip(np.floor(pts[:, 0]).astype(int), 0, w - 1)
    rows = np.clip(np.floor(pts[:, 1]).astype(int), 0, h - 1)
    values = pic.edges[rows, cols]
    return float(np.mean(values > threshold)), int(values.size)


def edges_vote(pic: Pictures, reg: _Regions, a: str, b: str, lines: tuple[BaseGeometry, BaseGeometry]) -> Vote | None:
    """Whose outline, inside the other's, runs along an edge of the photo."""
    if pic.edges is None:
        return None
    inside = _pixels(pic.edges, reg.window, reg.overlap | reg.own[0] | reg.own[1])
    if inside.size < MIN_PIXELS:
        return None
    # The surfaces' own texture: three points in four of a surface lie below it.
    threshold = max(float(np.percentile(inside, 75)), 4.0)
    share_a, n_a = _edge_share(pic, lines[0], threshold)
    share_b, n_b = _edge_share(pic, lines[1], threshold)
    if n_a < MIN_PIXELS and n_b < MIN_PIXELS:
        return None
    base = 0.25  # what a line across a surface shows, by the threshold's choice
    share_a = share_a if n_a >= MIN_PIXELS else base
    share_b = share_b if n_b >= MIN_PIXELS else base
    diff = share_a - share_b
    if diff == 0:
        return None
    front = a if diff > 0 else b
    n = max(n_a, n_b) if min(n_a, n_b) < MIN_PIXELS else min(n_a, n_b)
    conf = min(1.0, 1.5 * abs(diff)) * min(1.0, n / (3 * MIN_PIXELS))
    detail = f"{a}'s outline on an edge {100 * share_a:.0f} %, {b}'s {100 * share_b:.0f} %"
    return Vote("edges", front, min(conf, MAX_CUE_CONFIDENCE), detail)


def combine(votes: Sequence[Vote], a: str, b: str) -> tuple[str, float, PairCue]:
    """The front object, the combined confidence and the deciding cue (independent log-odds)."""
    contributions = []
    for v in votes:
        p = 0.5 + 0.5 * min(v.confidence, MAX_CUE_CONFIDENCE)
        logit = CUE_WEIGHTS[v.cue] * math.log(p / (1 - p))
        contributions.append((logit if v.front == a else -logit, v))
    total = math.fsum(c for c, _ in contributions)
    if total == 0.0:
        return a, 0.0, "none"
    front = a if total > 0 else b
    p = 1.0 / (1.0 + math.exp(-abs(total)))
    deciding = max((abs(c), v.cue) for c, v in contributions if (c > 0) == (total > 0))
    return front, 2 * p - 1, deciding[1]


# --- the pairs and the graph -----------------------------------------------------------


@dataclass
class _Pair:
    i: int
    j: int
    geom: BaseGeometry
    area: float
    votes: tuple[Vote, ...] = ()
    front: int = -1
    confidence: float = 0.0
    cue: PairCue = "none"
    looked: bool = False
    region_area: float = -1.0
    """The area the cues looked at (-1 before they looked)."""
    inner: int = -1
    """The one of the two whose outline lies within the other's, or -1."""


def _band(own: BaseGeometry, region: BaseGeometry) -> BaseGeometry:
    """An object's own pixels next to a region (all of them when few are next to it)."""
    radius = max(6.0, min(40.0, 0.75 * math.sqrt(max(region.area, 1.0))))
    near = shapely.intersection(own, shapely.buffer(region, radius))
    return near if near.area >= 3 * MIN_PIXELS else own


def _look(
    pic: Pictures, pair: _Pair, region: BaseGeometry, uids: Sequence[str], geoms: Sequence[BaseGeometry],
    own: tuple[BaseGeometry, BaseGeometry], others: BaseGeometry,
) -> None:
    """Let the cues look at ``region`` of the pair's overlap."""
    pair.looked = True
    pair.region_area = float(region.area)
    if not pic.available or region.area < MIN_PIXELS:
        return
    a, b = uids[pair.i], uids[pair.j]
    band_a, band_b = (_band(o, region) if not o.is_empty else o for o in own)
    window = union_window(window_of(region, pic.shape), union_window(window_of(band_a, pic.shape),
                                                                         window_of(band_b, pic.shape)))
    # Each outline where it runs inside the other's, away from third objects.
    keep = shapely.difference(shapely.buffer(region, 2.0), others) if not others.is_empty else \
        shapely.buffer(region, 2.0)
    lines = (shapely.intersection(shapely.intersection(geoms[pair.i].boundary, geoms[pair.j]), keep),
             shapely.intersection(shapely.intersection(geoms[pair.j].boundary, geoms[pair.i]), keep))
    strips: list[tuple[np.ndarray, np.ndarray] | None] = []
    for side in (0, 1):
        line, across = lines[side], band_b if side == 0 else band_a
        if line.is_empty or line.length < MIN_PIXELS:
            strips.append(None)
            continue
        # Within a thin overlap (a blade across a mug) the strips stay within it.
        near = shapely.buffer(line, min(STRIP_WIDTH, max(2.0, region.area / max(region.length, 1.0))))
        strips.append((geometry_mask(shapely.intersection(near, region), pic.shape, window),
                       geometry_mask(shapely.intersection(near, across), pic.shape, window)))
    # Pixels on an outline mix both objects (and its shadow): appearance reads the inside.
    core = shapely.buffer(region, -EDGE_MARGIN)
    reg = _Regions(window, geometry_mask(region, pic.shape, window),
                   (geometry_mask(band_a, pic.shape, window), geometry_mask(band_b, pic.shape, window)),
                   (strips[0], strips[1]), geometry_mask(core, pic.shape, window))
    votes: list[Vote] = []
    for vote in (depth_vote(pic, reg, a, b), appearance_vote(pic, reg, a, b), edges_vote(pic, reg, a, b, lines)):
        if vote is not None:
            votes.append(vote)
    pair.votes = tuple(votes)
    front, pair.confidence, pair.cue = combine(votes, a, b)
    pair.front = pair.i if front == a else pair.j


def _reaches(adj: Mapping[int, set[int]], start: int, goal: int) -> bool:
    stack, seen = [start], {start}
    while stack:
        n = stack.pop()
        if n == goal:
            return True
        for m in adj.get(n, ()):
            if m not in seen:
                seen.add(m)
                stack.append(m)
    return False


def _ranks(n: int, adj: Mapping[int, set[int]]) -> list[int]:
    """Longest path from the front (1 = front-most); the graph is acyclic."""
    indeg = [0] * n
    for targets in adj.values():
        for t in targets:
            indeg[t] += 1
    rank = [1] * n
    ready = [k for k in range(n) if indeg[k] == 0]
    while ready:
        k = ready.pop()
        for t in adj.get(k, ()):
            rank[t] = max(rank[t], rank[k] + 1)
            indeg[t] -= 1
            if indeg[t] == 0:
                ready.append(t)
    return rank


def _graph(pairs: Sequence[_Pair], n: int, prior: Sequence[float]) -> tuple[dict[int, set[int]], set[int]]:
    """Edges front -> back, strongest evidence first; an edge closing a cycle is dropped.
    Pairs without evidence follow ``prior`` (smaller value in front) where no cycle forbids."""
    adj: dict[int, set[int]] = {}
    dropped: set[int] = set()
    decided = sorted((k for k, p in enumerate(pairs) if p.confidence > 0),
                     key=lambda k: (-pairs[k].confidence, pairs[k].i, pairs[k].j))
    # Decided by no cue, but visible: the prior orders them (never a tie: both would count the overlap).
    undecided = [k for k, p in enumerate(pairs) if p.looked and p.confidence <= 0 and p.region_area >= MIN_OVERLAP_AREA]
    for k in decided:
        p = pairs[k]
        f, b = p.front, (p.j if p.front == p.i else p.i)
        if _reaches(adj, b, f):
            dropped.add(k)
            continue
        adj.setdefault(f, set()).add(b)
    for k in undecided:
        p = pairs[k]
        f, b = (p.i, p.j) if (prior[p.i], p.i) <= (prior[p.j], p.j) else (p.j, p.i)
        if p.inner >= 0:  # behind the other it would be wholly hidden, yet it is not marked hidden
            f, b = p.inner, (p.j if p.inner == p.i else p.i)
        if _reaches(adj, f, b) or _reaches(adj, b, f):
            continue  # already ordered through others
        adj.setdefault(f, set()).add(b)
    return adj, dropped


def _shown(k: int, partner: int, geoms: Sequence[BaseGeometry], neighbours: Mapping[int, set[int]],
           adj: Mapping[int, set[int]]) -> BaseGeometry:
    """What the graph so far leaves visible of ``k``, outside its partner's outline."""
    cover = [geoms[m] for m in neighbours[k] if m == partner or not _reaches(adj, k, m)]
    return shapely.difference(geoms[k], shapely.union_all(cover)) if cover else geoms[k]


def suggest_order(
    instances: Sequence[Instance],
    photo: np.ndarray | None = None,
    depth: np.ndarray | None = None,
    *,
    pictures: Pictures | None = None,
) -> OrderSuggestion:
    """The suggested order of the instances (pass the scored instances, not equipment).

    Without any picture every pair is undecided (cue ``none``) and keeps the instances'
    current order; where they tie, the larger object goes behind. An object whose outline
    lies within the other's goes in front of it: behind, it would be wholly hidden.
    """
    pic = pictures if pictures is not None else prepare(photo, depth)
    live = [inst for inst in instances if not inst.hidden and inst.outline]
    geoms_all = outlines_to_geometries([inst.outline for inst in live])
    keep = [k for k, g in enumerate(geoms_all) if not g.is_empty]
    live = [live[k] for k in keep]
    geoms = [geoms_all[k] for k in keep]
    uids = [inst.uid for inst in live]
    n = len(live)
    if n == 0:
        return OrderSuggestion((), {}, pic.available)
    arr = np.array(geoms, dtype=object)
    shapely.prepare(arr)
    tree = shapely.STRtree(arr)
    left, right = tree.query(arr, predicate="intersects")
    neighbours: dict[int, set[int]] = {k: set() for k in range(n)}
    pairs: list[_Pair] = []
    for i, j in zip(left.tolist(), right.tolist()):
        if i >= j:
            continue
        inter = shapely.intersection(geoms[i], geoms[j])
        area = float(inter.area)
        if area < MIN_OVERLAP_AREA:
            continue
        neighbours[i].add(j)
        neighbours[j].add(i)
        inner = i if area >= 0.99 * geoms[i].area else j if area >= 0.99 * geoms[j].area else -1
        pairs.append(_Pair(i, j, inter, area, inner=inner))
    own = [
        shapely.difference(geoms[k], shapely.union_all([geoms[m] for m in neighbours[k]])) if neighbours[k] else geoms[k]
        for k in range(n)
    ]
    for p in pairs:
        others = [geoms[m] for m in (neighbours[p.i] | neighbours[p.j]) - {p.i, p.j}
                  if geoms[m].intersects(p.geom)]
        union = shapely.union_all(others) if others else shapely.Polygon()
        region = shapely.difference(p.geom, union) if others else p.geom
        if region.area >= MIN_PIXELS:
            _look(pic, p, region, uids, geoms, (own[p.i], own[p.j]), union)
    areas = [float(g.area) for g in geoms]
    prior = [inst.depth + areas[k] / (1.0 + max(areas)) for k, inst in enumerate(live)]

    adj, dropped = _graph(pairs, n, prior)
    rank = _ranks(n, adj)
    # Pairs covered by third outlines: look again where nothing in front of both covers them.
    # Objects wholly covered by outlines have no own pixels: there, what the first ranks
    # leave visible of them stands in.
    second = False
    for p in pairs:
        if p.looked and (p.votes or not pic.available):
            continue
        front_of_both = [geoms[m] for m in (neighbours[p.i] & neighbours[p.j])
                         if geoms[m].intersects(p.geom) and _reaches(adj, m, p.i) and _reaches(adj, m, p.j)]
        cover = shapely.union_all(front_of_both) if front_of_both else shapely.Polygon()
        region = shapely.difference(p.geom, cover) if front_of_both else p.geom
        visible = (_shown(p.i, p.j, geoms, neighbours, adj), _shown(p.j, p.i, geoms, neighbours, adj))
        _look(pic, p, region, uids, geoms, visible, cover)
        second = True
    if second:
        adj, dropped = _graph(pairs, n, prior)
        rank = _ranks(n, adj)

    out: list[PairOrder] = []
    for k, p in enumerate(pairs):
        f, b = (p.i, p.j) if rank[p.i] < rank[p.j] else (p.j, p.i)
        if rank[p.i] == rank[p.j]:  # unordered by the graph (its overlap is behind others)
            f, b = (p.i, p.j) if (prior[p.i], p.i) <= (prior[p.j], p.j) else (p.j, p.i)
        covers = [geoms[m] for m in (neighbours[p.i] | neighbours[p.j]) - {p.i, p.j}
                  if rank[m] <= rank[f] and geoms[m].intersects(p.geom)]
        shown = shapely.difference(p.geom, shapely.union_all(covers)).area if covers else p.area
        matters = shown >= MIN_OVERLAP_AREA
        overruled = k in dropped
        confidence = p.confidence if (p.front == f and not overruled and matters) else 0.0
        cue: PairCue = p.cue if matters else "none"
        out.append(PairOrder(
            front=uids[f], back=uids[b], confidence=confidence, cue=cue, matters=matters, overlap_area=p.area,
            overlap=geometry_to_outline(p.geom, digits=2), votes=p.votes, overruled=overruled,
        ))
    out.sort(key=lambda q: (not q.matters, q.confidence, q.front, q.back))
    return OrderSuggestion(
        pairs=tuple(out),
        ranks={uids[k]: rank[k] for k in range(n)},
        cues_available=pic.available,
        cycles_broken=len(dropped),
    )


def agrees(pair: PairOrder, ranks: Mapping[str, int]) -> bool | None:
    """Whether ``ranks`` (e.g. a file's) put the pair in the suggested order; None when
    they tie it (no order given) or lack one of the two."""
    if pair.front not in ranks or pair.back not in ranks or ranks[pair.front] == ranks[pair.back]:
        return None
    return ranks[pair.front] < ranks[pair.back]
