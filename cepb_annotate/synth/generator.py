"""Synthetic clutter scenes: real-size objects thrown into the benchmark's clear box.

What is modelled (``docs/synthetic.md`` has the numbers and the reasons):

* **The box.** A subset (10 objects) is thrown into the smaller clear box, 390 x 280 mm
  inner floor; the full set (40 objects) into the larger one, 560 x 390 mm. The walls
  are transparent and flare slightly to the rim.
* **The camera.** A RealSense D435 colour camera looking straight down at the floor's
  centre: 1280 x 720 px, fx = fy = 910 px (a 70 degree horizontal field of view),
  600 mm above the floor for the small box and 800 mm for the large one, so the box fills
  the photo. Pixel ``i`` spans ``[i, i + 1)``, so the principal point is (640, 360).
* **The throw.** The objects fall one at a time in a random order, each in a random
  stable pose (:mod:`cepb_annotate.synth.shapes`) and orientation. It lands on the
  lowest of a few random spots inside the floor and slides down the pile from there (a
  thrown object slips into gaps rather than balancing on a peak); it rests on what is
  under its footprint, read from a 4 mm height map of the pile (see
  :meth:`_HeightMap.rest_height`).
* **The photo.** Each object's amodal silhouette is its perspective projection: the top
  of a tall object appears larger than its base. Per pixel the surface nearest the
  camera shows (:mod:`cepb_annotate.synth.visibility`, the renderer's z-buffer). The
  **depth ranks** follow what shows where silhouettes overlap: A is in front of B when
  more of their overlap shows A; cycles are broken at their edge of fewest pixels, and
  the scene's metadata (:func:`scene_metadata`) reports the share of overlap pixels the
  single-rank model gets wrong.
* **Hidden objects.** An object of which less than :data:`HIDDEN_PX` square pixels stay
  visible cannot be outlined by an annotator: the ground truth marks it hidden.

Everything is seeded: ``generate_scene(subset, seed, index)`` always returns the same
scene, whichever process computes it. :func:`scene_outlines` is the geometry-only path
(no rendering) the difficulty study uses.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from collections.abc import Iterator
from typing import Any, Sequence

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from cepb_annotate.core.occlusion import occluded_fractions
from cepb_annotate.core.catalog import Catalog
from cepb_annotate.core.model import Image, Instance, Run, SceneFile, Subset
from cepb_annotate.core.outlines import geometry_to_outline
from cepb_annotate.core.shape_table import ClearBox, load_shape_table
from cepb_annotate.synth.shapes import Part, Pose, shape_of
from cepb_annotate.synth.visibility import Visibility, scene_ranks, scene_visibility

Footprint = list[tuple[int, int, np.ndarray]]
"""Per convex polygon of an object: its first column and row on the height map, and its cell mask."""

HIDDEN_PX = 20.0
"""Visible area (px²) under which an object counts as hidden: a 4 x 5 px sliver is not
something an annotator can identify."""

HEIGHT_MAP_MM = 4.0
"""Cell size of the pile's height map."""

SUPPORT_QUANTILE = 0.8
"""An object rests at this quantile of the pile's heights under its footprint..."""

SINK_FRACTION = 0.6
"""...but a rigid object at most this fraction of its own thickness below the highest
point under it (a soft one, :attr:`synth_shapes.Shape.soft`, drapes: no limit)."""


@dataclass(frozen=True)
class Camera:
    """A pinhole camera looking straight down at the floor's centre."""

    width: int = 1280
    height: int = 720
    fx: float = 910.0
    fy: float = 910.0
    cx: float = 640.0
    cy: float = 360.0
    above_floor_mm: float = 600.0

    def project(self, xyz: np.ndarray) -> np.ndarray:
        """World points (mm; x right, y towards the photo's bottom, z up from the floor's
        centre) to photo pixels, shape (n, 2)."""
        depth = self.above_floor_mm - xyz[:, 2]
        return np.column_stack((self.cx + self.fx * xyz[:, 0] / depth, self.cy + self.fy * xyz[:, 1] / depth))


@dataclass(frozen=True)
class Box:
    """The clear box: inner floor, rim (the walls flare outwards) and wall height, mm."""

    floor: tuple[float, float]
    rim: tuple[float, float]
    wall_mm: float


