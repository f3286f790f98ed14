"""One or more clicks on an object to a proposal of its whole outline.

:func:`propose` takes the photo (H x W x 3 uint8), optionally the aligned depth image
(H x W, mm, 0 = no reading), the object's shape from the shape table (or None for a
label outside the catalog), the clicks (photo pixels; negative ones too) and the
outlines already drawn in front of it, and returns a :class:`Proposal`:

1. the working window: around the clicks, large enough for the object's largest pose
   at the expected scale, resampled so that the object spans about
   :data:`WORK_EXTENT_PX` working pixels;
2. the visible region (:mod:`~cepb_annotate.assist.segment`);
3. the fit of every pose's silhouette (:mod:`~cepb_annotate.assist.fit`);
4. the amodal outline: the best fit's exact silhouette in photo pixels; or, when no
   silhouette applies (a label outside the catalog, a deformable object) or fits (the
   agreement is under :data:`MIN_AGREEMENT`), the visible region completed by its convex
   hull where the hull lies under what is in front, flagged ``visible_only``.

The expected scale: with a depth image, the distance to the object's visible top plus
the pose's height is the distance to its base (within +-1.5 %); without one, the box's
floor (``floor``, from its marked corners: the base lies between the floor and the rim's
height along the click's ray, and the silhouettes are tilted with the floor), narrowed
by the ``scale`` range given, else that range alone (pixels per mm on the object's base plane; the app passes what
the proposals accepted on the same photo found), else the default camera 400-1000 mm
away (:data:`DEFAULT_DISTANCE_MM`).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import cv2
import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from cepb_annotate.assist.camera import Intrinsics, Placement, default_intrinsics, part_pixels, silhouette
from cepb_annotate.assist.fit import KEEP, Fit, Search, edge_field, prepare_coarse, silhouette_mask, turns
from cepb_annotate.assist.floor import FloorPlane, table_plane
from cepb_annotate.assist.segment import Expected, Segmentation, table_tolerance_mm, visible_region
from cepb_annotate.assist.window import Window, fill_work
from cepb_annotate.assist.workers import beside, shared_map, side_by_side
from cepb_annotate.core.errors import CepbError
from cepb_annotate.core.model import Outline
from cepb_annotate.core.outlines import geometry_to_outline, outline_contains, outlines_to_geometries, polygonal
from cepb_annotate.core.shape_table import Pose, Shape

WORK_EXTENT_PX = 96.0
"""The working scale makes the object's largest pose about this many working pixels long."""
DEFAULT_DISTANCE_MM = (400.0, 1000.0)
"""Without depth or a scale: the camera-to-base distances tried (a top view of a box on a table)."""
DEPTH_SLACK = 0.015
"""With depth: the distances to the base tried, +- this share around the measured one."""
NO_DEPTH_OUTSIDE = -0.5
"""The fit's weight on pixels outside the visible region when depth did not find it
(colour alone finds less of the object: missing a piece is likelier than a neighbour)."""
EDGE_WEIGHT = 3.0
"""Without a depth image, the fit also counts the silhouette's visible contour on the
photo's edges: a working pixel of contour on an edge of its direction weighs this much
against a pixel of region covered (:mod:`~cepb_annotate.assist.fit`)."""
MIN_AGREEMENT = 0.55
"""Below this agreement no silhouette is taken to fit: the visible-only fallback applies."""
RETRY_AGREEMENT = 0.85
"""Without a depth region, a best agreement under this tries larger GrabCut seeds."""
GUIDE_AGREEMENT = 0.3
"""Without depth, a first fit agreeing at least this much guides a second segmentation."""
GUIDE_PLACES = 2
"""...from at most this many places of its silhouette (the best and a distinct other that
scores..."""
GUIDE_SHARE = 0.15
"""...within this share of the region's area of the best)."""
MOSTLY_HIDDEN = 0.35
"""A fit with less of itself visible than this is flagged: the pose is a guess."""
OPEN_FLOOR_MM = 8.0
"""The inside floor of an open container above its base (the wall's thickness)."""
POSE_HEIGHT_TOLERANCES = 2.0
"""With depth, a pose is tried only when its height is at most the visible top's height above
the plane the objects rest on, plus this many times the plane's tolerance (the sensor's noise
at the object's top and at the plane, each within one tolerance)..."""
POSE_HEIGHT_SHARE = 0.1
"""...and this share of the pose's height (the catalog's sizes are a real object's, within
about a tenth; a soft or dented one sags)."""
FREE_SIZE_MM = 300.0
"""A label outside the catalog: the window is sized for an object up to this long."""
TABLE_TILT_MIN = 5.0
"""A table found in the depth image tilts the silhouettes only when it is tilted at least
this much (degrees; less is within the fitted plane's noise on a top view)."""


