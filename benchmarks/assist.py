"""The assist, measured: one click per object on synthetic scenes, with and without depth,
clean and degraded.

A simulated user outlines each scene front to back (depth rank 1 first, hidden objects
skipped) with one click per object at the point of its visible part farthest from that
part's edge; every outline already accepted counts as in front. Without depth, the
scale comes from the box's floor (marked, in the ``floor`` conditions; else found in the
photo, :func:`~cepb_annotate.assist.boxfind.find_floor`, unless ``--no-find-box``)
narrowed by the proposals accepted before on the same photo
(:func:`~cepb_annotate.assist.propose.scale_from_accepted`), as in the app. Up to two
more clicks go to the centre of the largest visible error (a positive click where the
proposal misses the object, a negative one where it covers something else).

It prints, per subset and overall, for each condition (depth, none, or the box's floor
corners marked instead, each within :data:`CORNER_ERROR_PX`; the clean render or a
degraded copy: sensor noise, blur, uneven light, JPEG at quality 60; the degraded depth
has more noise and more holes):

* the median and 10th-percentile IoU of the proposal with the true amodal outline;
* the share of objects at IoU >= 0.9 after one click and after up to three;
* the median absolute error of the occluded fraction, and of each scene's γ, when
  every outline is the accepted (one-click) proposal;
* the proposal time p50 / p95;
* how many vertices a hand-placed outline needs to reach IoU 0.9 on the same objects
  (the true outline simplified until its IoU with itself drops to 0.9: the fewest
  clicks a careful annotator would place).

Scenes use seeds 9000 and up (the tests use others). The figures in ``docs/assist.md``
are quoted on scenes 0-1 of subsets 1-4 and scene 0 of the full set (the default); each
change is also checked on scenes they are not quoted on ("held-out": scenes 2-5 of
subsets 1-4, ``--first 2 --scenes 4 --full 0``). ``--dump`` writes one row per object
(CSV, or JSON when the name ends in ``.json``): the scene, the object, the one-click
IoU, the visible region's IoU with the true visible one, and a category of failure
(:func:`category`).

    python benchmarks/assist.py                   # 2 scenes per subset 1-4, 1 full scene
    python benchmarks/assist.py --scenes 1 --conditions depth
    python benchmarks/assist.py --first 2 --scenes 4 --full 0 --one-click \
        --conditions depth,degraded+depth --dump held-out.csv   # the held-out scenes
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from cepb_annotate.assist.boxfind import find_floor
from cepb_annotate.assist.camera import default_intrinsics
from cepb_annotate.assist.floor import FloorPlane, floor_plane
from cepb_annotate.assist.propose import Proposal, propose, scale_from_accepted
from cepb_annotate.core.catalog import load_catalog
from cepb_annotate.core.model import Outline
from cepb_annotate.core.occlusion import occluded_fractions
from cepb_annotate.core.outlines import outline_to_geometry
from cepb_annotate.core.scoring import score_run
from cepb_annotate.core.shape_table import load_shape_table
from cepb_annotate.synth.generator import generate_scene, scene_run
from cepb_annotate.synth.render import Rendering, render_scene

SEED = 9000
CONDITIONS = ("depth", "no-depth", "floor", "degraded+depth", "degraded", "degraded+floor")
CORNER_ERROR_PX = 2.0
"""The simulated user marks the box's floor corners within this many pixels (each axis, uniformly)."""