@dataclass(frozen=True)
class Setup:
    """Where the box and the camera are for one kind of run."""

    box: Box
    camera: Camera


def _box(row: ClearBox) -> Box:
    return Box(row.floor_mm, row.rim_mm, row.wall_mm)


SUBSET_SETUP = Setup(_box(load_shape_table().box(42)), Camera(above_floor_mm=600.0))
"""The smaller clear box (a subset of 10 objects); its sizes are the shape table's."""
FULL_SETUP = Setup(_box(load_shape_table().box(43)), Camera(above_floor_mm=800.0))
"""The larger clear box (all 40 objects)."""


@dataclass(frozen=True)
class Throw:
    """The throw model's free parameters; the defaults are the model
    (``docs/synthetic.md`` measures what each does to the clutter)."""

    floor_mm: tuple[float, float] | None = None
    """The box's inner floor, length x width; None: the shape table's box (the rim
    stays 20 mm wider, the walls as high)."""
    spread: float = 1.0
    """The share of the floor's length and width, about its centre, the landing spots
    are drawn from (1: anywhere on the floor)."""
    landing_spots: int = 3
    """Random spots tried per object; it lands on the lowest."""
    slide_steps: int = 12
    slide_mm: float = 25.0
    """After landing, an object tries this many random moves (standard deviation in mm)
    and keeps those that take it lower: how far it slips down the pile."""

    def __post_init__(self) -> None:
        if self.floor_mm is not None and not all(math.isfinite(v) and 50 <= v <= 2000 for v in self.floor_mm):
            raise ValueError(f"a box floor is 50-2000 mm each way, got {self.floor_mm}")
        if not (math.isfinite(self.spread) and 0 < self.spread <= 1):
            raise ValueError(f"the spread is a share of the floor, above 0 and at most 1, got {self.spread}")
        if not 1 <= self.landing_spots <= 100:
            raise ValueError(f"landing spots are 1-100, got {self.landing_spots}")
        if not 0 <= self.slide_steps <= 1000:
            raise ValueError(f"slide steps are 0-1000, got {self.slide_steps}")
        if not (math.isfinite(self.slide_mm) and 0 <= self.slide_mm <= 1000):
            raise ValueError(f"the slide is 0-1000 mm, got {self.slide_mm}")

    def as_dict(self) -> dict[str, Any]:
        return {"floor_mm": list(self.floor_mm) if self.floor_mm is not None else None, "spread": self.spread,
                "landing_spots": self.landing_spots, "slide_steps": self.slide_steps, "slide_mm": self.slide_mm}


DEFAULT_THROW = Throw()


def setup_for(subset: Any, throw: Throw = DEFAULT_THROW) -> Setup:
    """The box and the camera of a subset (or the full set), with the throw's floor if it has one."""
    setup = FULL_SETUP if subset == "full" else SUBSET_SETUP
    if throw.floor_mm is None:
        return setup
    floor = (float(throw.floor_mm[0]), float(throw.floor_mm[1]))
    return Setup(Box(floor, (floor[0] + 20.0, floor[1] + 20.0), setup.box.wall_mm), setup.camera)


@dataclass(frozen=True)
class PlacedObject:
    """An object where it came to rest."""

    catalog_id: int
    pose: Pose
    x: float
    y: float
    """Footprint centre on the floor, mm from the floor's centre."""
    yaw: float
    """Rotation about the vertical, radians."""
    base: float
    """Height of its underside above the floor, mm."""
    drop_index: int
    """0 for the first object thrown in."""

    @property
    def top(self) -> float:
        return self.base + self.pose.height

    def part_points(self, part: Part) -> np.ndarray:
        """The part's layer polygons in world mm, shape (layers, vertices, 3), read-only
        (computed once per part of the pose: the silhouette and the z-buffer both read them)."""
        for known, pts in zip(self.pose.parts, self._pose_points):
            if known is part:
                return pts
        return self._part_points(part)

    @cached_property
    def _pose_points(self) -> tuple[np.ndarray, ...]:
        out = tuple(self._part_points(part) for part in self.pose.parts)
        for pts in out:
            pts.setflags(write=False)
        return out

    def _part_points(self, part: Part) -> np.ndarray:
        fp = np.asarray(part.footprint, dtype=float)
        centre = fp.mean(axis=0)
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        rot = np.array([[c, -s], [s, c]])
        out = np.empty((len(part.layers), len(fp), 3))
        for k, (z, sx, sy) in enumerate(part.layers):
            local = (fp - centre) * (sx, sy) + centre
            out[k, :, :2] = local @ rot.T + (self.x, self.y)
            out[k, :, 2] = self.base + z
        return out

    def footprint_world(self, fp: Sequence[tuple[float, float]]) -> np.ndarray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.asarray(fp, dtype=float) @ np.array([[c, s], [-s, c]]) + (self.x, self.y)