@dataclass(frozen=True)
class Candidate:
    """One fitted pose (the best turn and place for it)."""

    pose: str
    placement: Placement
    outline: Outline
    agreement: float
    score: float
    edge_support: float = 0.0
    """The share of its visible contour on the photo's edges (0 when edges were not scored)."""


@dataclass(frozen=True)
class Proposal:
    outline: Outline
    """The amodal outline, photo pixels."""
    visible: Outline
    """The visible region's outline (with depth and a silhouette taken, also the pieces of
    the object seen beyond what is in front that the silhouette covers)."""
    pose: str | None
    visible_only: bool
    agreement: float
    confidence: float
    seconds: float
    warnings: tuple[str, ...]
    candidates: tuple[Candidate, ...] = ()
    """The fits of every pose, best first (the first is the proposal unless ``visible_only``)."""
    px_per_mm: float | None = None
    """The fitted scale on the object's base plane (feeds the next proposal without depth)."""
    scale_source: str = "estimated"
    """Where the expected scale came from: ``depth``, ``floor`` (the box's floor corners),
    ``box`` (the box's rim and floor found in the photo, :mod:`~cepb_annotate.assist.boxfind`),
    ``accepted`` (the proposals accepted before) or ``estimated`` (the default camera range)."""


def _check_point(p: tuple[float, float], size: tuple[int, int], what: str) -> tuple[float, float]:
    x, y = p
    w, h = size
    if not (math.isfinite(x) and math.isfinite(y)) or not (0 <= x < w and 0 <= y < h):
        raise CepbError(f"{what} {_fmt(x)},{_fmt(y)} is outside the {w}x{h} photo")
    return float(x), float(y)


def _fmt(v: float) -> str:
    return f"{v:g}"


def check_inputs(photo: np.ndarray, depth: np.ndarray | None, clicks: Sequence[tuple[float, float]],
                 negatives: Sequence[tuple[float, float]]) -> None:
    """:class:`CepbError` for inputs the assist cannot use (each message says what and where)."""
    if photo.ndim != 3 or photo.shape[2] != 3 or photo.dtype != np.uint8:
        raise CepbError(f"the photo must be H x W x 3 uint8 RGB, got shape {photo.shape} {photo.dtype}")
    h, w = photo.shape[:2]
    if depth is not None:
        if depth.ndim != 2:
            raise CepbError(f"the depth image must have one channel, got shape {depth.shape}")
        if depth.shape != (h, w):
            raise CepbError(f"the depth image is {depth.shape[1]}x{depth.shape[0]}, the photo {w}x{h}: "
                            "they must be aligned, of the same size")
    if not clicks:
        raise CepbError("at least one click on the object is needed")
    for p in clicks:
        _check_point(p, (w, h), "click")
    for p in negatives:
        _check_point(p, (w, h), "negative click")