def degrade(r: Rendering, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A copy as a worse camera would give it: uneven light, blur, noise, JPEG; noisier depth with more holes."""
    rng = np.random.default_rng(seed)
    h, w = r.rgb.shape[:2]
    img = r.rgb.astype(np.float32) / 255
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    light = 0.75 + 0.45 * (xx / w) * (0.6 + 0.4 * yy / h)  # a lamp off to one side
    img *= light[..., None]
    img = cv2.GaussianBlur(img, (0, 0), 1.3)
    k = np.zeros((7, 7), np.float32)
    k[3, :] = 1 / 7  # a little motion blur
    img = cv2.filter2D(img, -1, k)
    img += rng.normal(0, 0.03, img.shape).astype(np.float32)
    rgb = np.clip(img * 255 + 0.5, 0, 255).astype(np.uint8)
    _, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 60])
    rgb = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    z = r.depth_mm.astype(np.float32)
    z = z + rng.normal(0, 3.0, z.shape).astype(np.float32)
    holes = rng.random(z.shape) < 0.08
    depth = np.clip(np.round(z), 0, 65535).astype(np.uint16)
    depth[holes | (r.depth_mm == 0)] = 0
    return rgb, depth


def marked_floor(scene: object, rgb: np.ndarray, box: object, seed: int) -> FloorPlane:
    """The floor as a user marks it: its four true corners, each off by up to
    :data:`CORNER_ERROR_PX`."""
    cam = scene.setup.camera  # type: ignore[attr-defined]
    fl, fw = scene.setup.box.floor  # type: ignore[attr-defined]
    pts = cam.project(np.array([[-fl / 2, -fw / 2, 0], [fl / 2, -fw / 2, 0], [fl / 2, fw / 2, 0], [-fl / 2, fw / 2, 0]]))
    pts = pts + np.random.default_rng(seed).uniform(-CORNER_ERROR_PX, CORNER_ERROR_PX, pts.shape)
    h, w = rgb.shape[:2]
    return floor_plane([(float(x), float(y)) for x, y in pts], box, default_intrinsics(w, h))  # type: ignore[arg-type]


def deepest_point(mask: np.ndarray) -> tuple[float, float]:
    d = cv2.distanceTransform(np.pad(mask.astype(np.uint8), 1), cv2.DIST_L2, 5)[1:-1, 1:-1]
    i, j = np.unravel_index(int(np.argmax(d)), d.shape)
    return float(j) + 0.5, float(i) + 0.5


def iou(a: BaseGeometry, b: BaseGeometry) -> float:
    u = a.union(b).area
    return a.intersection(b).area / u if u else 0.0


def raster(geom: BaseGeometry, shape: tuple[int, int]) -> np.ndarray:
    from cepb_annotate.synth.render import geometry_mask

    return geometry_mask(geom, shape)


def vertices_for(geom: BaseGeometry, target: float = 0.9) -> int:
    """The fewest vertices of a simplification of the true outline at IoU >= target."""
    lo, hi = 0.01, max(geom.bounds[2] - geom.bounds[0], geom.bounds[3] - geom.bounds[1])
    best = sum(len(p.exterior.coords) - 1 for p in shapely.get_parts(geom))
    for _ in range(18):
        mid = (lo + hi) / 2
        s = geom.simplify(mid)
        if not s.is_empty and iou(s, geom) >= target:
            best = min(best, sum(len(p.exterior.coords) - 1 for p in shapely.get_parts(s) if p.geom_type == "Polygon"))
            lo = mid
        else:
            hi = mid
    return best


@dataclass(frozen=True)
class Row:
    """One object's one-click proposal, for diagnosis (``--dump``)."""

    condition: str
    subset: str
    scene: int
    index: int
    """The object's index in the scene."""
    object: str
    catalog_id: int
    iou: float
    visible_iou: float
    """The visible region found against the true visible region (what is outlined in front
    left out of both)."""
    found_share: float
    """Of the true visible region, the share the region found holds."""
    extra_share: float
    """Of the region found, the share outside the true visible region."""
    front_share: float
    """Of the true visible region the region missed, the share under outlines accepted in front."""
    visible_share: float
    """The object's true visible area over its whole silhouette's."""
    pose: str
    visible_only: bool
    seconds: float
    category: str
    px_per_mm: float
    """The proposal's fitted scale on the object's base plane (0 when visible-only)."""
    true_px_per_mm: float
    """The true scale there: the focal length over the camera's distance to the object's base."""
    click: tuple[float, float] = (0.0, 0.0)
    """The first click (photo pixels)."""


def category(score: float, visible_only: bool, found: float, extra: float, front: float) -> str:
    """Why a one-click proposal is under 0.9 (``ok`` when it is not): ``visible-only`` (no
    silhouette taken), ``leak`` (a fifth or more of the region found is not the object:
    it takes in a neighbour or the table), ``small-front`` / ``small`` (the region holds
    under 85 % of the true visible region; ``-front`` when most of what it misses lies
    under an outline accepted in front: an error that propagated), ``fit`` (a good
    region, a poor fit)."""
    if score >= 0.9:
        return "ok"
    if visible_only:
        return "visible-only"
    if extra >= 0.2:
        return "leak"
    if found < 0.85:
        return "small-front" if front >= 0.5 else "small"
    return "fit"


@dataclass
class Tally:
    ious: list[float] = field(default_factory=list)
    ious3: list[float] = field(default_factory=list)
    frac_err: list[float] = field(default_factory=list)
    gamma_err: list[float] = field(default_factory=list)
    seconds: list[float] = field(default_factory=list)
    vertices: list[int] = field(default_factory=list)
    visible_only: int = 0
    rows: list[Row] = field(default_factory=list)
    scenes: int = 0
    boxes_found: int = 0
    """Scenes without depth or marked corners where the box was found in the photo."""

    def add(self, other: Tally) -> None:
        for name in ("ious", "ious3", "frac_err", "gamma_err", "seconds", "vertices", "rows"):
            getattr(self, name).extend(getattr(other, name))
        self.visible_only += other.visible_only
        self.scenes += other.scenes
        self.boxes_found += other.boxes_found


def run_scene(subset: object, index: int, condition: str, extra_clicks: bool, seed: int = SEED,
              proposer: Callable[..., Proposal] = propose, find_box: bool = True) -> Tally:
    """The simulated user on one scene; ``proposer`` makes the proposals (:func:`propose`, or
    one that records or times them: ``benchmarks/assist_speed.py``); ``find_box``: without
    depth or marked corners, the box's floor is looked for in the photo."""
    catalog = load_catalog()
    table = load_shape_table()
    scene = generate_scene(subset, seed, index, catalog=catalog)  # type: ignore[arg-type]
    r = render_scene(scene)
    rgb, depth = (degrade(r, seed + index) if condition.startswith("degraded") else (r.rgb, r.depth_mm))
    use_depth = condition in ("depth", "degraded+depth")
    floor = marked_floor(scene, rgb, table.box_for(subset), seed + index) if condition.endswith("floor") else None
    tally = Tally(scenes=1)
    if floor is None and not use_depth and find_box:
        # Neither depth nor marked corners: the box's rim and floor found in the photo, as the app does.
        found = find_floor(rgb, table.box_for(subset), default_intrinsics(rgb.shape[1], rgb.shape[0]))
        floor = found.floor if found is not None else None
        tally.boxes_found = int(found is not None)
    truth = scene_run(scene, catalog)
    shape = r.visible.shape
    accepted: list[Outline] = []
    scales: list[float] = []
    by_uid: dict[str, Outline] = {}
    order = sorted(range(len(scene.objects)), key=lambda i: scene.ranks[i])
    for i in order:
        inst = truth.instances[i]
        vis = r.visible == i
        if inst.hidden or vis.sum() < 30:
            continue
        gt = scene.silhouettes[i]
        clicks = [deepest_point(vis)]
        negatives: list[tuple[float, float]] = []
        kw = dict(shape=table.shape(scene.objects[i].catalog_id), in_front=list(accepted),
                  depth=depth if use_depth else None, scale=None if use_depth else scale_from_accepted(scales),
                  floor=floor)
        p = proposer(rgb, clicks=clicks, **kw)
        first = p
        score = iou(outline_to_geometry(p.outline), gt)
        tally.ious.append(score)
        tally.seconds.append(p.seconds)
        tally.vertices.append(vertices_for(gt))
        tally.visible_only += p.visible_only
        obj = scene.objects[i]
        true_scale = scene.setup.camera.fx / (scene.setup.camera.above_floor_mm - obj.base)
        tally.rows.append(replace(_row(condition, subset, index, i, catalog.get(obj.catalog_id).name,
                                       obj.catalog_id, score, p, vis, gt, _front(accepted, shape), true_scale),
                                  click=clicks[0]))
        best = score
        if extra_clicks:
            for _ in range(2):
                if best >= 0.9:
                    break
                got = raster(outline_to_geometry(p.outline), shape)
                miss = vis & ~got
                extra = got & (r.visible >= 0) & ~vis & ~_front(accepted, shape)
                err = miss | extra
                if err.sum() < 4:
                    break
                _, labels, stats, _ = cv2.connectedComponentsWithStats(err.astype(np.uint8))
                big = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
                pt = deepest_point(labels == big)
                if miss[int(pt[1]), int(pt[0])]:
                    clicks.append(pt)
                else:
                    negatives.append(pt)
                p = proposer(rgb, clicks=clicks, negatives=negatives, **kw)
                best = max(best, iou(outline_to_geometry(p.outline), gt))
        tally.ious3.append(best)
        accepted.append(first.outline)
        if first.px_per_mm is not None:
            scales.append(first.px_per_mm)
        by_uid[inst.uid] = first.outline
    # Occluded fractions and γ with every outline the accepted one-click proposal.
    proposed = replace(truth, instances=tuple(replace(inst, outline=by_uid.get(inst.uid, inst.outline))
                                               for inst in truth.instances))
    true_x = occluded_fractions([i for i in truth.instances if not i.hidden])
    prop_x = occluded_fractions([i for i in proposed.instances if not i.hidden])
    tally.frac_err += [abs(true_x[u] - prop_x[u]) for u in by_uid if u in true_x and u in prop_x]
    g_true, g_prop = score_run(truth, catalog).gamma, score_run(proposed, catalog).gamma
    if g_true is not None and g_prop is not None:
        tally.gamma_err.append(abs(g_true - g_prop))
    return tally


def _row(condition: str, subset: object, index: int, obj: int, name: str, catalog_id: int, score: float, p: object,
         vis: np.ndarray, gt: BaseGeometry, front: np.ndarray, true_scale: float) -> Row:
    found = raster(outline_to_geometry(p.visible), vis.shape) & ~front  # type: ignore[attr-defined]
    true = vis & ~front
    inter, union = float((found & true).sum()), float((found | true).sum())
    missed = vis & ~found
    return Row(condition, str(subset), index, obj, name, catalog_id, round(score, 4), round(inter / union if union else 0.0, 4),
               round(inter / max(float(true.sum()), 1.0), 4), round(float((found & ~true).sum()) / max(float(found.sum()), 1.0), 4),
               round(float((missed & front).sum()) / max(float(missed.sum()), 1.0), 4),
               round(float(vis.sum()) / max(gt.area, 1.0), 4), p.pose or "", bool(p.visible_only),  # type: ignore[attr-defined]
               float(p.seconds), category(score, bool(p.visible_only),  # type: ignore[attr-defined]
                                          inter / max(float(true.sum()), 1.0),
                                          float((found & ~true).sum()) / max(float(found.sum()), 1.0),
                                          float((missed & front).sum()) / max(float(missed.sum()), 1.0)),
               round(float(p.px_per_mm or 0.0), 4), round(true_scale, 4))  # type: ignore[attr-defined]


def write_rows(path: Path, rows: Sequence[Row]) -> None:
    """The per-object rows as CSV, or as JSON when ``path`` ends in ``.json``."""
    if path.suffix == ".json":
        path.write_text(json.dumps([asdict(r) for r in rows], indent=1))
        return
    with path.open("w", newline="") as f:
        out = csv.DictWriter(f, fieldnames=list(Row.__dataclass_fields__))
        out.writeheader()
        for r in rows:
            out.writerow(asdict(r))


def _front(outlines: Sequence[Outline], shape: tuple[int, int]) -> np.ndarray:
    out = np.zeros(shape, bool)
    for o in outlines:
        out |= raster(outline_to_geometry(o), shape)
    return out


def pct(values: Sequence[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def line(name: str, t: Tally) -> str:
    n = len(t.ious)
    at9 = sum(v >= 0.9 for v in t.ious) / n if n else 0.0
    at9_3 = sum(v >= 0.9 for v in t.ious3) / n if n else 0.0
    return (f"{name:<10} {n:>4} {statistics.median(t.ious) if n else 0:>7.3f} {pct(t.ious, 10):>7.3f} {at9:>7.0%} "
            f"{at9_3:>7.0%} {statistics.median(t.frac_err) if t.frac_err else 0:>8.3f} "
            f"{statistics.median(t.gamma_err) if t.gamma_err else 0:>8.4f} {pct(t.seconds, 50):>6.2f} "
            f"{pct(t.seconds, 95):>6.2f} {statistics.median(t.vertices) if t.vertices else 0:>6.0f} {t.visible_only:>5}")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=2, help="scenes per subset 1-4 (default 2)")
    ap.add_argument("--full", type=int, default=1, help="scenes of the full set (default 1)")
    ap.add_argument("--conditions", default=",".join(CONDITIONS), help=f"comma-separated, of {', '.join(CONDITIONS)}")
    ap.add_argument("--one-click", action="store_true", help="skip the extra clicks (faster)")
    ap.add_argument("--subsets", default="1,2,3,4,full")
    ap.add_argument("--seed", type=int, default=SEED, help=f"the scenes' seed (default {SEED})")
    ap.add_argument("--first", type=int, default=0,
                    help="the first scene's index in each subset (default 0; e.g. --first 2 --scenes 4: "
                         "scenes 2-5, which the figures in docs/assist.md are not quoted on)")
    ap.add_argument("--dump", type=Path, help="write one row per object and condition, with the visible region's "
                    "IoU and a category of failure (CSV; JSON for .json)")
    ap.add_argument("--rows", type=argparse.FileType("a"), default=None,
                    help="append one tab-separated line per object (condition, subset, scene, object, IoU, seconds, "
                         "visible-only) to this file, to compare two runs object by object")
    ap.add_argument("--no-find-box", action="store_true",
                    help="without depth or marked corners, do not look for the box in the photo (the scale then "
                         "comes from the default camera and the accepted proposals alone)")
    args = ap.parse_args(argv)
    subsets: list[object] = [s if s == "full" else int(s) for s in args.subsets.split(",")]
    header = (f"{'subset':<10} {'n':>4} {'IoU p50':>7} {'p10':>7} {'>=0.9':>7} {'<=3 clk':>7} {'|dx| p50':>8} "
              f"{'|dγ| p50':>8} {'t p50':>6} {'t p95':>6} {'verts':>6} {'vis.':>5}")
    rows: list[Row] = []
    for condition in args.conditions.split(","):
        print(f"\n== {condition} ==")
        print(header)
        overall = Tally()
        for subset in subsets:
            t = Tally()
            count = args.full if subset == "full" else args.scenes
            for index in range(args.first, args.first + count):
                t.add(run_scene(subset, index, condition, not args.one_click, args.seed, find_box=not args.no_find_box))
            overall.add(t)
            if count:
                print(line(str(subset), t), flush=True)
            if args.rows is not None:
                args.rows.write("".join(f"{r.condition}\t{r.subset}\t{r.scene}\t{r.index}\t{r.iou:.4f}\t{r.seconds:.3f}\t"
                                        f"{int(r.visible_only)}\n" for r in t.rows))
                args.rows.flush()
        print(line("overall", overall), flush=True)
        rows.extend(overall.rows)
        if overall.rows:
            visible = [r.visible_iou for r in overall.rows]
            cats = {c: sum(r.category == c for r in overall.rows) for c in dict.fromkeys(r.category for r in overall.rows)}
            print(f"visible region IoU p50 {statistics.median(visible):.3f}; under 0.9: "
                  + ", ".join(f"{c} {n}" for c, n in sorted(cats.items()) if c != "ok"), flush=True)
        if condition in ("no-depth", "degraded") and not args.no_find_box:
            print(f"the box found in the photo in {overall.boxes_found} of {overall.scenes} scenes", flush=True)
    if args.dump is not None:
        write_rows(args.dump, rows)
    return 0


if __name__ == "__main__":
    started = time.perf_counter()
    code = main()
    print(f"\n({time.perf_counter() - started:.0f} s)", file=sys.stderr)
    raise SystemExit(code)