@dataclass(frozen=True)
class SynthScene:
    """One synthetic clutter scene: which objects lie where, and how the camera sees them."""

    subset: Any
    seed: int
    index: int
    setup: Setup
    objects: tuple[PlacedObject, ...]
    """In drop order."""
    throw: Throw = DEFAULT_THROW

    @cached_property
    def silhouettes(self) -> tuple[BaseGeometry, ...]:
        """Each object's amodal silhouette in photo pixels, clipped to the photo."""
        cam = self.setup.camera
        frame = shapely.box(0, 0, cam.width, cam.height)
        return tuple(silhouette(cam, o).intersection(frame) for o in self.objects)

    @cached_property
    def visibility(self) -> Visibility:
        """Who is seen where the silhouettes overlap (:mod:`cepb_annotate.synth.visibility`)."""
        return scene_visibility(self.setup.camera, self.objects, self.silhouettes)

    @cached_property
    def ranks(self) -> tuple[int, ...]:
        """Depth rank per object (1 = front-most), from what the photo shows where the
        silhouettes overlap; objects free of that order keep the order of their tops
        (:func:`~cepb_annotate.synth.visibility.scene_ranks` unless the whole visibility
        is already known: the same z-buffer and ranks, without the label image and the masks)."""
        if "visibility" in self.__dict__:
            return self.visibility.ranks
        return scene_ranks(self.setup.camera, self.objects, self.silhouettes)


def silhouette(camera: Camera, obj: PlacedObject) -> BaseGeometry:
    """The projected silhouette of one placed object (union of its parts' hulls, minus holes)."""
    pts, idx = [], []
    for k, part in enumerate(obj.pose.parts):
        p = obj.part_points(part).reshape(-1, 3)
        pts.append(camera.project(p))
        idx.append(np.full(len(p), k))
    hulls = shapely.convex_hull(shapely.multipoints(np.concatenate(pts), indices=np.concatenate(idx)))
    geom = shapely.union_all(hulls)
    for hole in obj.pose.holes:
        ring = obj.footprint_world(hole)
        low = np.column_stack((ring, np.full(len(ring), obj.base)))
        high = np.column_stack((ring, np.full(len(ring), obj.top)))
        through = shapely.Polygon(camera.project(low)).intersection(shapely.Polygon(camera.project(high)))
        geom = geom.difference(through)
    return geom