def propose(
    photo: np.ndarray,
    *,
    shape: Shape | None,
    clicks: Sequence[tuple[float, float]],
    negatives: Sequence[tuple[float, float]] = (),
    in_front: Sequence[Outline] = (),
    depth: np.ndarray | None = None,
    camera: Intrinsics | None = None,
    scale: tuple[float, float] | None = None,
    floor: FloorPlane | None = None,
) -> Proposal:
    """The proposal for the object under ``clicks`` (see the module's description)."""
    start = time.perf_counter()
    check_inputs(photo, depth, clicks, negatives)
    h, w = photo.shape[:2]
    cam = camera or default_intrinsics(w, h)
    warnings: list[str] = []
    fittable = shape is not None and not shape.deformable
    cx = float(np.mean([p[0] for p in clicks]))
    cy = float(np.mean([p[1] for p in clicks]))
    at_click = _depth_at(depth, clicks)
    if depth is not None and at_click is None:
        warnings.append("the depth image has no reading at the click: the scale is estimated instead")
    dists, source = _distances(shape, at_click, cam, scale, floor, (cx, cy))
    surface = floor
    table: FloorPlane | None = None
    if depth is not None and at_click is not None:
        # The table (or the box's floor) from the depth image: its pixels are not the
        # object, and its tilt tilts the silhouettes (a table seen obliquely).
        table = table_plane(depth, cam)
        if surface is None and table is not None and table.tilt_degrees >= TABLE_TILT_MIN:
            surface = table  # less is facing the camera, as the projection assumes (a top view)
    tilt = surface.tilt if surface is not None else None
    # The window: large enough for the largest pose at the nearest distance.
    size_mm = max(shape.size_mm) if shape is not None else FREE_SIZE_MM
    longest_px = size_mm * cam.fx / min(d for d in dists)
    half = 1.15 * longest_px + 12.0
    k = min(1.0, WORK_EXTENT_PX / max(longest_px, 1.0))
    win = Window.around(cx, cy, half, k, (w, h))
    image = win.image(photo)
    blocking = [o for o in in_front if not any(outline_contains(o, x, y) for x, y in clicks)]
    if len(blocking) < len(in_front):
        warnings.append("a click lies inside an outline drawn in front: that outline is not taken as in front here")
    in_front = blocking
    front = _front_mask(win, in_front)
    work_clicks = [tuple(win.to_work(np.array(p))) for p in clicks]
    work_neg = [tuple(win.to_work(np.array(p))) for p in negatives]
    expected = _expected(shape, cam, win, dists, (cx, cy), tilt)
    depth_window = win.depth(depth) if depth is not None and at_click is not None else None
    table_height = _heights(win, cam, depth_window, table) if depth_window is not None and table is not None else None
    # Edges score the fit without a depth image only (with one, depth's edges are in the
    # region). Without depth, what is in front is the outlines' (every segmentation's
    # ``in_front``), so the photo's edge field is the same for every attempt: made once.
    # It is made beside the first segmentation (another core), which does not need it.
    edges_made = None if depth_window is not None or EDGE_WEIGHT <= 0 else beside(edge_field, image, front, win.inside)

    def segment(seed_radius: float | None, guide: tuple[np.ndarray, np.ndarray] | None = None) -> Segmentation:
        return visible_region(
            image,
            clicks=[(float(x), float(y)) for x, y in work_clicks],
            negatives=[(float(x), float(y)) for x, y in work_neg],
            in_front=front,
            inside=win.inside,
            expected=expected,
            depth=depth_window,
            max_height_mm=max((p.height for p in shape.poses), default=0.0) if shape is not None else size_mm,
            open_depth_mm=max((p.height for p in shape.poses if _open(p)), default=0.0) if shape is not None else 0.0,
            seed_radius=seed_radius,
            table_height=table_height,
            sloped=tilt is not None,
            guide=guide,
            pixel_mm=at_click / (cam.fx * win.scale) if depth_window is not None and at_click is not None else None,
        )

    def fitted(seg: Segmentation) -> tuple[Segmentation, list[Fit], list[Candidate]]:
        fits, candidates = _fit(seg, shape if fittable else None, cam, win, work_clicks, work_neg, dists, tilt,
                                (cx, cy), (w, h), edges, _pose_height_bound(seg, table_height))
        return seg, fits, candidates

    def attempt(seed_radius: float | None,
                guide: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[Segmentation, list[Fit], list[Candidate]]:
        return fitted(segment(seed_radius, guide))

    prepared = threading.Event()
    if fittable and shape is not None and depth_window is None:
        # The coarse search's templates at every scale it may try, made meanwhile (the
        # search tries those whose silhouette is not smaller than the region found).
        beside(prepare_coarse, cam, win, [Placement(p, (cx, cy), a, zb, tilt=tilt) for p in shape.poses
                                          for a in turns(p) for zb in dists], edges_made is not None, prepared)
    try:
        first_seg = segment(None)
    finally:
        prepared.set()  # the search makes the rest itself
    edges = edges_made.result() if edges_made is not None else None
    collapsed = float(first_seg.region.sum()) < math.pi * (0.45 * expected.min_extent) ** 2
    retries = []
    if not first_seg.depth_region_used and fittable and collapsed:
        # Colour alone: GrabCut may have settled on a piece of the object (its colour
        # models started from too small a seed) or taken in a neighbour. Larger seeds,
        # sized from the object's likeliest pose at the expected scale, are tried; the
        # region whose best silhouette agrees best with it is kept. They do not depend
        # on the first region's fit: they run beside it.
        retries = [beside(attempt, radius) for radius in (0.45 * expected.likely_width,)]
    seg, fits, candidates = fitted(first_seg)
    for retry in retries:
        other = retry.result()
        if other[1] and (not fits or other[1][0].agreement > fits[0].agreement):
            seg, fits, candidates = other
    if depth_window is None and fittable and fits and fits[0].agreement >= GUIDE_AGREEMENT:
        # Colour alone finds a piece of a printed object (its clicked colour), or stops at
        # a shadow. The fitted silhouette, unforeshortened, outside what is in front, seeds
        # GrabCut again as probably the object (its core within the first region
        # certainly), so that the colour models learn all of the object's colours; the
        # whole fit is run again, and taken when it agrees no worse. A piece often fits as
        # well with the rest of the silhouette on another side: the next distinct place
        # scoring nearly as well guides a segmentation too.
        search = Search(cam, win, seg.region, seg.in_front, [(float(x), float(y)) for x, y in work_clicks],
                        [(float(x), float(y)) for x, y in work_neg], seg.alike, outside=NO_DEPTH_OUTSIDE,
                        edges=edges, edge_weight=EDGE_WEIGHT)
        first_region = seg.region
        # Without depth every segmentation's ``in_front`` is the outlines': the guides do
        # not depend on one another's results, so they run side by side and are then
        # taken in turn.
        guides = [(silhouette_mask(cam, win, replace(placed, squash=(1.0, 1.0))) & ~seg.in_front, first_region)
                  for placed in [fits[0].placement, *search.alternatives(fits[0].placement, GUIDE_SHARE,
                                                                          GUIDE_PLACES - 1)]]
        for other in side_by_side(attempt, [(None, guide) for guide in guides]):
            if other[1] and other[1][0].agreement >= fits[0].agreement:
                seg, fits, candidates = other
    best_fit = fits[0] if fits else None
    seen = seg.region
    if seg.beyond is not None and best_fit is not None and best_fit.agreement >= MIN_AGREEMENT:
        # The pieces beyond what is in front that the silhouette taken covers are seen too.
        seen = seen | (seg.beyond & silhouette_mask(cam, win, best_fit.placement) & ~seg.in_front)
    visible_geom = _mask_geometry(seen, win)
    visible = geometry_to_outline(visible_geom, digits=2)
    if not seg.region.any():
        warnings.append("nothing was found under the click: click inside the object, away from its edge")
    if shape is None:
        warnings.append("the label is not a catalog object: only the visible region is outlined; check the hidden part")
    elif shape.deformable:
        warnings.append("a deformable object has no fixed silhouette: the visible region is completed by its convex "
                        "hull under what is in front; check the hidden part")
    if best_fit is not None and best_fit.agreement < MIN_AGREEMENT:
        warnings.append(f"no pose's silhouette fits the visible region (agreement {best_fit.agreement:.2f}): only the "
                        "visible region is outlined, completed by its convex hull; check the hidden part")
    if candidates and best_fit is not None and best_fit.agreement >= MIN_AGREEMENT:
        first = candidates[0]
        outline = first.outline
        agreement = best_fit.agreement
        ambiguity = _ambiguity(candidates, w, h)
        confidence = agreement * (1.0 - 0.5 * ambiguity)
        if best_fit.visible_share < MOSTLY_HIDDEN:
            warnings.append(f"only {best_fit.visible_share:.0%} of the fitted outline is visible: check the pose")
            confidence *= 0.7
        if seg.top_mm is None and source == "estimated":
            warnings.append("no depth image: the object's scale was estimated from the photo (marking the box's "
                            "floor corners fixes it)")
        elif seg.top_mm is None and source == "box":
            warnings.append("no depth image: the object's scale is from the box's rim and floor found in the photo "
                            "(if the outline's size is wrong, mark the box's floor corners)")
        if best_fit.placement.squash != (1.0, 1.0):
            warnings.append("the object seems tilted: its outline is foreshortened")
        pose: str | None = first.pose
        visible_only = False
        px_per_mm: float | None = cam.fx / best_fit.placement.base_mm
    else:
        outline = geometry_to_outline(_completed(visible_geom, in_front, w, h), digits=2)
        agreement = best_fit.agreement if best_fit is not None else 0.0
        confidence = 0.0 if not seg.region.any() else 0.3
        pose, visible_only, px_per_mm = None, True, None
    return Proposal(outline, visible, pose, visible_only, round(agreement, 4), round(confidence, 4),
                    round(time.perf_counter() - start, 4), tuple(warnings), tuple(candidates), px_per_mm,
                    "depth" if seg.top_mm is not None else source)


def _fit(seg: Segmentation, shape: Shape | None, cam: Intrinsics, win: Window,
         work_clicks: Sequence[tuple[float, float]], work_neg: Sequence[tuple[float, float]], dists: list[float],
         tilt: tuple[float, ...] | None, at: tuple[float, float], size: tuple[int, int],
         edges: np.ndarray | None = None, max_height: float | None = None) -> tuple[list[Fit], list[Candidate]]:
    """Every pose's best silhouette for this visible region, best first (none when the
    object has no fixed shape or nothing was found); ``edges``: the photo's edge field
    (:func:`~cepb_annotate.assist.fit.edge_field`), scored too with :data:`EDGE_WEIGHT`;
    ``max_height``: the tallest pose the depth image allows (:func:`_pose_height_bound`):
    taller poses are not tried (when one pose at least is left)."""
    cx, cy = at
    w, h = size
    candidates: list[Candidate] = []
    fits: list[Fit] = []
    if shape is not None and seg.region.any():
        top = seg.top_mm
        if top is not None:
            # A click inside an open top (a cup from above) lands near the object's base.
            bases = {p.name: [top + p.height, *([top + OPEN_FLOOR_MM] if _open(p) else [])] for p in shape.poses}
        else:
            # Scales at which the whole silhouette would be smaller than what is seen are not tried.
            seen_area = float(seg.region.sum()) / win.scale ** 2
            bases = {p.name: [d for d in dists if _area_at(cam, p, (cx, cy), d, tilt) >= 0.8 * seen_area] or [min(dists)]
                     for p in shape.poses}
        search = Search(cam, win, seg.region, seg.in_front, [(float(x), float(y)) for x, y in work_clicks],
                        [(float(x), float(y)) for x, y in work_neg], seg.alike,
                        outside=-1.0 if seg.depth_region_used else NO_DEPTH_OUTSIDE, edges=edges,
                        edge_weight=EDGE_WEIGHT, beyond=seg.beyond)
        poses = [p for p in shape.poses if max_height is None or _open(p) or p.height <= max_height]
        if not poses:
            poses = list(shape.poses)  # the plane found is not what the object rests on
        trial = [Placement(p, (cx, cy), a, zb, tilt=tilt) for p in poses for a in turns(p) for zb in bases[p.name]]
        ranked = search.coarse(trial)
        picked: list[tuple[float, Placement]] = []
        for name in [p.name for p in poses]:  # the best of each pose
            best = next((t for t in ranked if t[1].pose.name == name), None)
            if best is not None:
                picked.append(best)
        picked.sort(key=lambda t: -t[0])
        for t in ranked:  # then the next best of any pose, a different turn
            if len(picked) >= max(KEEP, len(poses)):
                break
            if all(t[1].pose.name != q.pose.name or _turn_gap(t[1], q) > math.radians(20) for _, q in picked):
                picked.append(t)
        step = math.radians(10.0)

        def finished(placement: Placement) -> Fit:
            refined, val = search.refine(placement, step, rescale=top is None)
            if top is not None:
                for factor in (1 - DEPTH_SLACK, 1 + DEPTH_SLACK):
                    cand, v = search.score(replace(refined, base_mm=refined.base_mm * factor))
                    if v > val:
                        refined, val = cand, v
            return search.evaluate(refined, val)

        # Each pick is refined on its own: on both cores (:mod:`~cepb_annotate.assist.workers`).
        fits.extend(shared_map(finished, [placement for _, placement in picked]))
        fits.sort(key=lambda f: -f.score)
        seen: set[str] = set()
        for f in fits:
            geom = _clip(silhouette(cam, f.placement), w, h)
            name = f.placement.pose.name
            if name in seen and len(candidates) >= len(poses):
                continue
            seen.add(name)
            candidates.append(Candidate(name, f.placement, geometry_to_outline(geom, digits=2), f.agreement, f.score,
                                        f.edge_support))
    return fits, candidates


def _pose_height_bound(seg: Segmentation, table_height: np.ndarray | None) -> float | None:
    """The tallest pose the depth image allows the object (mm), or None when it does not tell.

    An object rests on the plane found in the depth image (the table, the box's floor) or
    on something lying on it, so its pose's height is at most its visible top's height
    above that plane (the 95th percentile of the region's heights: its nearest part), give
    or take the sensor's and the plane's error (:data:`POSE_HEIGHT_TOLERANCES` times
    :func:`~cepb_annotate.assist.segment.table_tolerance_mm`) and the catalog's sizes
    (:data:`POSE_HEIGHT_SHARE` of the height). A box lying flat is not fitted standing on
    its end, a lying can not upright. Open-topped poses are not bounded (a click inside a
    cup lands near its base)."""
    if table_height is None or seg.top_mm is None:
        return None
    vals = table_height[seg.region & np.isfinite(table_height)]
    if vals.size < 5:
        return None
    tol = POSE_HEIGHT_TOLERANCES * table_tolerance_mm(seg.top_mm)
    top = float(np.percentile(vals, 95))
    if top < -tol:
        return None  # below the plane: the plane is not what the object rests on
    return (top + tol) / (1.0 - POSE_HEIGHT_SHARE)


def _open(pose: Pose) -> bool:
    return any(part.open_top for part in pose.parts)


def _area_at(cam: Intrinsics, pose: Pose, at: tuple[float, float], base: float, tilt: tuple[float, ...] | None) -> float:
    return float(silhouette(cam, Placement(pose, at, 0.0, base, tilt=tilt)).area)


def _turn_gap(a: Placement, b: Placement) -> float:
    d = abs(a.angle - b.angle) % (2 * math.pi)
    return min(d, 2 * math.pi - d)


def _depth_at(depth: np.ndarray | None, clicks: Sequence[tuple[float, float]]) -> float | None:
    if depth is None:
        return None
    vals = []
    for x, y in clicks:
        j, i = int(x), int(y)
        sub = depth[max(i - 6, 0) : i + 7, max(j - 6, 0) : j + 7]
        vals.append(sub[sub > 0])
    got = np.concatenate(vals)
    return float(np.median(got)) if got.size >= 5 else None


def _distances(shape: Shape | None, at_click: float | None, cam: Intrinsics, scale: tuple[float, float] | None,
               floor: FloorPlane | None, at: tuple[float, float]) -> tuple[list[float], str]:
    """The camera-to-base distances to try (mm), and where they come from."""
    if at_click is not None:
        heights = [p.height for p in shape.poses] if shape is not None else [0.0]
        return [at_click + hgt for hgt in heights], "depth"
    source = "estimated"
    near, far = DEFAULT_DISTANCE_MM
    if floor is not None:
        # Resting in the box: the base lies between the floor and the rim's height.
        near, far = floor.distance_at(cam, *at, floor.wall_mm), floor.distance_at(cam, *at, 0.0)
        source = "box" if floor.found else "floor"
    if scale is not None:
        lo, hi = sorted(scale)
        a, b = cam.fx / hi, cam.fx / lo
        if floor is None:
            near, far, source = a, b, "accepted"
        elif max(near, a) < min(far, b):
            # The accepted proposals narrow the floor's range (never past the floor).
            near, far = max(near, a), min(far, b)
    n = max(2, int(math.ceil(math.log(far / near) / math.log(1.12))) + 1)
    return [float(near * (far / near) ** (i / (n - 1))) for i in range(n)], source


def _expected(shape: Shape | None, cam: Intrinsics, win: Window, dists: list[float],
              at: tuple[float, float], tilt: tuple[float, ...] | None) -> Expected:
    if shape is None:
        d = max(dists)
        extent = 40.0 * cam.fx / d * win.scale
        return Expected(extent, (FREE_SIZE_MM * cam.fx / min(dists) * win.scale) ** 2)
    widths, areas, lengths = [], [], []
    likely = max(zip(shape.pose_weights, range(len(shape.poses))))[1]
    sides = (0.0, 0.0)
    for k, pose in enumerate(shape.poses):
        far = Placement(pose, at, 0.0, math.sqrt(max(dists) * min(dists)) + pose.height, tilt=tilt)
        near = Placement(pose, at, 0.0, min(dists) + pose.height, tilt=tilt)
        pts = np.concatenate(part_pixels(cam, far)) * win.scale
        rect = cv2.minAreaRect(pts.astype(np.float32))
        widths.append(min(rect[1]))
        lengths.append(max(rect[1]))
        areas.append(silhouette(cam, near).area * win.scale ** 2)
        if k == likely:
            sides = (float(min(rect[1])), float(max(rect[1])))
    tallest = max(p.height for p in shape.poses)
    reach = _side_reach(cam, at, math.sqrt(max(dists) * min(dists)), tallest, tilt) * win.scale
    return Expected(float(min(widths)), float(max(areas)), *sides, max_length=float(max(lengths)), side_reach=reach)


def _side_reach(cam: Intrinsics, at: tuple[float, float], base_mm: float, height_mm: float,
                tilt: tuple[float, ...] | None) -> float:
    """The length in photo pixels of an upright edge ``height_mm`` tall standing at ``at``
    on the base plane ``base_mm`` away: how far an object's sides can show beyond its top
    (nothing right under the camera, more towards the photo's edges and on a table seen
    obliquely)."""
    x, y = at
    base = np.array([(x - cam.cx) / cam.fx * base_mm, (y - cam.cy) / cam.fy * base_mm, base_mm])
    up = np.asarray(tilt, float).reshape(3, 3)[:, 2] if tilt is not None else np.array([0.0, 0.0, -1.0])
    top = base + height_mm * up
    if top[2] <= 1.0:
        return math.inf
    u, v = cam.cx + cam.fx * top[0] / top[2], cam.cy + cam.fy * top[1] / top[2]
    return float(math.hypot(u - x, v - y))


def _heights(win: Window, cam: Intrinsics, depth: tuple[np.ndarray, np.ndarray], plane: FloorPlane) -> np.ndarray:
    """Each working pixel's height above ``plane`` (mm, from its depth; NaN without a reading)."""
    z, valid = depth
    us = win.x0 + (np.arange(win.width) + 0.5) / win.scale
    vs = win.y0 + (np.arange(win.height) + 0.5) / win.scale
    nx, ny, nz = plane.normal
    px, py, pz = plane.centre
    x = (us[None, :] - cam.cx) / cam.fx * z
    y = (vs[:, None] - cam.cy) / cam.fy * z
    up = (x - px) * nx + (y - py) * ny + (z - pz) * nz
    return np.where(valid, up, np.nan).astype(np.float32)


def _front_mask(win: Window, in_front: Sequence[Outline]) -> np.ndarray:
    """The working pixels covered by the outlines in front (their holes left open)."""
    out = np.zeros((win.height, win.width), bool)
    for geom in outlines_to_geometries(list(in_front)):
        for poly in shapely.get_parts(geom):
            if poly.geom_type != "Polygon" or poly.is_empty:
                continue
            one = np.zeros((win.height, win.width), np.uint8)
            fill_work(one, [win.to_work(np.asarray(poly.exterior.coords))])
            if poly.interiors:
                fill_work(one, [win.to_work(np.asarray(r.coords)) for r in poly.interiors], 0)
            out |= one.astype(bool)
    return out


def _mask_geometry(mask: np.ndarray, win: Window) -> BaseGeometry:
    """A working-grid mask as photo-pixel polygons (pixel edges, not centres: the traced
    boundary is grown by half a working pixel)."""
    if not mask.any():
        return shapely.Polygon()
    contours, hier = cv2.findContours(mask.astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
    polys = []
    for idx, c in enumerate(contours):
        if hier[0][idx][3] != -1 or len(c) < 3:
            continue
        ext = win.to_photo(c.reshape(-1, 2) + 0.5)
        holes = []
        child = hier[0][idx][2]
        while child != -1:
            hc = contours[child].reshape(-1, 2)
            if len(hc) >= 3:
                holes.append(win.to_photo(hc + 0.5))
            child = hier[0][child][0]
        poly: BaseGeometry = shapely.Polygon(ext, holes)
        if not poly.is_valid:
            poly = polygonal(shapely.make_valid(poly))
        polys.append(poly)
    geom: BaseGeometry = shapely.union_all(polys).buffer(0.5 / win.scale, join_style="mitre")
    geom = geom.simplify(0.35 / win.scale)
    w, h = win.photo_size
    return polygonal(_clip(geom, w, h))


def _clip(geom: BaseGeometry, w: int, h: int) -> BaseGeometry:
    return polygonal(geom.intersection(shapely.box(0, 0, w, h)))


def _completed(visible: BaseGeometry, in_front: Sequence[Outline], w: int, h: int) -> BaseGeometry:
    """The visible region, and its convex hull where the hull lies under what is in front."""
    if visible.is_empty:
        return visible
    front = shapely.union_all(outlines_to_geometries(list(in_front))) if in_front else shapely.Polygon()
    hull = visible.convex_hull
    return _clip(polygonal(shapely.union_all([visible, hull.intersection(front)])), w, h)


def _ambiguity(candidates: list[Candidate], w: int, h: int) -> float:
    """How much a different, almost as good fit would change the outline (0: none)."""
    if len(candidates) < 2:
        return 0.0
    best = candidates[0]
    other = candidates[1]
    if best.score <= 0:
        return 1.0
    ratio = max(0.0, min(1.0, other.score / best.score))
    ga, gb = _geom(best.outline), _geom(other.outline)
    union = ga.union(gb).area
    iou = ga.intersection(gb).area / union if union else 1.0
    # Only a close second counts: a ratio of 0.8 or less is no ambiguity.
    return max(0.0, (ratio - 0.8) / 0.2) * (1.0 - iou)


def _geom(outline: Outline) -> BaseGeometry:
    return outlines_to_geometries([outline])[0]


def with_candidate(proposal: Proposal, index: int) -> Proposal:
    """The proposal showing another of its candidates (the app's pose cycling)."""
    cand = proposal.candidates[index % len(proposal.candidates)]
    return replace(proposal, outline=cand.outline, pose=cand.pose, agreement=round(cand.agreement, 4),
                   visible_only=False)


def scale_from_accepted(px_per_mm: Sequence[float]) -> tuple[float, float] | None:
    """The scale range for a proposal without depth, from the proposals accepted on the
    same photo: their extremes, widened by a fifth either way (objects higher in the pile
    look larger). None until two are known."""
    got = [v for v in px_per_mm if v > 0 and math.isfinite(v)]
    if len(got) < 2:
        return None
    return (min(got) / 1.2, max(got) * 1.2)