class _HeightMap:
    """The pile's height above each floor cell (mm).

    A footprint is rasterised once per throw, relative to the object's centre; the
    landing spots then only shift it (by whole cells, so a spot's height is read to
    within one cell).
    """

    def __init__(self, floor: tuple[float, float], cell: float):
        self.cell = cell
        self.nx, self.ny = int(round(floor[0] / cell)), int(round(floor[1] / cell))
        self.x0, self.y0 = -floor[0] / 2, -floor[1] / 2
        self.z = np.zeros((self.ny, self.nx))

    def footprint(self, polys: list[np.ndarray]) -> list[tuple[int, int, np.ndarray]]:
        """Per convex counter-clockwise polygon (mm, about the object's centre): the cells
        whose centres it covers, as (first column, first row, mask)."""
        out = []
        for poly in polys:
            i0, i1 = int(np.floor(poly[:, 0].min() / self.cell)), int(np.ceil(poly[:, 0].max() / self.cell))
            j0, j1 = int(np.floor(poly[:, 1].min() / self.cell)), int(np.ceil(poly[:, 1].max() / self.cell))
            gx = ((np.arange(i0, i1) + 0.5) * self.cell)[None, :]
            gy = ((np.arange(j0, j1) + 0.5) * self.cell)[:, None]
            a, b = poly[:, None, None, :], np.concatenate((poly[1:], poly[:1]))[:, None, None, :]
            cross = (b[..., 0] - a[..., 0]) * (gy - a[..., 1]) - (b[..., 1] - a[..., 1]) * (gx - a[..., 0])
            out.append((i0, j0, np.all(cross >= 0, axis=0)))
        return out

    def _views(self, fp: Footprint, x: float, y: float) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        ic = int(round((x - self.x0) / self.cell - 0.5))
        jc = int(round((y - self.y0) / self.cell - 0.5))
        for i0, j0, mask in fp:
            a0, b0 = ic + i0, jc + j0
            a1, b1 = a0 + mask.shape[1], b0 + mask.shape[0]
            ca0, cb0, ca1, cb1 = max(a0, 0), max(b0, 0), min(a1, self.nx), min(b1, self.ny)
            if ca0 >= ca1 or cb0 >= cb1:
                continue
            sub = mask[cb0 - b0 : cb1 - b0, ca0 - a0 : ca1 - a0]
            yield self.z[cb0:cb1, ca0:ca1], sub

    def rest_height(self, fp: Footprint, x: float, y: float, thickness: float, sink: float) -> float:
        """Where an object of this footprint and thickness comes to rest.

        Balanced on the highest point under it, a thrown object would tip into the gaps:
        it rests at the :data:`SUPPORT_QUANTILE` of the heights under its footprint, but
        sinks at most ``sink`` times its own thickness below the highest point (the tilt
        a rigid object can take while lying on what is below it; a soft one drapes).
        """
        under = [view[sub] for view, sub in self._views(fp, x, y)]
        heights = np.concatenate(under) if under else np.zeros(0)
        if heights.size == 0:
            return 0.0
        k = int(SUPPORT_QUANTILE * (heights.size - 1))
        support = float(np.partition(heights, k)[k])
        return max(support, float(heights.max()) - sink * thickness, 0.0)

    def raise_to(self, fp: Footprint, x: float, y: float, tops: list[float]) -> None:
        for (view, sub), top in zip(self._views(fp, x, y), tops):
            view[sub] = np.maximum(view[sub], top)


def _ccw(fp: np.ndarray) -> np.ndarray:
    nxt = np.concatenate((fp[1:], fp[:1]))
    area2 = float(np.sum(fp[:, 0] * nxt[:, 1] - nxt[:, 0] * fp[:, 1]))
    return fp if area2 >= 0 else fp[::-1]


def subset_ids(subset: Subset, catalog: Catalog) -> tuple[int, ...]:
    """The catalog ids thrown in for a subset (1-4) or the full set."""
    return tuple(o.id for o in catalog.subset(subset))


def generate_scene(subset: Subset, seed: int = 0, index: int = 0, *, catalog: Catalog,
                   throw: Throw = DEFAULT_THROW) -> SynthScene:
    """Throw a subset's objects into its box; the same (subset, seed, index, throw) gives the same scene."""
    setup = setup_for(subset, throw)
    rng = np.random.default_rng([int(seed), int(index)])
    ids = [int(i) for i in rng.permutation(subset_ids(subset, catalog))]
    hmap = _HeightMap(setup.box.floor, HEIGHT_MAP_MM)
    half_w, half_h = setup.box.floor[0] / 2, setup.box.floor[1] / 2
    placed: list[PlacedObject] = []
    for drop, cid in enumerate(ids):
        shape = shape_of(cid)
        weights = np.array([p.weight for p in shape.poses])
        pose = shape.poses[int(rng.choice(len(weights), p=weights / weights.sum()))]
        yaw = float(rng.uniform(0, 2 * math.pi))
        probe = PlacedObject(cid, pose, 0.0, 0.0, yaw, 0.0, drop)
        fps = [_ccw(probe.footprint_world(p.footprint)) for p in pose.parts]
        cells = hmap.footprint(fps)
        # The pile's new surface: the top layer's outline at full height, the rest of the
        # footprint at mid height (a lying can or a ball leaves room at its sides).
        crowns = hmap.footprint([_ccw(probe.part_points(p)[-1][:, :2]) for p in pose.parts])
        sink = 1.0 if shape.soft else SINK_FRACTION
        allpts = np.concatenate(fps)
        lo, hi = allpts.min(axis=0), allpts.max(axis=0)
        # Keep the footprint on the floor; an object wider than the floor sits centred.
        xr = (-half_w - lo[0], half_w - hi[0]) if hi[0] - lo[0] < 2 * half_w else (0.0, 0.0)
        yr = (-half_h - lo[1], half_h - hi[1]) if hi[1] - lo[1] < 2 * half_h else (0.0, 0.0)
        xs, ys = (xr, yr) if throw.spread == 1.0 else (_central(xr, throw.spread), _central(yr, throw.spread))
        candidates: list[tuple[float, int, float, float]] = []
        for _ in range(throw.landing_spots):
            x, y = float(rng.uniform(*xs)), float(rng.uniform(*ys))
            candidates.append((hmap.rest_height(cells, x, y, pose.height, sink), len(candidates), x, y))
        base, _, x, y = min(candidates)
        # Then it slides down the pile: small random moves, kept when they go lower.
        for _ in range(throw.slide_steps):
            dx, dy = rng.normal(0.0, throw.slide_mm, 2)
            nx, ny = min(max(x + dx, xr[0]), xr[1]), min(max(y + dy, yr[0]), yr[1])
            lower = hmap.rest_height(cells, nx, ny, pose.height, sink)
            if lower < base:
                base, x, y = lower, nx, ny
        best = PlacedObject(cid, pose, x, y, yaw, base, drop)
        hmap.raise_to(cells, x, y, [base + (p.layers[0][0] + p.top) / 2 for p in pose.parts])
        hmap.raise_to(crowns, x, y, [base + p.top for p in pose.parts])
        placed.append(best)
    return SynthScene(subset, int(seed), int(index), setup, tuple(placed), throw)


def _central(span: tuple[float, float], share: float) -> tuple[float, float]:
    """The central ``share`` of a range (the range of an object's centre on the floor)."""
    mid = (span[0] + span[1]) / 2
    return (mid - share * (mid - span[0]), mid + share * (span[1] - mid))


def scene_outlines(scene: SynthScene) -> tuple[Instance, ...]:
    """The scene's objects as instances (uid = drop order + 1), before hidden-marking."""
    return tuple(
        Instance(uid=str(i + 1), label=str(o.catalog_id), outline=geometry_to_outline(g, digits=3),
                 depth=r, catalog_id=o.catalog_id)
        for i, (o, g, r) in enumerate(zip(scene.objects, scene.silhouettes, scene.ranks))
    )


def scene_run(scene: SynthScene, catalog: Catalog, *, image_id: int = 1, file_name: str = "scene.jpg") -> Run:
    """The ground truth as a Run: amodal outlines, depth ranks, catalog ids; no outcome."""
    raw = scene_outlines(scene)
    fractions = occluded_fractions(raw)
    instances = []
    for inst, geom in zip(raw, scene.silhouettes):
        visible = (1.0 - fractions.get(inst.uid, 1.0)) * geom.area
        hidden = visible < HIDDEN_PX
        instances.append(
            Instance(
                uid=inst.uid,
                label=catalog.get(inst.catalog_id).name if inst.catalog_id is not None else inst.label,
                outline=() if hidden else inst.outline,
                depth=inst.depth,
                hidden=hidden,
                catalog_id=inst.catalog_id,
            )
        )
    cam = scene.setup.camera
    return Run(
        image=Image(id=image_id, file_name=file_name, width=cam.width, height=cam.height),
        instances=tuple(instances),
        stage="clutter",
        subset=scene.subset,
        extra={"synthetic": scene_metadata(scene)},
    )


def scene_metadata(scene: SynthScene) -> dict[str, Any]:
    """What the scene file says about how it was made and how far its depth ranks are
    from what its photo shows (the ``synthetic`` key of the image's entry)."""
    uids = [str(i + 1) for i in range(len(scene.objects))]
    return {
        "generator": {"subset": scene.subset, "seed": scene.seed, "index": scene.index,
                      **({} if scene.throw == DEFAULT_THROW else {"throw": scene.throw.as_dict()})},
        "depth_order": scene.visibility.as_dict(uids),
    }


def scene_file(runs: Sequence[Run]) -> SceneFile:
    """Runs gathered in a scene file with the default convention."""
    return SceneFile(runs=tuple(runs))
